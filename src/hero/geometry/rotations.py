"""Rotation conversions. Quaternions are (w, x, y, z), MuJoCo's order (DESIGN.md conventions)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray


def _as_matrix(R: ArrayLike) -> NDArray[np.float64]:
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"expected rotation matrices of shape (..., 3, 3), got {R.shape}")
    return R


def matrix_from_quat(quat_wxyz: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix from a unit quaternion (w, x, y, z); normalises the input."""
    q = np.asarray(quat_wxyz, dtype=float)
    if q.shape == (4,):  # the 50 Hz hot path: one quaternion, no broadcasting machinery
        n = float(np.sqrt(q @ q))
        if n < 1e-12:
            raise ValueError("zero-norm quaternion")
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, q / n)
        return R.reshape(3, 3)
    if q.shape[-1] != 4:
        raise ValueError(f"expected quaternions of shape (..., 4), got {q.shape}")
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise ValueError("zero-norm quaternion")
    w, x, y, z = np.moveaxis(q / n, -1, 0)
    R = np.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    )
    return R.reshape(q.shape[:-1] + (3, 3))


def quat_from_matrix(R: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion (w, x, y, z) with w ≥ 0 from a rotation matrix (or a stack of them; Shepperd's method)."""
    R = _as_matrix(R)
    if R.shape == (3, 3):  # the common case, in MuJoCo's C code
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
        return q if q[0] >= 0 else -q
    flat = R.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for i, M in enumerate(flat):
        tr = M[0, 0] + M[1, 1] + M[2, 2]
        if tr > 0:
            s = 2.0 * np.sqrt(tr + 1.0)
            q = [0.25 * s, (M[2, 1] - M[1, 2]) / s, (M[0, 2] - M[2, 0]) / s, (M[1, 0] - M[0, 1]) / s]
        elif M[0, 0] > M[1, 1] and M[0, 0] > M[2, 2]:
            s = 2.0 * np.sqrt(1.0 + M[0, 0] - M[1, 1] - M[2, 2])
            q = [(M[2, 1] - M[1, 2]) / s, 0.25 * s, (M[0, 1] + M[1, 0]) / s, (M[0, 2] + M[2, 0]) / s]
        elif M[1, 1] > M[2, 2]:
            s = 2.0 * np.sqrt(1.0 + M[1, 1] - M[0, 0] - M[2, 2])
            q = [(M[0, 2] - M[2, 0]) / s, (M[0, 1] + M[1, 0]) / s, 0.25 * s, (M[1, 2] + M[2, 1]) / s]
        else:
            s = 2.0 * np.sqrt(1.0 + M[2, 2] - M[0, 0] - M[1, 1])
            q = [(M[1, 0] - M[0, 1]) / s, (M[0, 2] + M[2, 0]) / s, (M[1, 2] + M[2, 1]) / s, 0.25 * s]
        q = np.asarray(q)
        q /= np.linalg.norm(q)
        out[i] = q if q[0] >= 0 else -q
    return out.reshape(R.shape[:-2] + (4,))


def rot6d_from_matrix(R: ArrayLike) -> NDArray[np.float64]:
    """6-D representation (Zhou et al. 2019): the first two columns, flattened row by row.

    Order [R00, R01, R10, R11, R20, R21], as the authors' h08 observation term (hero_isaacsim/utils/ee_residual.py).
    """
    R = _as_matrix(R)
    return R[..., :, :2].reshape(R.shape[:-2] + (6,))


def matrix_from_rot6d(r6: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix from the 6-D representation via Gram–Schmidt (inverse of rot6d_from_matrix)."""
    r6 = np.asarray(r6, dtype=float)
    if r6.shape[-1] != 6:
        raise ValueError(f"expected 6-D rotations of shape (..., 6), got {r6.shape}")
    cols = r6.reshape(r6.shape[:-1] + (3, 2))
    a1, a2 = cols[..., 0], cols[..., 1]
    n1 = np.linalg.norm(a1, axis=-1, keepdims=True)
    if np.any(n1 < 1e-12):
        raise ValueError("degenerate 6-D rotation: first column is zero")
    b1 = a1 / n1
    a2p = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    n2 = np.linalg.norm(a2p, axis=-1, keepdims=True)
    if np.any(n2 < 1e-12):
        raise ValueError("degenerate 6-D rotation: columns are parallel")
    b2 = a2p / n2
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-1)


def matrix_from_rpy(roll: float, pitch: float, yaw: float) -> NDArray[np.float64]:
    """R = Rz(yaw) · Ry(pitch) · Rx(roll) (extrinsic x-y-z)."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def rpy_from_matrix(R: ArrayLike) -> NDArray[np.float64]:
    """(roll, pitch, yaw) such that matrix_from_rpy(*rpy) == R (pitch in [-π/2, π/2])."""
    R = _as_matrix(R)
    pitch = np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))
    if abs(np.cos(pitch)) > 1e-9:
        roll = np.arctan2(R[2, 1], R[2, 2])
        yaw = np.arctan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything into yaw
        roll = 0.0
        yaw = np.arctan2(-R[0, 1], R[1, 1])
    return np.array([roll, pitch, yaw])


def rotation_angle(R: ArrayLike) -> NDArray[np.float64] | float:
    """Geodesic angle (rad, in [0, π]) of a rotation matrix: the angle of its axis-angle form."""
    R = _as_matrix(R)
    cos = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    # arctan2 of (|sin|, cos) is accurate near 0 and π, unlike arccos alone.
    skew = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    sin = np.linalg.norm(skew, axis=-1) / 2.0
    ang = np.arctan2(sin, cos)
    return float(ang) if np.ndim(ang) == 0 else ang


def rotvec_from_matrix(R: ArrayLike) -> NDArray[np.float64]:
    """Rotation vector (axis · angle, angle in [0, π]) of one rotation matrix, robust near 0 and π.
    Scalar math (a couple of microseconds): it runs in the IK, the planner and the leg IK's inner loops."""
    R = np.asarray(R, dtype=float)
    wx, wy, wz = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    s = 0.5 * math.sqrt(wx * wx + wy * wy + wz * wz)
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    angle = math.atan2(s, c)
    if s > 1e-6:
        k = angle / (2.0 * s)
        return np.array([wx * k, wy * k, wz * k])
    if c > 0:  # near identity
        return np.array([0.5 * wx, 0.5 * wy, 0.5 * wz])
    # near π: the axis from the symmetric part
    w = np.array([wx, wy, wz])
    B = 0.5 * (R + np.eye(3))
    axis = np.sqrt(np.clip(np.diag(B), 0.0, None))
    i = int(np.argmax(axis))
    axis = B[i] / max(axis[i], 1e-12)
    axis /= np.linalg.norm(axis)
    if axis @ w < 0:
        axis = -axis
    return axis * angle


def matrix_from_rotvec(w: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices (…, 3, 3) of rotation vectors (…, 3), by Rodrigues' formula."""
    w = np.asarray(w, dtype=float)
    angle = np.linalg.norm(w, axis=-1)[..., None, None]
    k = w / np.where(angle[..., 0] > 1e-12, angle[..., 0], 1.0)
    zero = np.zeros(k.shape[:-1])
    K = np.stack(
        [
            np.stack([zero, -k[..., 2], k[..., 1]], -1),
            np.stack([k[..., 2], zero, -k[..., 0]], -1),
            np.stack([-k[..., 1], k[..., 0], zero], -1),
        ],
        -2,
    )
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def yaw_of(R: ArrayLike) -> float:
    """Heading angle of a rotation: the direction its x-axis points to in the ground (x–y) plane."""
    R = _as_matrix(R)
    return math.atan2(R[1, 0], R[0, 0])


def floor_pose(T: ArrayLike) -> NDArray[np.float64]:
    """A pose levelled onto the floor z = 0 with its heading and horizontal position kept (a sole standing flat)."""
    T = np.asarray(T, dtype=float)
    out = np.eye(4)
    out[:3, :3] = yaw_rotation(yaw_of(T[:3, :3]))
    out[:2, 3] = T[:2, 3]
    return out


def yaw_rotation(yaw: float) -> NDArray[np.float64]:
    """R_z(yaw)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def remove_yaw(R: ArrayLike) -> NDArray[np.float64]:
    """The tilt of a rotation: R_z(−yaw(R)) · R, which has zero heading and the same gravity direction."""
    R = _as_matrix(R)
    return yaw_rotation(-yaw_of(R)) @ R


def skew(v: ArrayLike) -> NDArray[np.float64]:
    """The cross-product matrix [v]×, so that skew(v) @ u = v × u."""
    v = np.asarray(v, dtype=float)
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def quat_multiply(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """The Hamilton product a ⊗ b of two (w, x, y, z) quaternions (the rotation b, then a)."""
    w1, x1, y1, z1 = np.asarray(a, dtype=float)
    w2, x2, y2, z2 = np.asarray(b, dtype=float)
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )
