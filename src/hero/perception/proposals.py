"""Class-agnostic object proposals from RGB-D: what stands on the table, one pixel mask and 3-D point set per object.

Only the frame is used (colour, depth, intrinsics, the believed extrinsic and the IMU's up) and the table fitted to
its depth (``perception.table``). The steps:

1. every pixel back-projected into the base frame and its height above the table plane; the pixels between
   ``min_height`` and ``max_height`` above it are candidates;
2. neighbouring candidates are joined unless their 3-D points lie more than ``join_distance`` apart (a depth
   discontinuity: one surface occludes another) or their chromaticities differ by more than ``colour_step`` (a
   discontinuity: a part or a different object); the joined pixels form regions;
3. regions are merged back into objects: a region that does not reach down to the table (a lid, a label, a handle)
   joins the region it continues in depth, and regions whose footprints on the table overlap are one object (a
   plant's head over its pot, a dog's head over its body). Two regions that each stand on the table with footprints
   side by side stay apart: objects that touch are split where their colour or depth changes;
4. an object has to stand on the table or be hidden at its base by something nearer the camera, and its footprint
   has to lie on the table: what floats above it or reaches in from outside (the robot's own arm) is no proposal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError

from hero.errors import InvalidInputError
from hero.perception.table import TableEstimate
from hero.robot.camera import RGBDFrame


@dataclass(frozen=True)
class ProposalConfig:
    min_height: float = 0.006  # m above the table plane: below this a pixel is the table (its inliers lie within 8 mm)
    max_height: float = 0.45  # m above the plane: taller is no table-top object
    # m between the 3-D points of neighbouring pixels. Pixels lie 1–3 mm apart on a surface 0.5–1 m away (up to
    # ~8 mm at a grazing silhouette); the grasp scenes keep 3 cm between objects' footprints
    join_distance: float = 0.012
    # chromaticity distance (r, g, b) / (r + g + b) that cuts a region, between two neighbours or across a blended
    # pixel between them; chromaticity leaves out shading, so the faces of one box stay together. A shaded face
    # of one colour spans up to ~0.1; red against orange is 0.25, a dark red face against a navy one 0.5
    colour_step: float = 0.15
    chroma_offset: float = 10.0  # added to each channel: dark pixels' chromaticity is mostly noise
    support_gap: float = 0.03  # m: a region whose lowest point is this near the plane stands on the table
    # m: two regions that meet without a depth step are two touching objects only when both reach this near the
    # plane (a broccoli's stem and floret, lying on their side, reach 2–2.5 cm)
    touch_gap: float = 0.015
    # m: a region hidden at its base and seen nowhere near the table joins the neighbour it lies this near to in 3-D
    # at their common outline (a kettle's spout behind its lid, a toy dog's ear); objects stand 3 cm apart or more
    attach_distance: float = 0.03
    occlusion_step: float = 0.02  # m nearer the camera: a neighbour that hides a region's base
    footprint_cell: float = 0.01  # m, the grid on the table plane on which footprints are compared
    footprint_overlap: float = 0.3  # share of the smaller footprint two regions of one object overlap by
    table_margin: float = 0.03  # m: a footprint may reach this far past the table's visible top
    max_outside: float = 0.2  # share of a footprint allowed off the table
    min_pixels: int = 120  # smaller objects are no proposals

    def __post_init__(self) -> None:
        if not 0.0 < self.min_height < self.max_height <= 2.0:
            raise InvalidInputError(
                f"proposals need 0 < min_height < max_height ≤ 2 m, got {self.min_height}, {self.max_height}"
            )
        for name in (
            "join_distance",
            "support_gap",
            "touch_gap",
            "attach_distance",
            "occlusion_step",
            "footprint_cell",
            "table_margin",
        ):
            if not 0.0 < getattr(self, name) <= 0.5:
                raise InvalidInputError(f"proposal {name} must lie in (0, 0.5] m, got {getattr(self, name)}")
        if not 0.0 < self.colour_step <= 2.0 or not 0.0 <= self.chroma_offset <= 255.0:
            raise InvalidInputError(
                f"colour_step must lie in (0, 2] and chroma_offset in [0, 255], got "
                f"{self.colour_step}, {self.chroma_offset}"
            )
        for name in ("footprint_overlap", "max_outside"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise InvalidInputError(f"proposal {name} must lie in [0, 1], got {getattr(self, name)}")
        if self.min_pixels < 1:
            raise InvalidInputError(f"min_pixels must be at least 1, got {self.min_pixels}")


@dataclass(frozen=True, eq=False)
class Proposal:
    """One object candidate: its pixels, its points (base frame) and its shape as seen on the table."""

    mask: NDArray[np.bool_]  # H×W
    box: tuple[float, float, float, float]  # x0, y0, x1, y1, half-open (as perception.detector.Detection)
    points: NDArray[np.float64]  # (N, 3) base frame
    height: float  # m, its top above the table plane
    base: float  # m, its lowest visible point above the plane
    extent: tuple[float, float]  # m, footprint along its long and short horizontal axes
    distance: float  # m, median depth
    occluded: bool  # something nearer the camera hides part of its outline

    @property
    def pixels(self) -> int:
        return int(self.mask.sum())


@dataclass(frozen=True)
class _Scene:
    """Per-pixel quantities shared by the steps."""

    points: NDArray[np.float64]  # H×W×3 base frame (NaN without depth)
    height: NDArray[np.float64]  # H×W above the table plane
    e1: NDArray[np.float64]  # in-plane axes
    e2: NDArray[np.float64]


def _plane_axes(up: NDArray) -> tuple[NDArray, NDArray]:
    e1 = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(up, e1)


class _UnionFind:
    def __init__(self, n: int):
        self.parent = np.arange(n)

    def find(self, a: int) -> int:
        p = self.parent
        while p[a] != a:
            p[a] = p[p[a]]
            a = p[a]
        return int(a)

    def union(self, a: int, b: int) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[max(ra, rb)] = min(ra, rb)

    def labels(self) -> NDArray[np.int64]:
        return np.array([self.find(i) for i in range(len(self.parent))])


def propose_objects(frame: RGBDFrame, table: TableEstimate, cfg: ProposalConfig | None = None) -> list[Proposal]:
    """The objects standing on ``table`` in ``frame`` (see the module docstring), largest first."""
    cfg = cfg or ProposalConfig()
    up = table.top.normal
    T = frame.T_base_camera
    K = frame.intrinsics
    depth = np.asarray(frame.depth, np.float64)
    # the height above the plane of every pixel's point, d · (up · R ray) + up · t − offset
    a = T[:3, :3].T @ up
    u = (np.arange(K.width) - K.cx) / K.fx
    v = (np.arange(K.height) - K.cy) / K.fy
    with np.errstate(invalid="ignore"):
        h_full = depth * (a[0] * u[None, :] + a[1] * v[:, None] + a[2]) + (up @ T[:3, 3] - table.top.offset)
        cand_full = np.isfinite(depth) & (depth > 0) & (h_full > cfg.min_height) & (h_full < cfg.max_height)
    if cand_full.sum() < cfg.min_pixels:
        return []
    # the rest works in the window that holds the candidates (and a margin of 2 px for their neighbours)
    rows, cols = np.flatnonzero(cand_full.any(axis=1)), np.flatnonzero(cand_full.any(axis=0))
    r0, r1 = max(0, rows[0] - 2), min(K.height, rows[-1] + 3)
    c0, c1 = max(0, cols[0] - 2), min(K.width, cols[-1] + 3)
    win = (slice(r0, r1), slice(c0, c1))
    cand, h, d_win = cand_full[win], h_full[win], depth[win]
    with np.errstate(invalid="ignore"):
        p_cam = np.stack([u[None, c0:c1] * d_win, v[r0:r1, None] * d_win, d_win], axis=-1)
    P = p_cam @ T[:3, :3].T + T[:3, 3]
    e1, e2 = _plane_axes(up)
    scene = _Scene(P, h, e1, e2)
    H, W = cand.shape
    index = np.full(H * W, -1, dtype=np.int64)
    flat = np.flatnonzero(cand)
    index[flat] = np.arange(len(flat))
    index = index.reshape(H, W)
    rgb = frame.rgb[win].astype(np.float32) + cfg.chroma_offset
    chroma = rgb / rgb.sum(axis=2, keepdims=True)

    # neighbouring candidate pairs: joined, cut by colour only, or cut by depth
    pairs, kinds, nearer = [], [], []
    for dy, dx in ((0, 1), (1, 0)):
        both = cand[: H - dy, : W - dx] & cand[dy:, dx:]
        r, c = np.nonzero(both)
        pa, pb = P[r, c], P[r + dy, c + dx]
        gap = np.linalg.norm(pa - pb, axis=1)
        step = _colour_step(chroma, r, c, dy, dx)
        kind = np.where(gap > cfg.join_distance, 2, np.where(step > cfg.colour_step, 1, 0))
        pairs.append(np.stack([index[r, c], index[r + dy, c + dx]], axis=1))
        kinds.append(kind)
        za, zb = d_win[r, c], d_win[r + dy, c + dx]
        nearer.append(np.where(zb < za - cfg.occlusion_step, 1, np.where(za < zb - cfg.occlusion_step, -1, 0)))
    pairs, kinds, nearer = np.concatenate(pairs), np.concatenate(kinds), np.concatenate(nearer)
    n = len(flat)
    joined = pairs[kinds == 0]
    graph = coo_matrix((np.ones(len(joined)), (joined[:, 0], joined[:, 1])), shape=(n, n))
    n_regions, region = connected_components(graph, directed=False)

    heights = h.reshape(-1)[flat]
    base = np.full(n_regions, np.inf)
    np.minimum.at(base, region, heights)
    # a region hidden at its outline by a nearer neighbour (the depth cut's nearer side)
    hidden = np.zeros(n_regions, bool)
    far_a = (kinds == 2) & (nearer == 1)
    far_b = (kinds == 2) & (nearer == -1)
    hidden[region[pairs[far_a, 0]]] = True
    hidden[region[pairs[far_b, 1]]] = True
    # also where the neighbour nearer the camera is no candidate (the robot's arm, a depth edge to the table's front)
    hidden |= _hidden_by_non_candidates(d_win, cand, index, region, n_regions, cfg)

    ra, rb = region[pairs[:, 0]], region[pairs[:, 1]]
    cross = ra != rb
    # rule 1: a region that does not reach the table joins the region it continues in depth (colour cut only)
    # (each such region to the one neighbour it shares the longest outline with, so that a region between two
    # touching objects joins one of them, not both)
    uf = _UnionFind(n_regions)
    cont = cross & (kinds == 1)
    on_table = base <= cfg.touch_gap
    edges, length = np.unique(
        np.stack([np.r_[ra[cont], rb[cont]], np.r_[rb[cont], ra[cont]]], axis=1), axis=0, return_counts=True
    )
    best: dict[int, tuple[int, int]] = {}
    for (a, b), k in zip(edges, length):
        if not on_table[a] and k > best.get(int(a), (0, -1))[0]:
            best[int(a)] = (int(k), int(b))
    for a, (_, b) in best.items():
        uf.union(a, b)
    group = uf.labels()[region]
    # rule 2: groups whose footprints overlap are one object (repeated: a merged footprint may cover a third)
    for _ in range(3):
        merged = _merge_overlapping_footprints(scene, flat, group, pairs[cross], cfg)
        if np.array_equal(merged, group):
            break
        group = merged
    # rule 3: a group that does not reach the table joins a neighbour it nearly touches
    gaps = np.linalg.norm(P.reshape(-1, 3)[flat[pairs[cross, 0]]] - P.reshape(-1, 3)[flat[pairs[cross, 1]]], axis=1)
    group = _attach_close(scene, flat, group, pairs[cross], gaps, heights, cfg)

    groups, inverse = np.unique(group, return_inverse=True)
    hull = _table_hull(table, e1, e2)
    out = []
    for g in range(len(groups)):
        members = np.flatnonzero(inverse == g)
        if len(members) < cfg.min_pixels:
            continue
        regions = np.unique(region[members])
        g_base = float(base[regions].min())
        g_hidden = bool(hidden[regions].any())
        if g_base > cfg.support_gap and not g_hidden:
            continue  # floats above the table: no object standing on it
        pix = flat[members]
        pts = P.reshape(-1, 3)[pix]
        uv = np.stack([pts @ e1, pts @ e2], axis=1)
        if hull is not None and _outside_share(uv, hull, cfg.table_margin) > cfg.max_outside:
            continue  # reaches in from beyond the table (the robot's arm) or stands off it
        rows, cols = pix // W + r0, pix % W + c0
        mask = np.zeros(cand_full.shape, bool)
        mask[rows, cols] = True
        box = (float(cols.min()), float(rows.min()), float(cols.max() + 1), float(rows.max() + 1))
        centred = uv - uv.mean(axis=0)
        ev = np.linalg.eigh(centred.T @ centred)[1]
        proj = centred @ ev
        span = np.ptp(proj, axis=0)
        out.append(
            Proposal(
                mask,
                box,
                pts,
                float(h.reshape(-1)[pix].max()),
                g_base,
                (float(span.max()), float(span.min())),
                float(np.median(d_win.reshape(-1)[pix])),
                g_hidden,
            )
        )
    return sorted(out, key=lambda p: -p.pixels)


def _colour_step(chroma, r, c, dy, dx):
    """The chromaticity step between (r, c) and (r + dy, c + dx), or across either as a blended pixel: the larger of
    the neighbours' distance and that of the pixels one further out on each side."""
    H, W = chroma.shape[:2]
    a, b = chroma[r, c], chroma[r + dy, c + dx]
    before = chroma[np.maximum(r - dy, 0), np.maximum(c - dx, 0)]
    after = chroma[np.minimum(r + 2 * dy, H - 1), np.minimum(c + 2 * dx, W - 1)]
    return np.maximum(
        np.linalg.norm(a - b, axis=1), np.maximum(np.linalg.norm(before - b, axis=1), np.linalg.norm(a - after, axis=1))
    )


