"""Batched IK: the vectorised chain matches MuJoCo's FK, known reachable targets are solved within the
tolerance and the joint limits, unreachable ones are not, the active set does not stall at a bound, the
sphere self-collision check agrees with a brute-force pairwise test, and the quick reach check refuses
far targets only."""

from __future__ import annotations

import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.kinematics.batched_ik import BatchedIK, BatchedIkConfig, QuickReachConfig, quick_reachability
from hero.kinematics.fk import Kinematics
from hero.kinematics.ik import target_pose
from hero.robot import g1
from hero.robot.g1 import Hand


@pytest.fixture(scope="module")
def left_waist():
    return BatchedIK(Hand.LEFT, waist=True)


@pytest.fixture(scope="module")
def right_locked():
    return BatchedIK(Hand.RIGHT, waist=False)


def _collision_free_targets(solver, n, rng, rot=False):
    q = solver.chain.random_q(4 * n, rng)
    q = q[~solver.in_collision(q)][:n]
    f = solver.chain.fk(q)
    return q, f.p, f.R


@pytest.mark.parametrize("hand", list(Hand))
def test_chain_fk_and_jacobian_match_mujoco(hand, robot):
    kin = Kinematics(robot)
    s = BatchedIK(hand, waist=True, robot=robot, config=BatchedIkConfig(self_collision=False))
    rng = np.random.default_rng(1)
    q = s.chain.random_q(8, rng)
    f = s.chain.fk(q, jacobian=True)
    qb = s.q_body(q)
    for i in range(len(q)):
        T = kin.T_pelvis_palm(hand, qb[i])
        np.testing.assert_allclose(f.p[i], T[:3, 3], atol=1e-12)
        np.testing.assert_allclose(f.R[i], T[:3, :3], atol=1e-12)
        J = kin.palm_jacobian_body(hand, qb[i])[:, s.body_index]
        np.testing.assert_allclose(f.jacobian[i], J, atol=1e-10)


def test_waist_locked_has_14_dof_setting(right_locked, left_waist):
    assert right_locked.dof == 7 and left_waist.dof == 10  # + the idle arm's 7 = 14 / 17 upper-body joints
    assert all(n not in right_locked.chain.names for n in g1.WAIST_JOINTS)
    qb = right_locked.q_body(right_locked.chain.random_q(3, np.random.default_rng(0)))
    np.testing.assert_array_equal(qb[:, g1.WAIST_SLICE], 0.0)


@pytest.mark.parametrize("fixture", ["left_waist", "right_locked"])
def test_known_reachable_targets_are_solved_within_limits(fixture, request):
    s = request.getfixturevalue(fixture)
    rng = np.random.default_rng(2)
    _, p, _ = _collision_free_targets(s, 300, rng)
    seeds = s.seed_library(3000, rng).seeds(p, s.config.starts)
    r = s.solve_multistart(p, seeds)
    assert r.converged.mean() >= 0.99
    assert np.all(r.position_error[r.converged] <= s.config.position_tolerance)
    assert np.all(r.q >= s.chain.lower - 1e-12) and np.all(r.q <= s.chain.upper + 1e-12)
    assert not s.in_collision(r.q[r.converged]).any()
    np.testing.assert_allclose(s.chain.fk(r.q).p[r.converged], p[r.converged], atol=s.config.position_tolerance)


def test_unreachable_targets_are_not_reported_reached(left_waist):
    s = left_waist
    rng = np.random.default_rng(3)
    d = rng.normal(size=(50, 3))
    p = 1.3 * d / np.linalg.norm(d, axis=1, keepdims=True)  # 1.3 m from the pelvis: beyond torso + arm
    r = s.solve_multistart(p, s.seed_library(2000, rng).seeds(p, 3))
    assert not r.converged.any()
    assert np.all(r.position_error > 0.3)


def test_active_set_reaches_targets_that_need_joints_at_their_limits(right_locked):
    s = BatchedIK(Hand.RIGHT, waist=False, config=BatchedIkConfig(self_collision=False), robot=right_locked.robot)
    rng = np.random.default_rng(4)
    q = s.chain.random_q(200, rng)
    k = rng.integers(s.dof, size=len(q))
    q[np.arange(len(q)), k] = np.where(rng.random(len(q)) < 0.5, s.chain.lower[k], s.chain.upper[k])
    p = s.chain.fk(q).p
    r = s.solve(p, np.tile(s.q_default, (len(p), 1)))
    assert r.converged.mean() >= 0.9  # one start from the default pose
    r4 = s.solve_multistart(p, s.seed_library(3000, rng).seeds(p, 4))
    assert r4.converged.mean() >= 0.99
    assert np.all(r4.q >= s.chain.lower) and np.all(r4.q <= s.chain.upper)


