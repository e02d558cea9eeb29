"""Homogeneous 4×4 poses and the paper's composition operators.

The paper's footnote (§3.1): T1 ⊕ T2 = T1 · T2 and T1 ⊖ T2 = T2⁻¹ · T1.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hero.geometry.rotations import rotation_angle


def _as_pose(T: ArrayLike) -> NDArray[np.float64]:
    T = np.asarray(T, dtype=float)
    if T.shape[-2:] != (4, 4):
        raise ValueError(f"expected poses of shape (..., 4, 4), got {T.shape}")
    return T


def make_pose(R: ArrayLike | None = None, p: ArrayLike | None = None) -> NDArray[np.float64]:
    """A 4×4 pose from a rotation matrix and a translation (identity parts when omitted)."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = np.asarray(R, dtype=float)
    if p is not None:
        T[:3, 3] = np.asarray(p, dtype=float)
    return T


def rotation_of(T: ArrayLike) -> NDArray[np.float64]:
    return _as_pose(T)[..., :3, :3]


def translation_of(T: ArrayLike) -> NDArray[np.float64]:
    return _as_pose(T)[..., :3, 3]


def inverse(T: ArrayLike) -> NDArray[np.float64]:
    """Exact rigid inverse [Rᵀ, −Rᵀp]."""
    T = _as_pose(T)
    R = T[..., :3, :3]
    p = T[..., :3, 3]
    out = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, p)
    out[..., 3, 3] = 1.0
    return out


def compose(T1: ArrayLike, T2: ArrayLike) -> NDArray[np.float64]:
    """T1 ⊕ T2 = T1 · T2."""
    return _as_pose(T1) @ _as_pose(T2)


def inverse_compose(T1: ArrayLike, T2: ArrayLike) -> NDArray[np.float64]:
    """T1 ⊖ T2 = T2⁻¹ · T1: the pose of T1 seen from T2."""
    return inverse(T2) @ _as_pose(T1)


def pose_error(T_actual: ArrayLike, T_target: ArrayLike) -> tuple[float, float]:
    """(translation error in m, geodesic rotation error in rad) between two poses in one frame."""
    Ta, Tt = _as_pose(T_actual), _as_pose(T_target)
    dp = float(np.linalg.norm(Ta[:3, 3] - Tt[:3, 3]))
    dR = Tt[:3, :3].T @ Ta[:3, :3]
    return dp, float(rotation_angle(dR))
