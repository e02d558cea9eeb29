"""Kabsch–Umeyama: the rigid (optionally similarity) transform that best maps one point set onto another."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def kabsch_umeyama(
    points_src: ArrayLike, points_dst: ArrayLike, with_scale: bool = False
) -> tuple[NDArray[np.float64], float, float]:
    """Find T (4×4) and scale s minimising Σ‖dst_i − (s·R·src_i + t)‖².

    Returns (T_dst_src, scale, rmse). With ``with_scale=False`` the scale is fixed at 1 (Kabsch);
    otherwise it is Umeyama's closed form. Needs at least 3 non-collinear points.
    """
    src = np.asarray(points_src, dtype=float)
    dst = np.asarray(points_dst, dtype=float)
    if src.ndim != 2 or src.shape[1] != 3 or src.shape != dst.shape:
        raise ValueError(f"expected two (N, 3) arrays of equal shape, got {src.shape} and {dst.shape}")
    if src.shape[0] < 3:
        raise ValueError("need at least 3 point pairs")
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    H = xd.T @ xs / src.shape[0]
    U, S, Vt = np.linalg.svd(H)
    if S[1] < 1e-12 * max(S[0], 1e-300):
        raise ValueError("points are collinear or coincident; the rotation is not determined")
    D = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        D[2, 2] = -1.0
    R = U @ D @ Vt
    scale = float(np.trace(np.diag(S) @ D) / np.mean(np.sum(xs**2, axis=1))) if with_scale else 1.0
    t = mu_d - scale * R @ mu_s
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    resid = dst - (scale * src @ R.T + t)
    rmse = float(np.sqrt(np.mean(np.sum(resid**2, axis=1))))
    return T, scale, rmse
