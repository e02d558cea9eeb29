"""The table from depth: the support plane in the head camera's point cloud and the box it is the top of.

RANSAC finds near-horizontal planes (normal within ``max_tilt`` of the IMU's up) among the frame's points, largest
first; the table is the highest of them below the camera that carries enough points — the floor is the lowest. Its
inliers, kept to the largest connected patch on a grid, give the top's extent; in the heading frame the table is the
box from the floor up to that top, with its near edge where the patch begins. All from the frame: depth, the
intrinsics and the believed extrinsic, never the simulator's scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from hero.errors import InvalidInputError, PerceptionError
from hero.perception.pointcloud import cloud_from_frame
from hero.robot.camera import RGBDFrame


@dataclass(frozen=True)
class TableFitConfig:
    stride: int = 3  # every n-th pixel row and column
    iterations: int = 200  # RANSAC hypotheses per plane
    inlier_distance: float = 0.008  # m from the plane
    max_tilt_deg: float = 8.0  # plane normal within this of the up direction
    min_points: int = 400  # a plane needs this many inliers (at the stride) to count
    score_sample: int = 4000  # points each hypothesis is scored on
    max_planes: int = 3
    grid: float = 0.02  # m, cell of the patch's connectivity grid
    min_height_above_floor: float = 0.15  # m: a plane this close to the lowest one is the floor, not a table
    # m²: a table's visible top is at least this large; an object's top is smaller (the largest in the catalogue, a
    # kettle's lid or a book's top, is below 0.01 m²) but, near the camera, carries as many points at the stride
    min_area: float = 0.03
    seed: int = 0

    def __post_init__(self) -> None:
        if (
            self.stride < 1
            or self.iterations < 1
            or self.min_points < 3
            or not 1 <= self.max_planes <= 10
            or self.score_sample < 100
        ):
            raise InvalidInputError(
                "table fit: stride, iterations ≥ 1, min_points ≥ 3, max_planes in [1, 10], score_sample ≥ 100"
            )
        for name in ("inlier_distance", "grid", "min_height_above_floor", "min_area"):
            if not 0.0 < getattr(self, name) < 1.0:
                raise InvalidInputError(f"table fit {name} must lie in (0, 1) m, got {getattr(self, name)}")
        if not 0.0 < self.max_tilt_deg < 45.0:
            raise InvalidInputError(f"table fit max_tilt_deg must lie in (0, 45), got {self.max_tilt_deg}")


@dataclass(frozen=True)
class Plane:
    """n·p = d in the base frame (n unit, pointing up), with its inlier points."""

    normal: NDArray[np.float64]
    offset: float
    points: NDArray[np.float64]

    def height_of(self, up: NDArray) -> float:
        """The plane's height along ``up`` through its inliers (base frame)."""
        return float(np.median(self.points @ up))


@dataclass(frozen=True)
class TableEstimate:
    """The table's top plane and the points of its visible patch (base frame), and the floor plane if seen."""

    top: Plane
    patch: NDArray[np.float64]  # (N, 3) inliers of the largest connected patch
    floor: Plane | None
    up: NDArray[np.float64]

    def in_heading(self, T_heading_pelvis: NDArray) -> HeadingTable:
        """The table in the heading frame: top height above the floor z = 0, near edge and extent of the patch."""
        T = np.asarray(T_heading_pelvis, float)
        p = self.patch @ T[:3, :3].T + T[:3, 3]
        height = float(np.median(p[:, 2]))
        x0, x1 = np.percentile(p[:, 0], [0.5, 99.5])
        y0, y1 = np.percentile(p[:, 1], [0.5, 99.5])
        return HeadingTable(height=height, edge_x=float(x0), far_x=float(x1), y_min=float(y0), y_max=float(y1))


