"""Workspace analysis: the paper's grid, a geometric bound that never rejects a reachable point, and a
coarse analysis whose volumes and reachable points are consistent."""

from __future__ import annotations

import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.kinematics.batched_ik import BatchedIK, BatchedIkConfig
from hero.kinematics.workspace import WorkspaceConfig, WorkspaceGrid, analyse_workspace, outer_bound
from hero.robot.g1 import Hand


def test_paper_grid():
    g = WorkspaceGrid()
    assert g.shape == (51, 101, 76)  # x 0..1, y -1..1, z -0.5..1 at 0.02 m
    pts = g.points()
    assert pts.shape == (51 * 101 * 76, 3)
    np.testing.assert_allclose(pts.min(axis=0), [0.0, -1.0, -0.5])
    np.testing.assert_allclose(pts.max(axis=0), [1.0, 1.0, 1.0])
    assert g.voxel_volume == pytest.approx(8e-6)
    with pytest.raises(InvalidInputError, match="resolution"):
        WorkspaceGrid(resolution=0.0)


@pytest.mark.parametrize("waist", [False, True])
def test_bound_never_rejects_a_reachable_point(waist, robot):
    s = BatchedIK(Hand.LEFT, waist=waist, robot=robot, config=BatchedIkConfig(self_collision=False))
    b = outer_bound(s)
    rng = np.random.default_rng(0)
    q = s.chain.random_q(50_000, rng)
    q[: len(q) // 2] = np.where(rng.random((len(q) // 2, s.dof)) < 0.5, s.chain.lower, s.chain.upper)  # limits
    p = s.chain.fk(q).p
    assert b.may_reach(p, 0.0).all()
    # and within the tolerance of a reachable palm position
    d = rng.normal(size=p.shape)
    p_off = p + 0.005 * d / np.linalg.norm(d, axis=1, keepdims=True)
    assert b.may_reach(p_off, 0.005).all()
    # it does reject: points 1.5 m from the shoulders
    assert not b.may_reach(np.array([[1.0, -1.0, 1.0], [1.0, 1.0, -0.5]]), 0.005).any()


def test_bound_rejects_most_of_the_grid(robot):
    pts = WorkspaceGrid(resolution=0.05).points()
    s = BatchedIK(Hand.RIGHT, waist=False, robot=robot, config=BatchedIkConfig(self_collision=False))
    kept = outer_bound(s).may_reach(pts, 0.005).mean()
    assert 0.02 < kept < 0.2


@pytest.fixture(scope="module")
def coarse():
    cfg = WorkspaceConfig(grid=WorkspaceGrid(resolution=0.08), seed_samples=4000)
    return analyse_workspace(cfg)


def test_coarse_analysis_volumes_are_consistent(coarse):
    t = coarse.table()
    for key in ("arms_only", "arms_waist"):
        v = t[key]
        assert v["both"] >= max(v["single_left"], v["single_right"])
        assert v["both"] <= v["single_left"] + v["single_right"] + 1e-12
        assert v["single_left"] == pytest.approx(v["single_right"], rel=0.2)  # the G1 is near-symmetric
    assert t["arms_waist"]["single"] > 1.5 * t["arms_only"]["single"]  # the waist enlarges the workspace
    assert 0.05 < t["arms_only"]["single"] < 0.3 and 0.2 < t["arms_waist"]["single"] < 0.8
    # the waist-locked set is (nearly) inside the waist-enabled one
    for h in Hand:
        a, w = coarse.settings[(h, False)].reachable, coarse.settings[(h, True)].reachable
        assert (a & ~w).sum() <= 0.02 * a.sum()


def test_reachable_points_are_really_reached(coarse):
    """Re-solve the reachable points of one setting from scratch and check the palm lands on them."""
    s = BatchedIK(Hand.LEFT, waist=True)
    pts = coarse.config.grid.points()[coarse.settings[(Hand.LEFT, True)].reachable.ravel()]
    rng = np.random.default_rng(9)
    pick = pts[rng.choice(len(pts), size=min(100, len(pts)), replace=False)]
    r = s.solve_multistart(pick, s.seed_library(4000, rng).seeds(pick, 6))
    assert r.converged.mean() >= 0.97


def test_narrower_waist_yaw_limits_the_chain_and_the_volume(robot):
    s = BatchedIK(
        Hand.LEFT,
        waist=True,
        robot=robot,
        config=BatchedIkConfig(self_collision=False),
        narrower_limits={"waist_yaw_joint": (-0.5, 0.5)},
    )
    i = s.chain.names.index("waist_yaw_joint")
    assert (s.chain.lower[i], s.chain.upper[i]) == (-0.5, 0.5)
    wide = BatchedIK(Hand.LEFT, waist=True, robot=robot, config=BatchedIkConfig(self_collision=False))
    pts = WorkspaceGrid(resolution=0.1).points()
    assert outer_bound(s).may_reach(pts, 0.005).sum() < outer_bound(wide).may_reach(pts, 0.005).sum()
    with pytest.raises(InvalidInputError, match="not a variable"):
        BatchedIK(Hand.LEFT, waist=False, robot=robot, narrower_limits={"waist_yaw_joint": (-0.5, 0.5)})
    with pytest.raises(InvalidInputError, match="waist_yaw_limit"):
        WorkspaceConfig(waist_yaw_limit=-1.0)


def test_workers_give_the_same_masks(coarse):
    import dataclasses

    serial = analyse_workspace(dataclasses.replace(coarse.config, workers=1))
    assert coarse.config.workers == 2
    for key, s in coarse.settings.items():
        np.testing.assert_array_equal(serial.settings[key].reachable, s.reachable)
