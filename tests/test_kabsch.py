"""Tests of hero.geometry.kabsch: recovery of rigid and similarity transforms from noisy points."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hero.geometry import kabsch_umeyama, make_pose, matrix_from_quat, pose_error

settings.register_profile("hero_kabsch", max_examples=40, deadline=None)
settings.load_profile("hero_kabsch")


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    return make_pose(matrix_from_quat(rng.normal(size=4)), rng.uniform(-1.0, 1.0, 3))


@given(st.integers(0, 2**31 - 1), st.integers(5, 60), st.sampled_from([0.0, 1e-3, 1e-2]))
def test_recovers_rigid_transform_from_noisy_points(seed, n, noise):
    rng = np.random.default_rng(seed)
    T = _random_pose(rng)
    src = rng.uniform(-0.5, 0.5, (n, 3))
    dst = src @ T[:3, :3].T + T[:3, 3] + rng.normal(0.0, noise, (n, 3))
    T_est, s, rmse = kabsch_umeyama(src, dst)
    assert s == 1.0
    dt, dr = pose_error(T_est, T)
    # error bounds scale with the noise; loose constants avoid flakiness for few points
    assert dt <= 1e-9 + 20 * noise
    assert dr <= 1e-9 + 40 * noise
    # the residual RMSE of a least-squares fit is at most that of the true transform, and near σ·√3
    true_rmse = np.sqrt(np.mean(np.sum((dst - (src @ T[:3, :3].T + T[:3, 3])) ** 2, axis=1)))
    assert rmse <= true_rmse + 1e-12
    if noise > 0 and n >= 30:
        assert 0.5 * noise * np.sqrt(3) < rmse < 1.5 * noise * np.sqrt(3)
    np.testing.assert_allclose(T_est[3], [0, 0, 0, 1])
    assert np.linalg.det(T_est[:3, :3]) == pytest.approx(1.0)


@given(st.integers(0, 2**31 - 1), st.floats(0.3, 3.0))
def test_recovers_scale_when_enabled(seed, scale):
    rng = np.random.default_rng(seed)
    T = _random_pose(rng)
    src = rng.uniform(-0.5, 0.5, (40, 3))
    noise = 1e-3
    dst = scale * src @ T[:3, :3].T + T[:3, 3] + rng.normal(0.0, noise, (40, 3))
    T_est, s, rmse = kabsch_umeyama(src, dst, with_scale=True)
    assert s == pytest.approx(scale, rel=0.02)
    dt, dr = pose_error(T_est, T)
    assert dt < 0.02 and dr < 0.02
    assert rmse < 2 * noise * np.sqrt(3)


def test_exact_points_give_zero_rmse_and_handle_reflection_case():
    rng = np.random.default_rng(3)
    T = _random_pose(rng)
    src = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])  # minimal non-planar set
    dst = src @ T[:3, :3].T + T[:3, 3]
    T_est, _, rmse = kabsch_umeyama(src, dst)
    np.testing.assert_allclose(T_est, T, atol=1e-9)
    assert rmse < 1e-9
    # planar points: the SVD has a zero singular value and the det correction must still give a rotation
    planar = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    T_p, _, rmse_p = kabsch_umeyama(planar, planar @ T[:3, :3].T + T[:3, 3])
    np.testing.assert_allclose(T_p, T, atol=1e-9)
    assert rmse_p < 1e-9


def test_rejects_too_few_points():
    with pytest.raises(ValueError):
        kabsch_umeyama(np.zeros((2, 3)), np.zeros((2, 3)))


def test_rejects_collinear_points():
    line = np.outer(np.linspace(0, 1, 10), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="collinear"):
        kabsch_umeyama(line, line + 0.1)
    same = np.ones((5, 3))
    with pytest.raises(ValueError):
        kabsch_umeyama(same, same)


def test_rejects_mismatched_shapes():
    with pytest.raises(ValueError):
        kabsch_umeyama(np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError):
        kabsch_umeyama(np.zeros((4, 2)), np.zeros((4, 2)))
