"""Property-based tests of hero.geometry.se3 and hero.geometry.rotations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hero.geometry import (
    compose,
    inverse,
    inverse_compose,
    make_pose,
    matrix_from_quat,
    matrix_from_rot6d,
    matrix_from_rotvec,
    matrix_from_rpy,
    pose_error,
    quat_from_matrix,
    rot6d_from_matrix,
    rotation_angle,
    rotation_of,
    rotvec_from_matrix,
    rpy_from_matrix,
    translation_of,
)

settings.register_profile("hero", max_examples=60, deadline=None)
settings.load_profile("hero")

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
quats = st.lists(finite, min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1)
vec3 = st.lists(st.floats(-2.0, 2.0, allow_nan=False), min_size=3, max_size=3).map(np.array)


def axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' formula, written independently of the code under test."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


@st.composite
def rotations(draw) -> np.ndarray:
    return matrix_from_quat(np.array(draw(quats)))


@st.composite
def poses(draw) -> np.ndarray:
    return make_pose(draw(rotations()), draw(vec3))


def assert_rotation(R: np.ndarray, atol: float = 1e-9) -> None:
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=atol)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=atol)


# ---------------------------------------------------------------- SE(3)
@given(poses(), poses(), poses())
def test_compose_is_associative(T1, T2, T3):
    np.testing.assert_allclose(compose(compose(T1, T2), T3), compose(T1, compose(T2, T3)), atol=1e-9)


@given(poses())
def test_self_inverse_compose_is_identity(T):
    np.testing.assert_allclose(inverse_compose(T, T), np.eye(4), atol=1e-9)


@given(poses(), poses())
def test_compose_then_inverse_compose_recovers_second(T1, T2):
    # (T1 ⊕ T2) ⊖ T1 = T1⁻¹ · T1 · T2 = T2  (paper §3.1 footnote: T1 ⊖ T2 = T2⁻¹ T1)
    np.testing.assert_allclose(inverse_compose(compose(T1, T2), T1), T2, atol=1e-9)


@given(poses(), poses())
def test_inverse_compose_semantics(T1, T2):
    np.testing.assert_allclose(inverse_compose(T1, T2), np.linalg.inv(T2) @ T1, atol=1e-9)


@given(poses())
def test_inverse_round_trip_and_matches_numpy(T):
    np.testing.assert_allclose(inverse(inverse(T)), T, atol=1e-12)
    np.testing.assert_allclose(inverse(T), np.linalg.inv(T), atol=1e-9)
    np.testing.assert_allclose(compose(T, inverse(T)), np.eye(4), atol=1e-9)


def test_inverse_is_batched():
    rng = np.random.default_rng(0)
    Ts = np.stack([make_pose(matrix_from_quat(rng.normal(size=4)), rng.normal(size=3)) for _ in range(5)])
    inv = inverse(Ts)
    assert inv.shape == (5, 4, 4)
    for T, Ti in zip(Ts, inv):
        np.testing.assert_allclose(Ti @ T, np.eye(4), atol=1e-9)


@given(rotations(), vec3)
def test_make_pose_parts(R, p):
    T = make_pose(R, p)
    np.testing.assert_array_equal(rotation_of(T), R)
    np.testing.assert_array_equal(translation_of(T), p)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
    np.testing.assert_array_equal(make_pose(), np.eye(4))


def test_bad_pose_shape_raises():
    with pytest.raises(ValueError):
        inverse(np.eye(3))


# ---------------------------------------------------------------- quaternions
@given(quats)
def test_quat_matrix_round_trip_sign_canonical(q):
    q = np.array(q) / np.linalg.norm(q)
    R = matrix_from_quat(q)
    assert_rotation(R)
    q2 = quat_from_matrix(R)
    assert q2[0] >= 0
    assert np.linalg.norm(q2) == pytest.approx(1.0)
    expected = q if q[0] >= 0 else -q
    if abs(q[0]) > 1e-6:  # w = 0 leaves the sign ambiguous; compare matrices instead
        np.testing.assert_allclose(q2, expected, atol=1e-8)
    np.testing.assert_allclose(matrix_from_quat(q2), R, atol=1e-9)


@given(rotations())
def test_matrix_quat_round_trip(R):
    np.testing.assert_allclose(matrix_from_quat(quat_from_matrix(R)), R, atol=1e-9)


def test_quat_known_rotation_and_batch():
    # 90° about z: (cos 45°, 0, 0, sin 45°)
    q = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    np.testing.assert_allclose(matrix_from_quat(q), axis_angle([0, 0, 1], np.pi / 2), atol=1e-12)
    Rs = np.stack([np.eye(3), axis_angle([1, 0, 0], np.pi)])
    qs = quat_from_matrix(Rs)
    assert qs.shape == (2, 4)
    np.testing.assert_allclose(qs[0], [1, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(np.abs(qs[1]), [0, 1, 0, 0], atol=1e-12)
    with pytest.raises(ValueError):
        matrix_from_quat(np.zeros(4))


# ---------------------------------------------------------------- 6-D
@given(rotations())
def test_rot6d_round_trip(R):
    r6 = rot6d_from_matrix(R)
    np.testing.assert_allclose(r6, [R[0, 0], R[0, 1], R[1, 0], R[1, 1], R[2, 0], R[2, 1]])  # h08, ee_residual.py
    np.testing.assert_allclose(matrix_from_rot6d(r6), R, atol=1e-9)


@given(rotations(), st.lists(st.floats(-0.3, 0.3), min_size=6, max_size=6), st.floats(0.2, 5.0))
def test_rot6d_gram_schmidt_of_perturbed_input_is_rotation(R, noise, scale):
    r6 = scale * rot6d_from_matrix(R) + np.array(noise)
    R2 = matrix_from_rot6d(r6)
    assert_rotation(R2)
    # Gram–Schmidt keeps the direction of the first column
    a1 = r6.reshape(3, 2)[:, 0]
    np.testing.assert_allclose(R2[:, 0], a1 / np.linalg.norm(a1), atol=1e-9)


def test_rot6d_degenerate_raises():
    with pytest.raises(ValueError):
        matrix_from_rot6d(np.zeros(6))
    with pytest.raises(ValueError):
        matrix_from_rot6d([1, 2, 0, 0, 0, 0])  # parallel columns


# ---------------------------------------------------------------- roll-pitch-yaw
angles = st.floats(-np.pi + 1e-3, np.pi - 1e-3)


@given(angles, st.floats(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3), angles)
def test_rpy_round_trip(roll, pitch, yaw):
    R = matrix_from_rpy(roll, pitch, yaw)
    assert_rotation(R)
    np.testing.assert_allclose(rpy_from_matrix(R), [roll, pitch, yaw], atol=1e-7)


def test_rpy_order_is_z_y_x():
    r, p, y = 0.3, -0.2, 0.7
    expected = axis_angle([0, 0, 1], y) @ axis_angle([0, 1, 0], p) @ axis_angle([1, 0, 0], r)
    np.testing.assert_allclose(matrix_from_rpy(r, p, y), expected, atol=1e-12)


@given(angles, angles)
def test_rpy_gimbal_lock_still_reconstructs(roll, yaw):
    R = matrix_from_rpy(roll, np.pi / 2, yaw)
    np.testing.assert_allclose(matrix_from_rpy(*rpy_from_matrix(R)), R, atol=1e-7)


# ---------------------------------------------------------------- rotation angle
@given(vec3.filter(lambda v: np.linalg.norm(v) > 1e-3), st.floats(0.0, np.pi))
def test_rotation_angle_of_axis_angle(axis, angle):
    assert rotation_angle(axis_angle(axis, angle)) == pytest.approx(angle, abs=1e-9)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-6, 1e-4, np.pi - 1e-4, np.pi - 1e-7, np.pi])
def test_rotation_angle_near_zero_and_pi(angle):
    R = axis_angle([0.3, -0.5, 0.8], angle)
    assert rotation_angle(R) == pytest.approx(angle, abs=1e-9, rel=1e-6)


def test_rotation_angle_batched():
    Rs = np.stack([axis_angle([1, 0, 0], a) for a in (0.1, 0.5, 2.0)])
    np.testing.assert_allclose(rotation_angle(Rs), [0.1, 0.5, 2.0], atol=1e-12)


@given(vec3.filter(lambda v: np.linalg.norm(v) > 1e-3), st.floats(0.0, np.pi - 1e-6))
def test_rotvec_matches_rodrigues_both_ways(axis, angle):
    k = axis / np.linalg.norm(axis)
    R = axis_angle(k, angle)
    np.testing.assert_allclose(matrix_from_rotvec(angle * k), R, atol=1e-12)
    w = rotvec_from_matrix(R)
    np.testing.assert_allclose(matrix_from_rotvec(w), R, atol=1e-7)
    assert np.linalg.norm(w) == pytest.approx(angle, abs=1e-7)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-4, np.pi - 1e-4, np.pi])
def test_rotvec_near_zero_and_half_turn(angle):
    k = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    w = rotvec_from_matrix(axis_angle(k, angle))
    np.testing.assert_allclose(matrix_from_rotvec(w), axis_angle(k, angle), atol=1e-7)
    assert np.linalg.norm(w) == pytest.approx(angle, abs=1e-7)


def test_matrix_from_rotvec_is_batched():
    w = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 2.0, 0.0]])
    Rs = matrix_from_rotvec(w)
    assert Rs.shape == (3, 3, 3)
    np.testing.assert_allclose(Rs[0], np.eye(3))
    np.testing.assert_allclose(Rs[2], axis_angle([0, 1, 0], 2.0), atol=1e-12)


# ---------------------------------------------------------------- pose error
@given(poses(), vec3, vec3.filter(lambda v: np.linalg.norm(v) > 1e-3), st.floats(0.0, np.pi))
def test_pose_error_recovers_known_offsets(T, dp, axis, angle):
    Ta = T.copy()
    Ta[:3, 3] += dp
    Ta[:3, :3] = T[:3, :3] @ axis_angle(axis, angle)
    dt, dr = pose_error(Ta, T)
    assert dt == pytest.approx(np.linalg.norm(dp), abs=1e-9)
    assert dr == pytest.approx(angle, abs=1e-7)


@given(poses(), poses())
def test_pose_error_is_symmetric_and_zero_on_self(T1, T2):
    assert pose_error(T1, T1) == pytest.approx((0.0, 0.0), abs=1e-7)
    a, b = pose_error(T1, T2), pose_error(T2, T1)
    assert a == pytest.approx(b, abs=1e-7)