@dataclass(frozen=True)
class HeadingTable:
    """A table seen from the robot, in its heading frame (m): the top's height and the visible top's extent."""

    height: float
    edge_x: float  # near edge
    far_x: float
    y_min: float
    y_max: float

    def box(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(centre, half-size) of the table as an obstacle: the visible top, down to the floor."""
        c = ((self.edge_x + self.far_x) / 2, (self.y_min + self.y_max) / 2, self.height / 2)
        h = ((self.far_x - self.edge_x) / 2, (self.y_max - self.y_min) / 2, self.height / 2)
        return c, h


def horizontal_planes(points: NDArray, up: NDArray, cfg: TableFitConfig) -> list[Plane]:
    """Near-horizontal planes by RANSAC, most inliers first; each plane's inliers leave the pool."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    rng = np.random.default_rng(cfg.seed)
    pool = np.asarray(points, float)
    cos_tilt = np.cos(np.deg2rad(cfg.max_tilt_deg))
    planes = []
    for _ in range(cfg.max_planes):
        if len(pool) < cfg.min_points:
            break
        idx = rng.integers(0, len(pool), size=(cfg.iterations, 3))
        a, b, c = pool[idx[:, 0]], pool[idx[:, 1]], pool[idx[:, 2]]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n, axis=1)
        ok = norm > 1e-9
        n[ok] /= norm[ok, None]
        n *= np.sign(n @ up)[:, None]
        ok &= n @ up >= cos_tilt
        if not ok.any():
            break
        n, a = n[ok], a[ok]
        d = np.einsum("ij,ij->i", n, a)
        # hypotheses are scored on a random sample of the pool (the winner is refitted on all of it)
        sample = pool if len(pool) <= cfg.score_sample else pool[rng.choice(len(pool), cfg.score_sample, replace=False)]
        counts = (np.abs(sample @ n.T - d) < cfg.inlier_distance).sum(axis=0) * (len(pool) / len(sample))
        best = int(np.argmax(counts))
        if counts[best] < cfg.min_points:
            break
        inl = np.abs(pool @ n[best] - d[best]) < cfg.inlier_distance
        # least-squares refit on the inliers (the normal is the smallest principal axis)
        pts = pool[inl]
        centre = pts.mean(axis=0)
        normal = np.linalg.svd(pts - centre, full_matrices=False)[2][-1]
        normal *= np.sign(normal @ up)
        offset = float(normal @ centre)
        inl = np.abs(pool @ normal - offset) < cfg.inlier_distance
        planes.append(Plane(normal, offset, pool[inl]))
        pool = pool[~inl]
    return planes


def largest_patch(points: NDArray, up: NDArray, cell: float) -> NDArray:
    """The points of the largest 8-connected patch of a plane's inliers, on a grid of ``cell`` in the plane."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    e1 = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    uv = np.floor(np.stack([points @ e1, points @ e2], axis=1) / cell).astype(np.int64)
    uv -= uv.min(axis=0)
    grid = np.zeros(uv.max(axis=0) + 1, dtype=bool)
    grid[uv[:, 0], uv[:, 1]] = True
    labels, n = ndimage.label(grid, structure=np.ones((3, 3), dtype=bool))
    if n <= 1:
        return points
    lab = labels[uv[:, 0], uv[:, 1]]
    biggest = np.argmax(np.bincount(lab)[1:]) + 1
    return points[lab == biggest]


def patch_area(points: NDArray, up: NDArray, cell: float) -> float:
    """Area (m²) of the grid cells of ``cell`` in the plane that hold points."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    e1 = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    uv = np.floor(np.stack([points @ e1, points @ np.cross(up, e1)], axis=1) / cell).astype(np.int64)
    uv -= uv.min(axis=0)
    return len(np.unique(uv[:, 0] * (uv[:, 1].max() + 1) + uv[:, 1])) * cell * cell


def fit_table(frame: RGBDFrame, cfg: TableFitConfig | None = None, floor_height: float | None = None) -> TableEstimate:
    """The table in ``frame`` (see the module docstring); PerceptionError when no table is in view.

    ``floor_height``: the floor's height along up in the base frame, when the robot knows it (minus the pelvis
    height from odometry); otherwise the lowest plane in view is taken for the floor."""
    cfg = cfg or TableFitConfig()
    cloud = cloud_from_frame(frame, stride=cfg.stride)
    up = frame.up_base
    cam_h = float(frame.T_base_camera[:3, 3] @ up)
    pts = cloud.points[cloud.points @ up < cam_h - 0.05]
    planes = horizontal_planes(pts, up, cfg)
    if not planes:
        raise PerceptionError("no horizontal surface in view: the table could not be found in the depth image")
    heights = [p.height_of(up) for p in planes]
    floor_h = min(heights) if floor_height is None else min(min(heights), float(floor_height))
    floor = planes[int(np.argmin(heights))]
    tables = []
    for h, p in zip(heights, planes):
        if h > floor_h + cfg.min_height_above_floor:
            patch = largest_patch(p.points, up, cfg.grid)
            if patch_area(patch, up, cfg.grid) >= cfg.min_area:
                tables.append((h, p, patch))
    if not tables:
        raise PerceptionError("only the floor is in view: no table surface was found in the depth image")
    _, top, patch = max(tables, key=lambda t: t[0])
    floor_plane = floor if floor is not top and floor.height_of(up) < floor_h + cfg.min_height_above_floor else None
    return TableEstimate(top, patch, floor_plane, up)
