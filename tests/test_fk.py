"""Analytical FK against the simulator's own kinematics, and Jacobians against finite differences."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.geometry.rotations import matrix_from_rpy
from hero.geometry.se3 import inverse
from hero.kinematics.fk import Kinematics
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.sim.plant import Plant


@pytest.fixture(scope="module")
def kin() -> Kinematics:
    return Kinematics()


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant()


def _random_q(kin: Kinematics, rng: np.random.Generator) -> np.ndarray:
    lo, hi = kin.robot.body_lower_limits, kin.robot.body_upper_limits
    return rng.uniform(lo, hi)


def _place(plant: Plant, q: np.ndarray, T_world_pelvis: np.ndarray) -> None:
    r = plant.privileged.robot
    plant.privileged.data.qpos[r.free_qpos : r.free_qpos + 3] = T_world_pelvis[:3, 3]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, T_world_pelvis[:3, :3].ravel())
    plant.privileged.data.qpos[r.free_qpos + 3 : r.free_qpos + 7] = quat
    plant.privileged.data.qpos[r.body.qpos] = q
    mujoco.mj_forward(plant.privileged.model, plant.privileged.data)


def _random_pelvis(rng: np.random.Generator) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = matrix_from_rpy(*rng.uniform(-0.5, 0.5, 3))
    T[:3, 3] = rng.uniform(-1.0, 1.0, 3) + [0, 0, 1.0]
    return T


def test_palm_and_sole_match_the_simulator(kin: Kinematics, plant: Plant) -> None:
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = _random_q(kin, rng)
        T_wp = _random_pelvis(rng)
        _place(plant, q, T_wp)
        T_pw = inverse(plant.privileged.pelvis_pose())
        for h in Hand:
            sim_palm = T_pw @ plant.privileged.palm_pose(h)
            np.testing.assert_allclose(kin.T_pelvis_palm(h, q), sim_palm, atol=1e-9)
            sim_sole = T_pw @ plant.privileged.site_pose(plant.privileged.robot.sole_site[h])
            np.testing.assert_allclose(kin.T_pelvis_sole(h, q), sim_sole, atol=1e-9)


def test_com_matches_the_simulator(kin: Kinematics, plant: Plant) -> None:
    rng = np.random.default_rng(1)
    q = _random_q(kin, rng)
    T_wp = _random_pelvis(rng)
    _place(plant, q, T_wp)
    com_world = plant.privileged.data.subtree_com[plant.privileged.robot.pelvis_body]
    T_pw = inverse(plant.privileged.pelvis_pose())
    np.testing.assert_allclose(kin.com_in_pelvis(q), T_pw[:3, :3] @ com_world + T_pw[:3, 3], atol=1e-9)
    assert kin.total_mass == pytest.approx(plant.privileged.model.body_subtreemass[plant.privileged.robot.pelvis_body])


def test_whole_body_pose_in_heading_frame(kin: Kinematics, plant: Plant) -> None:
    rng = np.random.default_rng(2)
    q = _random_q(kin, rng)
    T_wp = _random_pelvis(rng)
    _place(plant, q, T_wp)
    wb = kin.whole_body_pose(q, plant.privileged.pelvis_pose())
    for h in Hand:
        np.testing.assert_allclose(wb.palms[h], plant.privileged.palm_pose(h), atol=1e-9)
        np.testing.assert_allclose(
            wb.soles[h], plant.privileged.site_pose(plant.privileged.robot.sole_site[h]), atol=1e-9
        )
    np.testing.assert_allclose(wb.com, plant.privileged.data.subtree_com[plant.privileged.robot.pelvis_body], atol=1e-9)


def test_standing_pelvis_pose_matches_the_plant_reset(kin: Kinematics, plant: Plant) -> None:
    plant.reset()
    np.testing.assert_allclose(kin.standing_pelvis_pose(), plant.privileged.pelvis_pose(), atol=1e-9)
    q = g1.default_body_pose()
    T0 = kin.standing_pelvis_pose()
    wb = kin.whole_body_pose(q, T0)
    for h in Hand:  # both soles flat on the floor
        np.testing.assert_allclose(wb.soles[h][2, 3], 0.0, atol=1e-12)
        np.testing.assert_allclose(wb.soles[h][:3, 2], [0.0, 0.0, 1.0], atol=1e-9)
    # the heading origin lies midway between the ankles
    ankles = [(T0 @ kin.T_pelvis_body(g1.FOOT_BODY[h], q))[:2, 3] for h in Hand]
    np.testing.assert_allclose(np.mean(ankles, axis=0), 0.0, atol=1e-12)


def _rotvec(R: np.ndarray) -> np.ndarray:
    angle = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return w / 2 if angle < 1e-9 else w * angle / (2 * np.sin(angle))


@pytest.mark.parametrize("hand", list(Hand))
def test_palm_jacobian_matches_finite_differences(kin: Kinematics, hand: Hand) -> None:
    rng = np.random.default_rng(3)
    q = g1.default_body_pose() + rng.uniform(-0.3, 0.3, g1.NUM_BODY_JOINTS)
    J = kin.palm_jacobian(hand, q)
    assert J.shape == (6, 17)
    eps = 1e-6
    J_fd = np.zeros((6, 17))
    for k in range(17):
        dq = np.zeros(g1.NUM_BODY_JOINTS)
        dq[12 + k] = eps
        Tp, Tm = kin.T_pelvis_palm(hand, q + dq), kin.T_pelvis_palm(hand, q - dq)
        J_fd[:3, k] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * eps)
        J_fd[3:, k] = _rotvec(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * eps)
    np.testing.assert_allclose(J, J_fd, atol=1e-6)
    # the other arm never moves this palm, and the legs do not move it in the pelvis frame
    other = g1.ARM_SLICE[Hand.RIGHT if hand is Hand.LEFT else Hand.LEFT]
    J_body = kin.palm_jacobian_body(hand, q)
    assert np.all(J_body[:, other] == 0.0)
    assert np.all(J_body[:, g1.LOWER_BODY_SLICE] == 0.0)


@pytest.mark.parametrize("hand", list(Hand))
def test_batched_palm_fk_matches_mujoco(kin: Kinematics, hand: Hand) -> None:
    rng = np.random.default_rng(3)
    q = rng.uniform(kin.robot.body_lower_limits, kin.robot.body_upper_limits, (25, 29))
    batch = kin.T_pelvis_palm_batch(hand, q)
    assert batch.shape == (25, 4, 4)
    for k in range(len(q)):
        np.testing.assert_allclose(batch[k], kin.T_pelvis_palm(hand, q[k]), atol=1e-12)
    with pytest.raises(InvalidInputError):
        kin.T_pelvis_palm_batch(hand, q[0])


def test_cache_does_not_leak_between_configurations(kin: Kinematics) -> None:
    q1 = g1.default_body_pose()
    q2 = q1.copy()
    q2[18] += 0.5  # left elbow
    a = kin.T_pelvis_palm(Hand.LEFT, q1)
    b = kin.T_pelvis_palm(Hand.LEFT, q2)
    assert np.linalg.norm(a[:3, 3] - b[:3, 3]) > 0.05
    np.testing.assert_allclose(kin.T_pelvis_palm(Hand.LEFT, q1), a, atol=0)


def test_finger_pose_moves_the_com_not_the_palm(kin: Kinematics) -> None:
    k = Kinematics(kin.robot)
    q = g1.default_body_pose()
    palm0, com0 = k.T_pelvis_palm(Hand.LEFT, q), k.com_in_pelvis(q)
    k.set_hand_pose(Hand.LEFT, g1.hand_pose(Hand.LEFT, 1.0))
    np.testing.assert_allclose(k.T_pelvis_palm(Hand.LEFT, q), palm0, atol=1e-12)
    assert np.linalg.norm(k.com_in_pelvis(q) - com0) > 1e-5


def test_invalid_inputs_are_rejected(kin: Kinematics) -> None:
    with pytest.raises(InvalidInputError, match="29"):
        kin.T_pelvis_palm(Hand.LEFT, np.zeros(17))
    with pytest.raises(InvalidInputError, match="finite"):
        kin.com_in_pelvis(np.full(29, np.nan))
    with pytest.raises(InvalidInputError, match="4x4"):
        kin.whole_body_pose(np.zeros(29), np.eye(3))
    with pytest.raises(InvalidInputError):
        kin.set_hand_pose(Hand.LEFT, np.zeros(6))
