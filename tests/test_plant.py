"""Tests of hero.sim.plant and hero.sim.scene: determinism, sensor noise, delay, tables, pushes, ordering."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.robot import g1
from hero.robot.interface import JointCommand
from hero.sim import Plant, PlantConfig, PushConfig, SceneConfig, TableConfig
from hero.sim.imu import ImuConfig

STIFF = SceneConfig(gains="stiff")


def _hold(plant: Plant) -> JointCommand:
    return JointCommand(q_target=g1.default_body_pose())


def _run(plant: Plant, commands: list[JointCommand]) -> np.ndarray:
    qs = []
    for cmd in commands:
        plant.send(cmd)
        qs.append(plant.privileged.qpos())
    return np.array(qs)


def _arm_commands(n: int, offset: float = 0.3) -> list[JointCommand]:
    """Hold the default pose, but raise the left shoulder pitch by ``offset`` from step 5 on."""
    i = g1.BODY_JOINTS.index("left_shoulder_pitch_joint")
    out = []
    for k in range(n):
        q = g1.default_body_pose()
        if k >= 5:
            q[i] -= offset
        out.append(JointCommand(q_target=q))
    return out


def test_deterministic_under_seed():
    cfg = PlantConfig(scene=STIFF, joint_pos_noise=0.01, seed=7)
    a, b = Plant(cfg), Plant(cfg)
    cmds = _arm_commands(25)
    np.testing.assert_array_equal(_run(a, cmds), _run(b, cmds))
    np.testing.assert_array_equal(a.read().q, b.read().q)


def test_reset_restores_initial_state():
    p = Plant(PlantConfig(scene=STIFF))
    q0 = p.privileged.qpos()
    _run(p, _arm_commands(10))
    assert p.time > 0
    p.reset()
    assert p.time == 0.0
    np.testing.assert_array_equal(p.privileged.qpos(), q0)


def test_noise_changes_read_but_not_physics():
    clean = Plant(PlantConfig(scene=STIFF))
    noisy = Plant(PlantConfig(scene=STIFF, joint_pos_noise=0.02, joint_vel_noise=0.1, imu=ImuConfig(), seed=3))
    cmds = _arm_commands(15)
    for cmd in cmds:
        clean.send(cmd)
        noisy.send(cmd)
        rc, rn = clean.read(), noisy.read()  # reading draws noise; physics must not care
        assert not np.allclose(rc.q, rn.q)
        assert not np.allclose(rc.dq, rn.dq)
        assert not np.allclose(rc.gyro, rn.gyro)
        assert not np.allclose(rc.quat_imu, rn.quat_imu)
    np.testing.assert_array_equal(clean.privileged.qpos(), noisy.privileged.qpos())
    # the encoder noise has about the configured size
    err = noisy.read().q - noisy.privileged.qpos()[noisy.privileged.robot.body.qpos]
    assert 0.005 < np.std(err) < 0.05


@pytest.mark.parametrize("delay", [1, 2])
def test_control_delay_shifts_effect_by_k_steps(delay):
    n = 20
    cmds, hold = _arm_commands(n), _arm_commands(n, offset=0.0)

    def effect(k: int) -> np.ndarray:
        """Per-step deviation caused by the command change, against a twin that keeps holding."""
        changed = _run(Plant(PlantConfig(scene=STIFF, control_delay_steps=k)), cmds)
        held = _run(Plant(PlantConfig(scene=STIFF, control_delay_steps=k)), hold)
        return np.abs(changed - held).max(axis=1)

    e0, ek = effect(0), effect(delay)
    # the change is sent at control step 5; step 5's physics already feels it without delay
    assert np.all(e0[:5] == 0.0) and e0[5] > 1e-4
    assert np.all(ek[: 5 + delay] == 0.0) and ek[5 + delay] > 1e-4
    # the delayed response is the undelayed one shifted by k steps (up to the settling drift of the twins)
    np.testing.assert_allclose(ek[5 + delay : 5 + delay + 5], e0[5:10], rtol=0.2, atol=1e-3)


def test_table_exists_at_configured_height():
    t = TableConfig(height=0.62, edge_x=0.35)
    p = Plant(PlantConfig(scene=SceneConfig(tables=(t,), gains="stiff")))
    gid = p.privileged.model.geom("table_0").id
    top = p.privileged.data.geom_xpos[gid][2] + p.privileged.model.geom_size[gid][2]
    assert top == pytest.approx(0.62, abs=1e-9)
    near_edge = p.privileged.data.geom_xpos[gid][0] - p.privileged.model.geom_size[gid][0]
    assert near_edge == pytest.approx(0.35, abs=1e-9)
    assert 2 * p.privileged.model.geom_size[gid][0] == pytest.approx(t.depth)
    assert 2 * p.privileged.model.geom_size[gid][1] == pytest.approx(t.width)


def test_push_applies_force_only_in_window():
    push = PushConfig(force=(80.0, 0.0, 0.0), start=0.1, duration=0.1)
    p = Plant(PlantConfig(scene=STIFF, push=push))
    pelvis = p.privileged.robot.pelvis_body
    seen = []
    for cmd in [_hold(p)] * 15:
        before = p.time
        p.send(cmd)
        seen.append((before, p.time, p.privileged.data.xfrc_applied[pelvis, :3].copy()))
    for _t0, t1, f in seen:
        # the force left in xfrc_applied is the one set for the last substep of this control period
        last_substep = t1 - p.privileged.model.opt.timestep
        active = push.start <= last_substep + 1e-12 < push.start + push.duration
        np.testing.assert_allclose(f, push.force if active else 0.0)
    # and it moves the robot compared with an unpushed twin
    q = Plant(PlantConfig(scene=STIFF))
    for cmd in [_hold(q)] * 15:
        q.send(cmd)
    dx = p.privileged.pelvis_pose()[0, 3] - q.privileged.pelvis_pose()[0, 3]
    assert dx > 1e-3


def test_push_before_window_matches_unpushed_plant():
    a = Plant(PlantConfig(scene=STIFF, push=PushConfig(force=(100.0, 0.0, 0.0), start=0.2, duration=0.1)))
    b = Plant(PlantConfig(scene=STIFF))
    for _ in range(10):  # 0.2 s: the window has not opened yet
        a.send(_hold(a))
        b.send(_hold(b))
    np.testing.assert_array_equal(a.privileged.qpos(), b.privileged.qpos())


@pytest.mark.parametrize(
    "kwargs",
    [
        {"control_delay_steps": 3},
        {"control_delay_steps": -1},
        {"joint_pos_noise": -0.1},
        {"joint_vel_noise": float("nan")},
        {"control_decimation": 0},
    ],
)
def test_invalid_plant_config_raises(kwargs):
    with pytest.raises(InvalidInputError):
        PlantConfig(**kwargs)


def test_invalid_scene_and_push_configs_raise():
    with pytest.raises(InvalidInputError):
        SceneConfig(gains="soft")
    with pytest.raises(InvalidInputError, match="friction_cone"):
        SceneConfig(friction_cone="conical")
    with pytest.raises(InvalidInputError, match="impratio"):
        SceneConfig(impratio=0.5)
    with pytest.raises(InvalidInputError):
        TableConfig(height=3.0)
    with pytest.raises(InvalidInputError):
        PushConfig(start=-1.0)
    with pytest.raises(InvalidInputError):
        PushConfig(force=(float("inf"), 0.0, 0.0))


def test_read_returns_body_joints_in_g1_order():
    p = Plant(PlantConfig(scene=STIFF))
    _run(p, _arm_commands(10, offset=0.5))
    r = p.read()
    assert r.q.shape == (g1.NUM_BODY_JOINTS,)
    for k, name in enumerate(g1.BODY_JOINTS):
        jid = mujoco.mj_name2id(p.privileged.model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert r.q[k] == p.privileged.data.qpos[p.privileged.model.jnt_qposadr[jid]]
        assert r.dq[k] == p.privileged.data.qvel[p.privileged.model.jnt_dofadr[jid]]


def test_stands_for_one_second_with_stiff_gains():
    p = Plant(PlantConfig(scene=STIFF))
    for _ in range(int(round(1.0 / p.control_dt))):
        p.send(_hold(p))
    assert not p.privileged.fell()
    assert p.privileged.pelvis_pose()[2, 3] > 0.6
    assert p.control_dt == pytest.approx(0.02)  # 500 Hz / decimation 10 (paper appendix)


def test_renderers_left_open_close_quietly_at_exit(tmp_path):
    """A head camera and a video renderer nobody closed are closed before the interpreter tears EGL down: the
    process ends without a traceback on stderr."""
    import subprocess
    import sys

    script = tmp_path / "leave_open.py"
    script.write_text(
        "from hero.sim import Plant, PlantConfig, SceneConfig\n"
        "from hero.sim.camera import HeadCameraMount\n"
        "from hero.sim.video import VideoRecorder\n"
        "p = Plant(PlantConfig(scene=SceneConfig(builders=(HeadCameraMount(),))))\n"
        "p.head_camera.capture()\n"
        f"v = VideoRecorder(p, {str(tmp_path / 'v.mp4')!r}, width=64, height=48)\n"
        "v(p); v(p)\n"
    )
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr, done.stderr