def _hidden_by_non_candidates(d, cand, index, region, n_regions: int, cfg: ProposalConfig):
    """Regions with a neighbouring pixel that is no candidate and lies nearer the camera by ``occlusion_step``."""
    H, W = cand.shape
    hidden = np.zeros(n_regions, bool)
    for dy, dx in ((0, 1), (1, 0), (0, -1), (-1, 0)):
        a = cand[max(0, -dy) : H - max(0, dy), max(0, -dx) : W - max(0, dx)]
        b_cand = cand[max(0, dy) : H - max(0, -dy) or None, max(0, dx) : W - max(0, -dx) or None]
        za = d[max(0, -dy) : H - max(0, dy), max(0, -dx) : W - max(0, dx)]
        zb = d[max(0, dy) : H - max(0, -dy) or None, max(0, dx) : W - max(0, -dx) or None]
        sel = a & ~b_cand & (zb > 0) & (zb < za - cfg.occlusion_step)
        r, c = np.nonzero(sel)
        if len(r):
            hidden[region[index[r + max(0, -dy), c + max(0, -dx)]]] = True
    return hidden


def _footprints(scene: _Scene, flat, group, cfg: ProposalConfig) -> dict[int, NDArray[np.int64]]:
    """Each group's footprint on the table plane: the (i, j) cells of a ``footprint_cell`` grid under its points,
    gaps of one cell closed and holes filled."""
    P = scene.points.reshape(-1, 3)[flat]
    uv = np.floor(np.stack([P @ scene.e1, P @ scene.e2], axis=1) / cfg.footprint_cell).astype(np.int64)
    out = {}
    order = np.argsort(group, kind="stable")
    bounds = np.flatnonzero(np.diff(group[order])) + 1
    for idx in np.split(order, bounds):
        cells = uv[idx]
        c0 = cells.min(axis=0) - 1
        grid = np.zeros(cells.max(axis=0) - c0 + 2, bool)
        grid[cells[:, 0] - c0[0], cells[:, 1] - c0[1]] = True
        grid = ndimage.binary_fill_holes(ndimage.binary_closing(grid, np.ones((3, 3), bool)) | grid)
        out[int(group[idx[0]])] = np.argwhere(grid) + c0
    return out


