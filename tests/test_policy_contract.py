"""The policy contract: observation layout and terms, history order and padding, action mapping, metadata."""

from __future__ import annotations

import numpy as np
import pytest

from hero.control import policy_contract as pc
from hero.control.tracker import TrackerInput
from hero.errors import InvalidInputError
from hero.geometry import make_pose, matrix_from_rpy, rot6d_from_matrix
from hero.planning.trajectory import ReferencePoint
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.interface import Proprioception


def _obs(time: float = 0.0, q: np.ndarray | None = None) -> Proprioception:
    return Proprioception(
        time=time,
        q=g1.default_body_pose() if q is None else q,
        dq=np.linspace(-1, 1, 29),
        q_hands={h: np.zeros(7) for h in Hand},
        quat_imu=np.array([1.0, 0.0, 0.0, 0.0]),
        gyro=np.array([0.4, -0.8, 1.2]),
    )


def _input(
    delta: dict[Hand, np.ndarray] | None = None,
    ee: dict[Hand, np.ndarray] | None = None,
    v: tuple[float, float, float] = (0.0, 0.0, 0.0),
    time: float = 0.0,
) -> TrackerInput:
    q_ref = g1.default_body_pose() + 0.01 * np.arange(29)
    ee = ee or {h: make_pose(np.eye(3), [0.3, 0.2 * h.sign, 0.1]) for h in Hand}
    ref = ReferencePoint(
        q_body=q_ref,
        dq_body=np.zeros(29),
        base_height=0.72,
        T_pelvis_palm=ee,
        T_heading_pelvis=make_pose(matrix_from_rpy(0.05, 0.2, 0.3), [0, 0, 0.75]),
    )
    return TrackerInput(
        obs=_obs(time),
        ref=ref,
        delta_ee=delta or {h: np.eye(4) for h in Hand},
        T_heading_pelvis=np.eye(4),
        velocity_command=np.array(v),
    )


def test_layout_is_the_authors():
    keys = [t.key for t in pc.OBSERVATION_TERMS]
    assert keys == sorted(keys)  # the order of the authors' term names, as holosoma concatenates
    assert keys[:14] == [f"h{i:02d}_{t.name}" for i, t in enumerate(pc.OBSERVATION_TERMS[:14])]  # the paper's h00–h13
    assert keys[14] == "h15_ref_root_pitch_roll"
    dims = [t.dim for t in pc.OBSERVATION_TERMS]
    assert sum(dims[:14]) == 135  # the authors' 135 values per frame for the paper's terms
    assert pc.FRAME_DIM == 137 and pc.OBS_DIM == 685 and pc.HISTORY_LENGTH == 5
    scales = {t.name: t.scale for t in pc.OBSERVATION_TERMS if t.scale != 1.0}
    assert scales == {"base_ang_vel": 0.25, "command_base_height": 2.0, "dof_vel": 0.05}
    assert list(pc.LAST_ACTION_COLUMNS) == list(range(4 * 137, 4 * 137 + 29))  # newest frame's actions term


def test_action_scale_is_quarter_effort_over_kp():
    s = pc.action_scale()
    names = g1.BODY_JOINTS
    assert s[names.index("left_knee_joint")] == pytest.approx(0.3507, abs=1e-4)
    assert s[names.index("waist_yaw_joint")] == pytest.approx(0.5475, abs=1e-4)
    assert s[names.index("right_elbow_joint")] == pytest.approx(0.4386, abs=1e-4)
    assert s[names.index("left_wrist_pitch_joint")] == pytest.approx(0.0745, abs=1e-4)


def test_lower_targets_around_default_arms_around_reference():
    q_ref = g1.default_body_pose() + 0.3
    a = np.zeros(29)
    a[3], a[13], a[20] = 1.0, -2.0, 0.5
    q = pc.joint_targets(a, q_ref)
    d, s = g1.default_body_pose(), pc.action_scale()
    assert q[3] == pytest.approx(d[3] + s[3])  # knee: default + scale·a
    assert q[13] == pytest.approx(d[13] - 2 * s[13])  # waist roll: lower head, absolute
    assert q[0] == pytest.approx(d[0])
    assert q[20] == pytest.approx(q_ref[20] + 0.5 * s[20])  # arm: residual on the reference
    assert q[25] == pytest.approx(q_ref[25])
    np.testing.assert_allclose(pc.action_from_targets(q, q_ref), a, atol=1e-12)
    big = pc.joint_targets(np.full(29, 1e6), q_ref)
    np.testing.assert_allclose(pc.action_from_targets(big, q_ref), np.full(29, pc.ACTION_CLIP))


