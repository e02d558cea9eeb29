"""Whole-body reach IK: feasible targets are met with planted feet, balance and joint limits."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hero.errors import InvalidInputError, UnreachableTargetError
from hero.geometry.rotations import matrix_from_rpy, rpy_from_matrix
from hero.geometry.se3 import pose_error
from hero.kinematics.fk import Kinematics
from hero.kinematics.ik import (
    BaseTarget,
    IkConfig,
    IkSolution,
    ReachIK,
    mirrored_arm_pose,
    neutral_palm_rotation,
    target_pose,
    target_rotation,
)
from hero.robot import g1
from hero.robot.g1 import Hand


@pytest.fixture(scope="module")
def kin() -> Kinematics:
    return Kinematics()


@pytest.fixture(scope="module")
def ik(kin: Kinematics) -> ReachIK:
    return ReachIK(kin)


def _start(kin: Kinematics) -> tuple[np.ndarray, np.ndarray]:
    q0 = g1.default_body_pose()
    return q0, kin.standing_pelvis_pose(q0)


def _check_solution(
    kin: Kinematics, ik: ReachIK, sol: IkSolution, T_target: np.ndarray, hand: Hand, q0: np.ndarray, T_p0: np.ndarray
) -> None:
    """Independent FK check of everything the solver promises."""
    cfg = ik.cfg
    assert sol.success
    wb = kin.whole_body_pose(sol.q_body, sol.T_heading_pelvis)
    dp, dr = pose_error(wb.palms[hand], T_target)
    assert dp <= cfg.translation_tolerance and dr <= cfg.rotation_tolerance
    assert sol.translation_residual == pytest.approx(dp, abs=1e-9)
    assert sol.rotation_residual == pytest.approx(dr, abs=1e-9)
    start = kin.whole_body_pose(q0, T_p0)
    for h in Hand:
        assert np.linalg.norm(wb.soles[h][:3, 3] - start.soles[h][:3, 3]) < 1e-3
        assert pose_error(wb.soles[h], start.soles[h])[1] < 2e-3
    mid = 0.5 * (start.soles[Hand.LEFT][:2, 3] + start.soles[Hand.RIGHT][:2, 3])
    assert np.abs(wb.com[:2] - mid).max() <= cfg.com_tolerance + 1e-9
    assert np.all(sol.q_body >= ik.q_min - 1e-9) and np.all(sol.q_body <= ik.q_max + 1e-9)
    lo, hi = cfg.base_height_range
    assert lo - 1e-9 <= sol.base_height <= hi + 1e-9
    assert sol.base_height == sol.T_heading_pelvis[2, 3]
    roll, pitch, _ = rpy_from_matrix(sol.T_heading_pelvis[:3, :3])
    assert abs(roll) <= cfg.pelvis_roll_max + 1e-3
    assert cfg.pelvis_pitch_range[0] - 1e-3 <= pitch <= cfg.pelvis_pitch_range[1] + 1e-3


def _fk_target(kin: Kinematics, hand: Hand, rng: np.random.Generator) -> np.ndarray:
    """A palm pose from FK of a random upper-body configuration near the default stance."""
    q = g1.default_body_pose()
    q[g1.ARM_SLICE[hand]] += rng.uniform(-0.4, 0.4, 7)
    q[g1.WAIST_SLICE] += rng.uniform(-0.15, 0.15, 3)
    q = np.clip(q, kin.robot.body_lower_limits * 0.9, kin.robot.body_upper_limits * 0.9)
    return kin.standing_pelvis_pose() @ kin.T_pelvis_palm(hand, q)


@pytest.mark.parametrize("hand", list(Hand))
def test_fk_targets_are_solved_to_tolerance(kin: Kinematics, ik: ReachIK, hand: Hand) -> None:
    rng = np.random.default_rng(7 if hand is Hand.LEFT else 8)
    q0, T_p0 = _start(kin)
    for _ in range(6):
        T = _fk_target(kin, hand, rng)
        sol = ik.solve(T, hand, q0, T_p0)
        _check_solution(kin, ik, sol, T, hand, q0, T_p0)
        assert sol.q_upper.shape == (17,)
        np.testing.assert_array_equal(sol.q_upper, sol.q_body[12:])


@pytest.mark.parametrize("hand", list(Hand))
def test_benchmark_style_targets_including_a_squat(kin: Kinematics, ik: ReachIK, hand: Hand) -> None:
    q0, T_p0 = _start(kin)
    s = hand.sign
    targets = [
        target_pose(hand, [0.40, s * 0.20, 0.95], roll=0.1, pitch=0.1, yaw=-0.3 * s),
        target_pose(hand, [0.35, s * 0.25, 0.80], pitch=-0.2, yaw=0.5 * s),
        target_pose(hand, [0.40, s * 0.20, 0.45], pitch=-0.25),
    ]
    sols = []
    for T in targets:
        sol = ik.solve(T, hand)  # default start = standing in the default pose
        _check_solution(kin, ik, sol, T, hand, q0, T_p0)
        sols.append(sol)
    # the low target needs the pelvis to come down from its standing height
    assert sols[2].base_height < T_p0[2, 3] - 0.1
    # the high one stands tall, but never on straight knees (the legs' singularity)
    knees = [g1.BODY_JOINTS.index(f"{h.value}_knee_joint") for h in Hand]
    for sol in sols:
        assert np.all(sol.q_body[knees] >= ik.cfg.min_knee_flexion - 1e-9)
    # the idle arm goes to the configured idle pose, clear of the hip, and stays there
    idle_hand = Hand.RIGHT if hand is Hand.LEFT else Hand.LEFT
    idle = g1.ARM_SLICE[idle_hand]
    q_idle = mirrored_arm_pose(idle_hand, ik.cfg.idle_arm_pose)
    for sol in sols:
        assert np.abs(sol.q_body[idle] - q_idle).max() < 0.1


def test_waist_stays_fixed_when_locked(kin: Kinematics, ik: ReachIK) -> None:
    q0 = g1.default_body_pose()
    q0[g1.WAIST_SLICE] = [0.1, -0.05, 0.08]
    T_p0 = kin.standing_pelvis_pose(q0)
    T = target_pose(Hand.RIGHT, [0.38, -0.22, 0.85], pitch=-0.1, yaw=0.2)
    sol = ik.solve(T, Hand.RIGHT, q0, T_p0, waist=False)
    _check_solution(kin, ik, sol, T, Hand.RIGHT, q0, T_p0)
    np.testing.assert_array_equal(sol.q_body[g1.WAIST_SLICE], q0[g1.WAIST_SLICE])
    free = ik.solve(T, Hand.RIGHT, q0, T_p0, waist=True)
    assert free.success and np.abs(free.q_body[g1.WAIST_SLICE] - q0[g1.WAIST_SLICE]).max() > 1e-4


def test_moved_and_turned_start_keeps_its_own_feet(kin: Kinematics, ik: ReachIK) -> None:
    q0 = g1.default_body_pose()
    T_shift = np.eye(4)
    T_shift[:3, :3] = matrix_from_rpy(0.0, 0.0, 0.4)
    T_shift[:3, 3] = [0.3, -0.2, 0.0]
    T_p0 = T_shift @ kin.standing_pelvis_pose(q0)
    T = T_shift @ target_pose(Hand.LEFT, [0.40, 0.22, 0.85], yaw=-0.2)
    sol = ik.solve(T, Hand.LEFT, q0, T_p0)
    _check_solution(kin, ik, sol, T, Hand.LEFT, q0, T_p0)
    yaw = rpy_from_matrix(sol.T_heading_pelvis[:3, :3])[2]
    assert abs(yaw - 0.4) <= ik.cfg.pelvis_yaw_max + 1e-3


def test_far_target_is_unreachable(ik: ReachIK) -> None:
    T = target_pose(Hand.LEFT, [2.0, 0.3, 0.9])
    sol = ik.solve(T, Hand.LEFT)
    assert not sol.success
    assert sol.translation_residual > 1.0
    assert sol.iterations <= ik.cfg.max_iterations
    with pytest.raises(UnreachableTargetError, match="mm") as info:
        ik.solve_or_raise(T, Hand.LEFT)
    assert info.value.translation_residual_m == pytest.approx(sol.translation_residual)
    assert info.value.rotation_residual_rad >= 0.0


def test_solve_or_raise_returns_reachable_solutions(ik: ReachIK) -> None:
    sol = ik.solve_or_raise(target_pose(Hand.RIGHT, [0.35, -0.2, 0.9]), Hand.RIGHT)
    assert sol.success


def test_neutral_palm_is_fingers_forward_palm_to_midline(kin: Kinematics) -> None:
    """Fingers lie along the neutral rotation's +x; they curl (palm normal) towards the midline."""
    m = kin.model
    d = mujoco.MjData(m)
    d.qpos[kin.robot.free_qpos + 3] = 1.0
    for hand in Hand:
        R_n = neutral_palm_rotation(hand)
        np.testing.assert_allclose(R_n.T @ R_n, np.eye(3), atol=1e-12)
        site = kin.robot.palm_site[hand]

        def tip_in_palm(closure: float) -> np.ndarray:
            d.qpos[kin.robot.hands[hand].qpos] = g1.hand_pose(hand, closure)
            mujoco.mj_kinematics(m, d)
            R, p = d.site_xmat[site].reshape(3, 3), d.site_xpos[site]
            return R.T @ (d.xpos[m.body(f"{hand.value}_hand_middle_1_link").id] - p)

        open_tip, closed_tip = tip_in_palm(0.0), tip_in_palm(1.0)
        fingers = R_n @ (open_tip / np.linalg.norm(open_tip))
        assert fingers[0] > 0.95
        curl = R_n @ (closed_tip - open_tip)
        assert -hand.sign * curl[1] > 0.8 * np.linalg.norm(curl)


