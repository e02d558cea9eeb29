"""Point clouds from an RGB-D frame: back-projection into the base frame, voxel downsampling, normals and
the gravity-aligned support (table) height.

Only the frame's depth, colour, mask, intrinsics and extrinsic are used — never the simulator's model.
Pixels with no depth return (0, NaN or inf) are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError, PerceptionError
from hero.robot.camera import CameraIntrinsics, RGBDFrame


@dataclass
class PointCloud:
    """Points (N×3, base frame, m), their colours (N×3 uint8) and source pixels (N×2, row/col)."""

    points: NDArray[np.float64]
    colors: NDArray[np.uint8]
    pixels: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def subset(self, keep: NDArray) -> PointCloud:
        return PointCloud(self.points[keep], self.colors[keep], self.pixels[keep])


def backproject(depth: NDArray, intr: CameraIntrinsics) -> NDArray[np.float64]:
    """Camera-frame points (H×W×3) for a z-depth image; invalid pixels give NaN."""
    d = np.asarray(depth, dtype=float)
    if d.shape != (intr.height, intr.width):
        raise InvalidInputError(f"depth must be {intr.height}×{intr.width}, got {d.shape}")
    d = np.where(np.isfinite(d) & (d > 0), d, np.nan)
    v, u = np.mgrid[0 : intr.height, 0 : intr.width]
    x = (u - intr.cx) / intr.fx * d
    y = (v - intr.cy) / intr.fy * d
    return np.stack([x, y, d], axis=-1)


def cloud_from_frame(frame: RGBDFrame, mask: NDArray[np.bool_] | None = None, stride: int = 1) -> PointCloud:
    """The frame's valid depth pixels (inside ``mask`` if given, every ``stride``-th row and column, never on the
    robot's own body when the frame marks it) as points in the base frame."""
    if stride < 1:
        raise InvalidInputError(f"stride must be at least 1, got {stride}")
    intr = frame.intrinsics
    sel = np.zeros((intr.height, intr.width), bool)
    sel[::stride, ::stride] = True
    if mask is not None:
        if mask.shape != sel.shape:
            raise InvalidInputError(f"mask must be {sel.shape}, got {mask.shape}")
        sel &= mask.astype(bool)
    d = frame.depth
    sel &= np.isfinite(d) & (d > 0)
    if frame.robot_mask is not None:
        sel &= ~frame.robot_mask
    rows, cols = np.nonzero(sel)
    z = d[rows, cols].astype(float)
    p_cam = np.stack([(cols - intr.cx) / intr.fx * z, (rows - intr.cy) / intr.fy * z, z], axis=1)
    T = frame.T_base_camera
    p_base = p_cam @ T[:3, :3].T + T[:3, 3]
    return PointCloud(p_base, frame.rgb[rows, cols].copy(), np.stack([rows, cols], axis=1))


def voxel_downsample(points: NDArray, voxel: float) -> NDArray[np.int64]:
    """Indices of one point per occupied voxel (the first met), for an even density."""
    if voxel <= 0:
        raise InvalidInputError(f"voxel size must be positive, got {voxel}")
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    keys = np.floor(points / voxel).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]  # one integer per voxel
    _, first = np.unique(flat, return_index=True)
    return np.sort(first)


def estimate_normals(points: NDArray, viewpoint: NDArray, k: int = 12) -> tuple[NDArray, NDArray]:
    """Unit surface normals by PCA over the k nearest neighbours, turned towards ``viewpoint`` (the camera
    centre, so they point out of the surface the camera sees), and the surface variation
    λ_min / Σλ (0 on a plane, up to 1/3 on noise) of each neighbourhood."""
    from scipy.spatial import cKDTree

    n = len(points)
    if n < 3:
        raise PerceptionError(f"need at least 3 points to estimate normals, got {n}")
    k = min(k, n)
    _, idx = cKDTree(points).query(points, k=k)
    nb = points[idx]  # n×k×3
    centred = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", centred, centred) / k
    evals, evecs = np.linalg.eigh(cov)
    normals = evecs[:, :, 0]
    flip = np.einsum("ni,ni->n", normals, viewpoint - points) < 0
    normals[flip] *= -1
    variation = evals[:, 0] / np.maximum(evals.sum(axis=1), 1e-12)
    return normals, variation


def support_height(
    scene_points: NDArray, object_points: NDArray, up: NDArray, radius: float = 0.25, bin_size: float = 0.004
) -> float:
    """Gravity-aligned height (along ``up``, base frame) of the surface the object stands on.

    The most populated height bin among the non-object points within ``radius`` (horizontally) of the
    object and no higher than the object's lowest visible point + 2 cm: a table top is the largest flat
    patch around what stands on it. The bin is refined by the median of its points.
    """
    up = np.asarray(up, float) / np.linalg.norm(up)
    if len(object_points) == 0:
        raise PerceptionError("the object has no valid depth points")
    h_obj = object_points @ up
    centre = object_points.mean(axis=0)
    rel = scene_points - centre
    h = scene_points @ up
    horizontal = np.linalg.norm(rel - np.outer(rel @ up, up), axis=1)
    cand = h[(horizontal < radius) & (h <= h_obj.min() + 0.02)]
    if len(cand) < 20:
        raise PerceptionError("too few depth points around the object to find the surface it stands on")
    bins = np.floor(cand / bin_size).astype(np.int64)
    vals, counts = np.unique(bins, return_counts=True)
    best = vals[np.argmax(counts)]
    near = cand[np.abs(cand - (best + 0.5) * bin_size) <= bin_size]
    return float(np.median(near))