def test_frame_terms_from_tracker_input():
    R_ref = matrix_from_rpy(0.2, -0.3, 0.5)
    ee = {Hand.LEFT: make_pose(R_ref, [0.3, 0.2, 0.1]), Hand.RIGHT: make_pose(np.eye(3), [0.3, -0.2, 0.1])}
    R_meas = matrix_from_rpy(0.25, -0.2, 0.45)
    T_meas = make_pose(R_meas, [0.32, 0.19, 0.13])
    delta = {Hand.LEFT: np.linalg.inv(ee[Hand.LEFT]) @ T_meas, Hand.RIGHT: np.eye(4)}  # ΔE = ee⁻¹ · f_EE
    inp = _input(delta, ee, v=(0.3, 0.0, 0.0))
    last = np.linspace(-2, 2, 29)
    f = pc.observation_frame(inp, last)
    s = pc.term_slices()
    assert f.shape == (137,)
    np.testing.assert_allclose(f[s["actions"]], last)
    np.testing.assert_allclose(f[s["base_ang_vel"]], 0.25 * inp.obs.gyro)
    assert f[s["command_base_height"]][0] == pytest.approx(2 * 0.72)
    assert f[s["command_stand"]][0] == 1.0  # 0.3 m/s commanded: walking
    assert pc.observation_frame(_input(), last)[s["command_stand"]][0] == 0.0
    np.testing.assert_allclose(f[s["command_waist_dofs"]], inp.ref.q_body[12:15])
    np.testing.assert_allclose(f[s["ref_upper_dof_pos"]], inp.ref.q_body[15:])
    # Δp = p_cur − p_ref in pelvis axes; rotation: 6-D of R_cur⁻¹ R_ref (ee_residual.py)
    np.testing.assert_allclose(f[s["dif_local_rigid_body_pos_ee"]][:3], [0.02, -0.01, 0.03], atol=1e-12)
    np.testing.assert_allclose(f[s["dif_local_rigid_body_pos_ee"]][3:], 0.0, atol=1e-12)
    np.testing.assert_allclose(f[s["dif_local_rigid_body_rot_ee"]][:6], rot6d_from_matrix(R_meas.T @ R_ref), atol=1e-12)
    np.testing.assert_allclose(f[s["dif_local_rigid_body_rot_ee"]][6:], [1, 0, 0, 1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(f[s["dof_vel"]], 0.05 * inp.obs.dq)
    np.testing.assert_allclose(f[s["dof_pos"]], 0.0)
    np.testing.assert_allclose(f[s["projected_gravity"]], [0, 0, -1])
    np.testing.assert_allclose(f[s["ref_root_pitch_roll"]], [0.05, 0.2], atol=1e-12)  # reference pelvis roll, pitch


def test_frame_clips_and_needs_both_palms():
    inp = _input()
    f = pc.observation_frame(inp, np.full(29, 500.0))
    assert f[:29].max() == pc.OBSERVATION_CLIP
    one = TrackerInput(obs=inp.obs, ref=inp.ref, delta_ee={Hand.RIGHT: np.eye(4)}, T_heading_pelvis=np.eye(4))
    with pytest.raises(InvalidInputError, match="left"):
        pc.observation_frame(one, np.zeros(29))


def test_history_is_frame_major_oldest_first_zero_padded():
    h = pc.ObservationHistory()
    n = pc.FRAME_DIM
    frames = [np.full(n, k + 1.0) for k in range(7)]
    h.push(frames[0])
    v = h.vector()
    assert v.shape == (5 * n,) and np.all(v[: 4 * n] == 0) and np.all(v[4 * n :] == 1)
    h.push(frames[1])
    v = h.vector().reshape(5, n)
    assert np.all(v[:3] == 0) and np.all(v[3] == 1) and np.all(v[4] == 2)
    for f in frames[2:]:
        h.push(f)
    np.testing.assert_array_equal(h.vector().reshape(5, n)[:, 0], [3, 4, 5, 6, 7])
    with pytest.raises(InvalidInputError):
        h.push(np.zeros(10))


def test_history_index_matches_the_running_history():
    lengths = np.array([3, 7])
    n = pc.FRAME_DIM
    frames = np.concatenate([np.zeros((1, n))] + [np.full((1, n), k + 1.0) for k in range(10)])
    idx = pc.history_index(lengths)
    assert idx.shape == (10, 5)
    for seg_start, n in ((0, 3), (3, 7)):
        h = pc.ObservationHistory()
        for t in range(n):
            h.push(frames[1 + seg_start + t])
            np.testing.assert_array_equal(frames[idx[seg_start + t]].reshape(-1), h.vector())
    with pytest.raises(InvalidInputError):
        pc.history_index(np.array([0, 3]))


def test_state_keeps_history_only_while_the_robot_runs_on():
    st = pc.PolicyState()
    st.reset(0.0)
    st.observe(_input(time=0.0))
    st.commit(np.ones(29), 0.0)
    st.reset(0.02)  # a new goal on the next step: the run continues
    assert len(st.history) == 1 and st.last_action[0] == 1.0
    st.reset(0.0)  # the time went back: a new run
    assert len(st.history) == 0 and not st.last_action.any()


def test_metadata_round_trip_and_contract_check():
    meta = pc.contract_metadata()
    back = pc.decode_metadata(pc.encode_metadata(meta))
    assert back == meta
    pc.check_contract(back)
    wrong = dict(back, joint_stiffness=[1.0] * 29)
    with pytest.raises(InvalidInputError, match="joint_stiffness"):
        pc.check_contract(wrong)
    swapped = dict(back, joint_names=list(reversed(back["joint_names"])))
    with pytest.raises(InvalidInputError, match="joint_names"):
        pc.check_contract(swapped)
    with pytest.raises(InvalidInputError, match="history_length"):
        pc.check_contract({k: v for k, v in back.items() if k != "history_length"})
    with pytest.raises(InvalidInputError, match="not JSON"):
        pc.decode_metadata({"kp": "[1, 2"})