def test_target_rotation_convention() -> None:
    for hand in Hand:
        down = target_rotation(hand, 0.0, -0.3, 0.0)
        assert down[2, 0] < -0.25  # negative pitch = fingers down
        left = target_rotation(hand, 0.0, 0.0, 0.4)
        assert left[1, 0] > 0.35  # positive yaw turns the fingers towards +y
        np.testing.assert_allclose(
            target_rotation(hand, 0.1, 0.2, 0.3), matrix_from_rpy(0.1, -0.2, 0.3) @ neutral_palm_rotation(hand)
        )
    with pytest.raises(InvalidInputError):
        target_rotation(Hand.LEFT, np.nan, 0.0, 0.0)


def test_invalid_inputs_are_rejected(ik: ReachIK) -> None:
    T = target_pose(Hand.LEFT, [0.4, 0.2, 0.9])
    bad = T.copy()
    bad[:3, :3] *= 2.0
    with pytest.raises(InvalidInputError, match="orthonormal"):
        ik.solve(bad, Hand.LEFT)
    with pytest.raises(InvalidInputError):
        ik.solve(T, Hand.LEFT, q_body_start=np.zeros(17))
    with pytest.raises(InvalidInputError):
        target_pose(Hand.LEFT, [0.4, 0.2])


@pytest.mark.parametrize(
    "kwargs",
    [
        {"translation_tolerance": 0.0},
        {"rotation_tolerance": -1.0},
        {"max_iterations": 0},
        {"joint_limit_fraction": 1.2},
        {"base_height_range": (0.8, 0.5)},
        {"com_margin": 0.02, "com_tolerance": 0.01},
        {"pelvis_pitch_range": (0.2, 0.1)},
        {"pelvis_position_weight": (1.0, 1.0)},
        {"posture_weight_idle_arm": -1.0},
        {"stop_fraction": 0.0},
    ],
)
def test_config_validation(kwargs: dict) -> None:
    with pytest.raises(InvalidInputError, match="IkConfig"):
        IkConfig(**kwargs)