def _cell_keys(cells: NDArray[np.int64]) -> set[int]:
    return set((cells[:, 0] * 1_000_003 + cells[:, 1]).tolist())


def _merge_overlapping_footprints(scene: _Scene, flat, group, cross_pairs, cfg: ProposalConfig):
    """Adjacent groups whose footprints overlap by ``footprint_overlap`` of the smaller one become one group: the
    smaller joins the neighbour it overlaps most (a sliver between two touching objects joins one of them)."""
    ga, gb = group[cross_pairs[:, 0]], group[cross_pairs[:, 1]]
    keep = ga != gb
    if not keep.any():
        return group
    adjacent = np.unique(np.sort(np.stack([ga[keep], gb[keep]], axis=1), axis=1), axis=0)
    feet = {g: _cell_keys(c) for g, c in _footprints(scene, flat, group, cfg).items()}
    ids = np.array(sorted(feet))
    best: dict[int, tuple[float, int]] = {}
    for a, b in adjacent:
        fa, fb = feet[int(a)], feet[int(b)]
        small, big = (int(a), int(b)) if len(fa) <= len(fb) else (int(b), int(a))
        share = len(fa & fb) / min(len(fa), len(fb))
        if share >= cfg.footprint_overlap and share > best.get(small, (0.0, -1))[0]:
            best[small] = (share, big)
    uf = _UnionFind(len(ids))
    for small, (_, big) in best.items():
        uf.union(int(np.searchsorted(ids, small)), int(np.searchsorted(ids, big)))
    return ids[uf.labels()[np.searchsorted(ids, group)]]


