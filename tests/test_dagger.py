"""Route A (DAgger from wbc): the teacher's privileged view and labels, and a tiny resumable run on 2 workers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hero.control import policy_contract as pc
from hero.control.loop import HeroLoop, LoopConfig
from hero.control.policy import PolicyTracker
from hero.control.wbc import WBCConfig, WholeBodyController
from hero.errors import InvalidInputError
from hero.kinematics.fk import Kinematics
from hero.kinematics.ik import ReachIK, target_pose
from hero.planning.collision import CollisionWorld
from hero.planning.planner import PlannerConfig, ReferencePlanner
from hero.robot.g1 import Hand
from hero.sim import Plant, PlantConfig
from hero.tasks.reach import make_estimators
from hero.train.dagger import (
    TEACHER_MAX_CORRECTION,
    DaggerConfig,
    DaggerTracker,
    load_dataset,
    make_teacher,
    run_dagger,
    teacher_input,
)


class _Spy(DaggerTracker):
    """DaggerTracker beside a plain WBC that sees the same privileged inputs and is never re-anchored."""

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.shadow = WholeBodyController(WBCConfig(max_correction=TEACHER_MAX_CORRECTION))
        self.checks: list[tuple[float, float, float]] = []

    def reset(self, obs, T_heading_pelvis=None):
        super().reset(obs, T_heading_pelvis)
        self._shadow_reset = True

    def step(self, inp):
        t_inp = teacher_input(self.plant, inp, self.kinematics)
        if self._shadow_reset:
            self.shadow.reset(inp.obs, t_inp.T_heading_pelvis)
            self._shadow_reset = False
        ref = self.shadow.step(t_inp)
        cmd = super().step(inp)
        kp_, kd_ = pc.kp(), pc.kd()
        setpoint = ref.q_target + (ref.tau_ff + kd_ * ref.dq_target) / kp_  # Plant._apply's motor setpoint
        de = max(np.abs(t_inp.delta_ee[h] - inp.delta_ee[h]).max() for h in Hand)
        self.checks.append(
            (
                float(np.abs(cmd.q_target - setpoint).max()),
                float(np.abs(self.labels[-1] - pc.action_from_targets(setpoint, inp.ref.q_body)).max()),
                float(de),
            )
        )
        return cmd


def test_teacher_labels_are_its_motor_setpoints():
    plant = Plant(PlantConfig())
    kin = Kinematics()
    ee, odo = make_estimators(plant, "analytical", "leg_fk", kin)
    spy = _Spy(plant, make_teacher("wbc"), None, 1.0, np.random.default_rng(0))
    loop = HeroLoop(
        plant, spy, ee, odo, ReachIK(kin), ReferencePlanner(CollisionWorld(), PlannerConfig()), LoopConfig()
    )
    loop.start(target_pose(Hand.RIGHT, [0.35, -0.2, 0.9], 0.0, 0.0, 0.0), Hand.RIGHT)
    for _ in range(60):
        loop.step()
    checks = np.array(spy.checks)
    # the teacher executing its own labels re-anchors its ΔE integral to where it already was: the label is exactly
    # the plain controller's motor setpoint, and what is sent is that setpoint as a position target
    assert checks[:, 0].max() < 1e-6 and checks[:, 1].max() < 1e-6
    # in the nominal simulation analytical FK is exact: the privileged ΔE equals the loop's
    assert checks[:, 2].max() < 1e-9
    assert len(spy.frames) == 60 and not plant.privileged.fell()
    np.testing.assert_allclose(np.array(spy.frames)[1:, :29], np.array(spy.labels)[:-1], atol=1e-5)


@pytest.mark.slow
def test_tiny_run_on_two_workers_resumes(tmp_path):
    cfg = DaggerConfig.quick(workers=2, episodes=2)
    out = tmp_path / "dagger"
    run_dagger(cfg, out, command="hero train policy --quick", progress=False)
    files = sorted((out / "data").rglob("ep_*.npz"))
    assert [f.parent.name for f in files] == ["iter_00", "iter_00", "iter_01", "iter_01"]
    steps = 0
    for f in files:
        with np.load(f) as z:
            assert z["frames"].shape[1] == pc.FRAME_DIM and np.all(np.isfinite(z["labels"]))
            steps += len(z["labels"])
            if f.parent.name == "iter_00":
                assert z["teacher_executed"].all() and np.isnan(z["student_actions"]).all()
            else:  # the iteration-0 student rolled out, mixed with the teacher at β = 0.5
                assert 0.2 < z["teacher_executed"].mean() < 0.8 and np.isfinite(z["student_actions"]).all()
    assert len(load_dataset(out, 2)) == steps
    hist = json.loads((out / "history.json").read_text())
    assert hist["dataset_steps"] == steps and [r["iteration"] for r in hist["iterations"]] == [0, 1]
    assert (out / "curves.png").stat().st_size > 0
    tracker = PolicyTracker(out / "policy.onnx")
    assert tracker.metadata["training"]["dataset_steps"] == steps
    stamps = {p: p.stat().st_mtime_ns for p in files + [out / "iter_01" / "student.pt"]}
    run_dagger(cfg, out, progress=False)  # a rerun finds everything done
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    with pytest.raises(InvalidInputError, match="another configuration"):
        run_dagger(DaggerConfig.quick(workers=2, episodes=3), out, progress=False)


def test_config_is_validated():
    with pytest.raises(InvalidInputError, match="teacher"):
        DaggerConfig(teacher="pd")
    with pytest.raises(InvalidInputError, match="β"):
        DaggerConfig(beta=(1.0, 1.5))
    assert DaggerConfig(beta=(1.0, 0.5)).beta_at(7) == 0.5


def test_cli_refuses_bad_options(capsys):
    from hero.cli.main import main

    assert main(["train", "policy", "--iterations", "0", "--out", "unused"]) == 2
    assert main(["train", "policy", "--beta", "2", "--out", "unused"]) == 2
    err = capsys.readouterr().err
    assert "iterations must lie in [1, 50]" in err and "β values must lie in [0, 1]" in err and "Traceback" not in err