def test_tighter_tolerance_is_honoured(kin: Kinematics) -> None:
    cfg = IkConfig(translation_tolerance=5e-4, rotation_tolerance=np.deg2rad(0.3))
    ik = ReachIK(kin, cfg)
    T = target_pose(Hand.LEFT, [0.42, 0.18, 0.9], pitch=-0.1, yaw=-0.2)
    sol = ik.solve(T, Hand.LEFT)
    assert sol.success
    assert sol.translation_residual <= 5e-4 and sol.rotation_residual <= np.deg2rad(0.3)


def test_the_shoulder_roll_bound_keeps_the_upper_arm_off_the_torso(kin: Kinematics) -> None:
    """A palm target in front of the chest pulls the left upper arm in: unbounded, its roll comes within
    0.08 rad of the torso side; with min_shoulder_abduction the solution keeps the roll outwards of it and
    still reaches the target."""
    T = target_pose(Hand.LEFT, [0.35, 0.1, 0.95])
    roll = g1.BODY_JOINTS.index("left_shoulder_roll_joint")
    free = ReachIK(kin, IkConfig()).solve(T, Hand.LEFT)
    assert free.success and free.q_body[roll] < 0.15, "precondition: the arm comes in"
    bounded = ReachIK(kin, IkConfig(min_shoulder_abduction=0.15)).solve(T, Hand.LEFT)
    assert bounded.success and bounded.q_body[roll] >= 0.15 - 1e-9
    right = g1.BODY_JOINTS.index("right_shoulder_roll_joint")
    assert bounded.q_body[right] <= -0.15 + 1e-9  # mirrored for the right arm
    with pytest.raises(InvalidInputError, match="min_shoulder_abduction"):
        IkConfig(min_shoulder_abduction=1.0)


