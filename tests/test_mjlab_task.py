"""The mjlab PPO task Hero-EE-Tracking-G1: layout, and (in the mjlab environment) registration, robot constants
against hero.sim, observation layout, reward groups, residual arm action, student initialisation, a two-iteration
PPO run on the CPU and its ONNX export."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from hero.robot import g1
from hero.train.mjlab_task import layout

ROOT = Path(__file__).resolve().parents[1]
MJLAB_PYTHON = Path(os.environ.get("HERO_MJLAB_PYTHON", ROOT / ".venv-mjlab" / "bin" / "python"))


# ---------------------------------------------------------------------- layout (no mjlab needed)
def test_layout_dimensions_and_order_follow_the_authors_actor():
    assert [t.dim for t in layout.ACTOR_TERMS] == [29, 3, 1, 1, 2, 1, 3, 6, 12, 29, 29, 3, 14, 2]
    assert layout.FRAME_DIM == 135 and layout.ACTOR_DIM == 675
    scales = {t.name: t.scale for t in layout.ACTOR_TERMS}
    assert scales["base_ang_vel"] == 0.25 and scales["command_base_height"] == 2.0 and scales["dof_vel"] == 0.05
    assert layout.LOWER_ACTIONS + layout.UPPER_ACTIONS == g1.NUM_BODY_JOINTS
    assert layout.RESIDUAL_JOINTS == tuple(range(15, 29))


def test_action_scale_is_quarter_effort_over_kp():
    s = dict(zip(g1.BODY_JOINTS, layout.action_scale()))
    assert s["left_knee_joint"] == pytest.approx(0.3507, abs=1e-4)
    assert s["waist_yaw_joint"] == pytest.approx(0.5475, abs=1e-4)
    assert s["right_ankle_roll_joint"] == pytest.approx(0.4386, abs=1e-4)
    assert s["left_wrist_pitch_joint"] == pytest.approx(0.0745, abs=1e-4)


def test_term_major_and_frame_major_are_inverse_and_place_each_frame():
    # a frame-major vector whose value encodes (frame, position in frame)
    x = np.concatenate([k * 1000 + np.arange(layout.FRAME_DIM) for k in range(layout.HISTORY)]).astype(float)
    t = layout.to_term_major(x)
    sl = layout.term_slices()
    start = 0
    for term in layout.ACTOR_TERMS:  # term-major: each term's frames together, oldest first
        block = t[start : start + term.dim * layout.HISTORY].reshape(layout.HISTORY, term.dim)
        for k in range(layout.HISTORY):
            np.testing.assert_array_equal(block[k], k * 1000 + np.arange(sl[term.name].start, sl[term.name].stop))
        start += term.dim * layout.HISTORY
    np.testing.assert_array_equal(t[layout.frame_major_index()], x)
    with pytest.raises(ValueError, match="675"):
        layout.to_term_major(np.zeros(674))


def test_history_pads_with_the_first_frame_and_keeps_the_newest():
    f = [np.full(layout.FRAME_DIM, float(i)) for i in range(7)]
    h = layout.stack_history(f[:2]).reshape(layout.HISTORY, layout.FRAME_DIM)
    np.testing.assert_array_equal(h[:, 0], [0, 0, 0, 0, 1])
    h = layout.stack_history(f).reshape(layout.HISTORY, layout.FRAME_DIM)
    np.testing.assert_array_equal(h[:, 0], [2, 3, 4, 5, 6])
    with pytest.raises(ValueError):
        layout.stack_history([])


# ---------------------------------------------------------------------- inside the mjlab environment
@pytest.fixture(scope="module")
def mjlab_results(tmp_path_factory):
    """Run tests/_mjlab_checks.py once per test session (one run shared by pytest-xdist workers)."""
    if not MJLAB_PYTHON.is_file():
        if os.environ.get("CI"):
            pytest.fail(f"the mjlab environment is missing in CI ({MJLAB_PYTHON}); .ci/run runs `make mjlab-env`")
        pytest.skip(f"the optional mjlab environment is not installed ({MJLAB_PYTHON}); run `make mjlab-env`")
    import fcntl

    from hero.train.reference_library import LibraryConfig, build_library, save_library

    out = tmp_path_factory.getbasetemp().parent / "mjlab_checks"
    out.mkdir(exist_ok=True)
    with open(out / "lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (out / "results.json").is_file():
            library = save_library(build_library(LibraryConfig(clips=3, seed=1)), out / "references.npz")
            env = dict(os.environ, MJLAB_WARP_QUIET="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
            proc = subprocess.run(
                [str(MJLAB_PYTHON), str(ROOT / "tests" / "_mjlab_checks.py"), str(library), str(out)],
                capture_output=True,
                text=True,
                timeout=900,
                env=env,
                check=False,
            )
            assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]
    return json.loads((out / "results.json").read_text()), out


def test_task_is_registered_through_the_entry_point(mjlab_results):
    results, _ = mjlab_results
    assert "Hero-EE-Tracking-G1" in results["tasks"]


def test_mjlab_robot_has_the_plants_gains_limits_and_default_pose(mjlab_results):
    from hero.sim import Plant

    r = mjlab_results[0]["robot"]
    assert r["mujoco_version"].startswith("3.11")
    assert r["actuator_joints"] == list(g1.BODY_JOINTS) == r["entity_joints"]
    assert r["hinge_count"] == g1.NUM_BODY_JOINTS  # the fingers are rigid
    plant = Plant()
    m = plant.privileged.model
    body = np.arange(g1.NUM_BODY_JOINTS)  # the plant's body actuators come first, in BODY_JOINTS order
    np.testing.assert_allclose(r["kp"], m.actuator_gainprm[body, 0], rtol=1e-9)
    np.testing.assert_allclose(r["kd"], -m.actuator_biasprm[body, 2], rtol=1e-9)
    np.testing.assert_allclose(np.abs(r["forcerange"]), np.abs(m.actuator_forcerange[body]), rtol=1e-9)
    jids = [m.joint(n).id for n in g1.BODY_JOINTS]
    np.testing.assert_allclose(r["joint_range"], m.jnt_range[jids], atol=1e-9)
    np.testing.assert_allclose(r["armature"], m.dof_armature[m.jnt_dofadr[jids]], rtol=1e-9)
    np.testing.assert_allclose(r["default_pose"], g1.default_body_pose(), atol=1e-9)
    assert r["pelvis_height"] == pytest.approx(
        plant.privileged.robot.standing_qpos()[plant.privileged.robot.free_qpos + 2], abs=1e-6
    )


def test_env_observations_rewards_and_actions_follow_the_contract(mjlab_results):
    e = mjlab_results[0]["env"]
    assert e["actor_dim"] == layout.ACTOR_DIM and e["critic_dim"] == 268
    assert e["max_newest_frame_error"] < 1e-5  # the frame-major view's newest frame = the 14 terms now
    assert e["max_group_sum_error"] < 1e-5  # the two groups add up to mjlab's reward
    assert e["max_arm_target_error"] < 1e-5  # arm targets = q_ref + scale·a
    groups = {n.split("_", 1)[0] for n in e["reward_terms"]}
    assert groups == {"upper", "lower"}
    for name in (
        "upper_tracking_upper_body_dofs",
        "upper_tracking_ee_pos",
        "lower_base_height_stance",
        "lower_termination",
        "lower_feet_contact",
        "upper_ee_lin_acc",
    ):
        assert name in e["reward_terms"]


def test_student_checkpoint_initialises_the_actor_exactly(mjlab_results):
    assert mjlab_results[0]["student"]["student_max_error"] < 1e-4


def test_two_ppo_iterations_on_cpu_train_both_groups_and_export_onnx(mjlab_results):
    import onnx
    import onnxruntime as ort

    results, out = mjlab_results
    t = results["train"]
    assert t["checkpoints"] == ["model_0.pt", "model_1.pt"] and t["iteration"] == 1
    assert t["critic_heads"] == 2 and t["optimizers"] == ["lower", "upper"]
    assert t["std_changed"]  # PPO updated the policy
    parity = np.load(out / "parity.npz")
    sess = ort.InferenceSession(t["onnx"], providers=["CPUExecutionProvider"])
    got = np.concatenate(
        [sess.run(["actions"], {"obs": x[None].astype(np.float32)})[0] for x in parity["x_frame_major"]]
    )
    np.testing.assert_allclose(got, parity["actions"], atol=1e-4)
    meta = {p.key: p.value for p in onnx.load(t["onnx"]).metadata_props}
    assert meta["input_layout"] == "frame_major" and meta["history_padding"] == layout.HISTORY_PADDING
    assert meta["joint_names"].split(",") == list(g1.BODY_JOINTS)
    assert int(meta["history_length"]) == 5
