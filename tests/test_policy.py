"""PolicyTracker: the ONNX policy behind the Tracker interface, its history handling and contract check."""

from __future__ import annotations

import numpy as np
import onnx
import pytest
import torch

from hero.control import policy_contract as pc
from hero.control.policy import PolicyTracker, shipped_policy_path
from hero.control.registry import make_tracker
from hero.control.tracker import TrackerInput
from hero.errors import InvalidInputError, ModelNotFoundError
from hero.geometry import make_pose
from hero.planning.trajectory import ReferencePoint
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.interface import Proprioception
from hero.train.export import export_onnx
from hero.train.policy_network import DualActor, NetworkConfig


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    torch.manual_seed(0)
    model = DualActor(NetworkConfig(hidden=(16,), action_skip="arms")).eval()
    path = export_onnx(model, tmp_path_factory.mktemp("tiny"))
    return model, path


def _input(t: float, q_shift: float = 0.0) -> TrackerInput:
    q = g1.default_body_pose() + q_shift
    obs = Proprioception(
        time=t,
        q=q,
        dq=np.zeros(29),
        q_hands={h: np.zeros(7) for h in Hand},
        quat_imu=np.array([1.0, 0, 0, 0]),
        gyro=np.zeros(3),
    )
    ref = ReferencePoint(
        q_body=g1.default_body_pose(),
        dq_body=np.zeros(29),
        base_height=0.75,
        T_pelvis_palm={h: make_pose(np.eye(3), [0.3, 0.2 * h.sign, 0.0]) for h in Hand},
        T_heading_pelvis=np.eye(4),
    )
    return TrackerInput(
        obs=obs,
        ref=ref,
        delta_ee={h: np.eye(4) for h in Hand},
        T_heading_pelvis=np.eye(4),
        hand_closure={Hand.LEFT: 0.3, Hand.RIGHT: 2.0},
    )


def test_step_runs_the_network_on_the_history(tiny):
    model, path = tiny
    tr = PolicyTracker(path)
    tr.reset(_input(0.0).obs)
    h = pc.ObservationHistory()
    last = np.zeros(29)
    for k in range(3):
        inp = _input(0.02 * k, q_shift=0.01 * k)
        cmd = tr.step(inp)
        h.push(pc.observation_frame(inp, last))
        with torch.no_grad():
            a = model(torch.from_numpy(h.vector())[None]).numpy()[0].astype(float)
        np.testing.assert_allclose(cmd.q_target, pc.joint_targets(a, inp.ref.q_body), atol=1e-5)
        assert not cmd.tau_ff.any() and not cmd.dq_target.any()  # position targets to the robot's own PD only
        last = a
    assert cmd.hand_closure == {Hand.LEFT: 0.3, Hand.RIGHT: 1.0}
    tr.reset(_input(0.06).obs)  # a new goal on the next step: the history is kept
    assert len(tr.state.history) == 3
    tr.reset(_input(0.0).obs)  # a new run
    assert len(tr.state.history) == 0


def test_refuses_a_model_that_does_not_match_the_robot(tiny, tmp_path):
    _, path = tiny
    proto = onnx.load(str(path))
    for p in proto.metadata_props:
        if p.key == "joint_stiffness":
            p.value = "[" + ", ".join(["40.0"] * 29) + "]"
    bad = tmp_path / "bad.onnx"
    onnx.save(proto, str(bad))
    with pytest.raises(InvalidInputError, match="joint_stiffness"):
        PolicyTracker(bad)
    with pytest.raises(ModelNotFoundError):
        PolicyTracker(tmp_path / "missing.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not onnx")
    with pytest.raises(InvalidInputError, match="not a readable ONNX"):
        PolicyTracker(junk)


def test_registry_builds_the_policy(monkeypatch, tiny):
    _, path = tiny
    monkeypatch.setenv("HERO_POLICY", str(path))
    tr = make_tracker("policy")
    assert isinstance(tr, PolicyTracker) and tr.path == path


@pytest.mark.skipif(not shipped_policy_path().is_file(), reason="no shipped policy in this checkout")
def test_shipped_policy_matches_the_contract():
    tr = PolicyTracker()
    assert tr.metadata["training"]["dataset_steps"] > 0