def _attach_close(scene: _Scene, flat, group, cross_pairs, gaps, heights, cfg: ProposalConfig):
    """Adjacent groups, one of them not reaching within ``touch_gap`` of the table, that lie within
    ``attach_distance`` of each other in 3-D at their common outline become one; a group seen nowhere near the table
    (above ``support_gap``) also joins an adjacent group whose footprint lies within ``attach_distance`` of its own."""
    ga, gb = group[cross_pairs[:, 0]], group[cross_pairs[:, 1]]
    keep = ga != gb
    if not keep.any():
        return group
    ids = np.unique(group)
    low = np.full(len(ids), np.inf)
    np.minimum.at(low, np.searchsorted(ids, group), heights)
    pair = np.sort(np.stack([np.searchsorted(ids, ga[keep]), np.searchsorted(ids, gb[keep])], axis=1), axis=1)
    key = pair[:, 0] * len(ids) + pair[:, 1]
    order = np.argsort(key, kind="stable")
    key, g, pair = key[order], gaps[keep][order], pair[order]
    first = np.r_[0, np.flatnonzero(np.diff(key)) + 1]
    outline_gap = np.minimum.reduceat(g, first)
    uf = _UnionFind(len(ids))
    floating = []
    for (a, b), d in zip(pair[first], outline_gap):
        if max(low[a], low[b]) <= cfg.touch_gap:
            continue  # both stand on the table: two objects
        if d <= cfg.attach_distance:
            uf.union(int(a), int(b))
        elif max(low[a], low[b]) > cfg.support_gap:
            floating.append((int(a), int(b)))
    if floating:
        from scipy.spatial import cKDTree

        feet = _footprints(scene, flat, group, cfg)
        for a, b in floating:
            d = cKDTree(feet[int(ids[a])]).query(feet[int(ids[b])])[0].min() - 1.0  # cell centres one apart touch
            if d * cfg.footprint_cell <= cfg.attach_distance:
                uf.union(a, b)
    return ids[uf.labels()[np.searchsorted(ids, group)]]


def _table_hull(table: TableEstimate, e1, e2) -> ConvexHull | None:
    patch = table.patch[:: max(1, len(table.patch) // 4000)]  # the hull of a few thousand is the same hull
    uv = np.stack([patch @ e1, patch @ e2], axis=1)
    try:
        return ConvexHull(uv)
    except (QhullError, ValueError):
        return None


def _outside_share(uv: NDArray, hull: ConvexHull, margin: float) -> float:
    """Share of the points farther than ``margin`` outside the convex hull."""
    A, b = hull.equations[:, :2], hull.equations[:, 2]
    return float(np.mean((uv @ A.T + b).max(axis=1) > margin))