def test_full_pose_mode(left_waist):
    s = left_waist
    rng = np.random.default_rng(5)
    _, p, R = _collision_free_targets(s, 120, rng)
    r = s.solve_multistart(p, s.seed_library(3000, rng).seeds(p, 4), R_target=R)
    assert r.converged.mean() >= 0.95
    ok = r.converged
    assert np.all(r.rotation_error[ok] <= s.config.rotation_tolerance)
    f = s.chain.fk(r.q[ok])
    cos = (np.trace(np.matmul(R[ok], f.R.transpose(0, 2, 1)), axis1=1, axis2=2) - 1) / 2
    assert np.all(np.arccos(np.clip(cos, -1, 1)) <= s.config.rotation_tolerance + 1e-9)


def test_sphere_check_matches_brute_force_pairs(left_waist):
    s = left_waist
    c = s.collision
    rng = np.random.default_rng(6)
    q = s.chain.random_q(400, rng)
    f = s.chain.fk(q, bodies=True)
    fast = c.in_collision(f)
    # brute force: every moving sphere against every partner sphere of every grid, in the pelvis frame
    slow = np.zeros(len(q), dtype=bool)
    for frame, cols, grid in c._tests:
        for col in cols:
            i = c._moving[col]
            a = int(c._anchor[i])
            x = np.einsum("nij,j->ni", f.body_R[a], c._local[i]) + f.body_p[a]
            if frame >= 0:
                x = np.einsum("nji,nj->ni", f.body_R[frame], x - f.body_p[frame])
            d = np.linalg.norm(x[:, None] - grid.centers[None], axis=2) - grid.radii[None]
            slow |= d.min(axis=1) < c._radius[i] + c.clearance
    np.testing.assert_array_equal(fast, slow)
    assert 0.05 < fast.mean() < 0.95  # random arm configurations: some collide, some do not


def test_collisions_are_detected_where_expected(left_waist):
    s = left_waist
    assert not s.in_collision(s.q_default[None])[0]  # the default pose is collision-free
    # left arm swung across the chest and folded: the hand enters the torso / right arm
    q = s.q_default.copy()
    names = s.chain.names
    q[names.index("left_shoulder_roll_joint")] = -1.2
    q[names.index("left_elbow_joint")] = 2.0
    q[names.index("left_shoulder_pitch_joint")] = -0.3
    assert s.in_collision(q[None])[0]


def test_bad_inputs_are_refused(left_waist):
    with pytest.raises(InvalidInputError, match="position_tolerance"):
        BatchedIkConfig(position_tolerance=0.0)
    with pytest.raises(InvalidInputError, match="starts"):
        BatchedIkConfig(starts=0)
    with pytest.raises(InvalidInputError, match="shape"):
        left_waist.solve(np.zeros((2, 2)), np.zeros((2, left_waist.dof)))
    with pytest.raises(InvalidInputError, match="joint limits"):
        left_waist.solve(np.zeros((1, 3)), np.full((1, left_waist.dof), 9.0))
    with pytest.raises(InvalidInputError, match="4×4"):
        quick_reachability(Hand.LEFT, np.zeros(5))


def test_quick_reachability_refuses_far_targets_only():
    far = quick_reachability(Hand.RIGHT, target_pose(Hand.RIGHT, (1.6, -0.2, 0.9)))
    assert not far.reachable and far.position_residual > 0.01 and "best residual" in far.reason
    low = quick_reachability(Hand.LEFT, (0.3, 0.2, -0.3))  # below the floor
    assert not low.reachable
    for p in ((0.40, -0.20, 0.85), (0.45, -0.30, 0.70), (0.35, -0.15, 1.0)):  # benchmark-style targets
        assert quick_reachability(Hand.RIGHT, target_pose(Hand.RIGHT, p, pitch=-0.2)).reachable
    with pytest.raises(InvalidInputError):
        QuickReachConfig(starts=0)


@pytest.mark.parametrize("fixture", ["left_waist", "right_locked"])
def test_deep_inside_body_precheck_is_exact(fixture, request):
    """Targets flagged as surely colliding are never the palm of a collision-free configuration, and
    every flagged target does collide when reached."""
    s = request.getfixturevalue(fixture)
    rng = np.random.default_rng(7)
    q = s.chain.random_q(20_000, rng)
    free = ~s.in_collision(q)
    p = s.chain.fk(q).p
    assert not s.collision.surely_colliding(p[free], 0.0).any()
    flagged = s.collision.surely_colliding(p, 0.0)
    assert flagged.any() and not free[flagged].any()