@pytest.mark.parametrize("hand", list(Hand))
def test_a_base_target_sets_the_pelvis_height_and_lean(kin: Kinematics, ik: ReachIK, hand: Hand) -> None:
    """The authors' generator pulls a solve towards a target's sampled base: given one, the solution keeps the
    palm tolerance and lands near that pelvis height and pitch, where the free solve chooses its own."""
    q0, T_p0 = _start(kin)
    s = hand.sign
    T = target_pose(hand, [0.42, s * 0.22, 0.62], pitch=-0.1, yaw=-0.3 * s)
    free = ik.solve(T, hand, q0, T_p0)
    _check_solution(kin, ik, free, T, hand, q0, T_p0)
    waist_pitch = g1.BODY_JOINTS.index("waist_pitch_joint")
    for base in (
        BaseTarget(pelvis_height=0.64, pelvis_pitch=0.30, waist_pitch=0.45),
        BaseTarget(pelvis_height=0.68, pelvis_pitch=0.15, waist_pitch=0.25),
    ):
        sol = ik.solve(T, hand, q0, T_p0, base=base)
        _check_solution(kin, ik, sol, T, hand, q0, T_p0)
        assert sol.base_height == pytest.approx(base.pelvis_height, abs=0.01)
        _, pitch, _ = rpy_from_matrix(sol.T_heading_pelvis[:3, :3])
        assert pitch == pytest.approx(base.pelvis_pitch, abs=0.05)
        # the waist pitch is only a posture prior (weight 0.8): the palm bends it as far as it needs
        assert 0.0 < sol.q_body[waist_pitch] <= ik.q_max[waist_pitch] + 1e-9
    assert abs(free.base_height - 0.64) > 0.02  # the free solve would not have chosen the first base
    with pytest.raises(InvalidInputError):
        BaseTarget(pelvis_height=0.1)
    with pytest.raises(InvalidInputError):
        BaseTarget(pelvis_height=0.7, pelvis_pitch=2.0)
