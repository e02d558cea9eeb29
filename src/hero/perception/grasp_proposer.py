"""Parallel-jaw grasp proposals on the segmented object's point cloud (paper appendix "Grasp Proposals":
AnyGrasp, filtered to the object's mask).

- :class:`AntipodalGraspProposer` (default, CPU, no learned weights): contact pairs on the visible surface
  whose normals lie inside each other's friction cones, pairs completed across the hidden side (as a
  vertical prism, through the centre of a round cross-section fitted to the visible arc, or across an
  upright box fitted to the visible top face), jaw width within the Dex-3's span, approach directions
  around the pair's axis from the camera's side, each gripper checked against the support plane and every
  other point of the cloud.
- :class:`AnyGraspProposer`: an adapter for the AnyGrasp SDK (``gsnet``; licensed, not on PyPI), for users
  who have it.

Grasp frame (GraspNet / AnyGrasp convention): x = approach (from the gripper towards the object), y = the
jaw closing axis, z = x × y; the origin is the midpoint between the two contacts.
Honesty: a proposer sees only the depth-derived points of the object and of the rest of the scene.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

from hero.errors import HeroError, InvalidInputError, PerceptionError
from hero.perception.pointcloud import estimate_normals, voxel_downsample


@dataclass(frozen=True, eq=False)
class Grasp:
    """A parallel-jaw grasp: pose in the base frame, jaw width (m) and a score in [0, 1]."""

    T_base_grasp: NDArray[np.float64]
    width: float
    score: float

    @property
    def position(self) -> NDArray[np.float64]:
        return self.T_base_grasp[:3, 3]

    @property
    def approach(self) -> NDArray[np.float64]:
        return self.T_base_grasp[:3, 0]

    @property
    def closing_axis(self) -> NDArray[np.float64]:
        return self.T_base_grasp[:3, 1]

    def pitched_down(self, angle: float, up: NDArray) -> Grasp:
        """The same jaw contacts approached ``angle`` (rad) further downwards: the grasp frame turned about
        its closing axis through the grasp point, the gripper rising behind it."""
        u = np.asarray(up, float) / np.linalg.norm(up)
        # turning about +y by θ moves x towards −z (z = x × y); choose the sign that lowers the approach
        sign = 1.0 if self.T_base_grasp[:3, 2] @ u >= 0 else -1.0
        c, s = math.cos(sign * angle), math.sin(sign * angle)
        R_y = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        T = self.T_base_grasp.copy()
        T[:3, :3] = self.T_base_grasp[:3, :3] @ R_y
        return Grasp(T, self.width, self.score)


@dataclass(frozen=True, eq=False)
class GraspContext:
    """What a proposer may use: the object's points (masked depth), every other valid point of the view,
    the camera centre, the up direction and the support height (along up) — all in the base frame."""

    object_points: NDArray[np.float64]
    scene_points: NDArray[np.float64]
    camera_position: NDArray[np.float64]
    up: NDArray[np.float64]
    support_height: float


@runtime_checkable
class GraspProposer(Protocol):
    """``propose`` returns grasps best first; an empty list means none was found."""

    def propose(self, ctx: GraspContext) -> list[Grasp]: ...


@dataclass(frozen=True)
class AntipodalConfig:
    voxel: float = 0.005  # m; object points are thinned to one per 5 mm voxel
    max_points: int = 500  # at most this many object points enter the pair search
    normal_neighbours: int = 12
    # friction-cone half-angle of the contact test: atan(μ) with μ = 0.6, below the objects' simulated
    # friction (1.0) to leave room for normal error on a partial view (ours; the paper uses AnyGrasp)
    friction_coefficient: float = 0.6
    # jaw width: the Dex-3's thumb–finger aperture is 0.107 m open (measured on the model,
    # tests/test_grasp_proposer.py); 0.10 m leaves a margin; 1 cm below which the pinch is too small
    min_width: float = 0.01
    max_width: float = 0.10
    completion_tube: float = 0.006  # m; points this close to a completed pair's line count as its far side
    completion_weight: float = 0.8  # score factor of completed (one side hidden) pairs
    # round completion (ours): a horizontal slice of the visible points that lies on a circle arc is taken
    # as a round cross-section, and pairs across it (diameters and chords) are added in several horizontal
    # directions — the hidden far side of a can, bottle or apple, which the prism completion underestimates
    round_slice: float = 0.01  # m, thickness of a horizontal slice
    round_step: float = 0.01  # m between slice centres
    round_min_points: int = 10  # visible points a slice needs for a circle fit
    round_max_rms: float = 0.002  # m, RMS distance of the slice's points from the fitted circle
    round_min_arc_deg: float = 90.0  # the visible arc must span this much of the circle (constrains the fit)
    round_axes: int = 6  # closing axes through the centre, evenly spread over 180°
    # chords parallel to each axis, offset towards the camera by these fractions f of the radius: the jaw's
    # fingers are shorter than a wide object's radius, so the palm would hit it on a diameter. A chord's
    # contact normals lie asin(f) off its axis, so f ≤ sin(atan μ) = 0.51 keeps them inside the cone.
    # (0, 0.3, 0.5) put the Dex-3's palm against 8.5 cm hand-soap bottles at f = 0.3 (3/3 not reached; the
    # jaw proxy's palm is square to the approach, the Dex-3's is turned 45°); bench: same totals, soap 3/3
    round_offsets: tuple[float, ...] = (0.0, 0.5)
    round_weight: float = 0.9  # score factor of round-completed pairs (times the fit's quality)
    # score lost by a round slice at the object's top or bottom against one at its middle height (about
    # where its mass is: the grip's torque is least there); without it the lowest slice won the ties
    round_height_penalty: float = 0.3
    # box completion (ours): the top face of the visible points, when a rectangle fits it and the rest of
    # the points stand inside it, is taken as the top of an upright box, and pairs across each side the jaw
    # spans are added at a few heights — a standing game cartridge or book seen edge-on, whose broad faces
    # the camera barely sees, which the prism completion pairs across its width
    box_top_band: float = 0.01  # m below the highest point that counts as the top face
    box_min_points: int = 15  # top-face points a rectangle fit needs
    box_min_fill: float = 0.85  # share of the fitted rectangle the top face's hull must fill (a disc: π/4)
    box_inside: float = 0.9  # share of all the object's points whose footprint must lie inside it (+ tube)
    box_heights: tuple[float, ...] = (0.35, 0.5, 0.65)  # of the object's height above the support
    # along the other side, pairs through the middle and this far (m) inside each end: the fingers are
    # shorter than a long side, so a jaw approaching along it must close near the end it comes from
    box_end_inset: float = 0.025
    box_weight: float = 0.85  # score factor of box-completed pairs (times the fill, and the height penalty)
    max_pairs: int = 250  # antipodal pairs kept (the best ones, spread over the object) before approaches
    approaches_per_pair: int = 8  # approach directions sampled around each pair's axis
    # gripper proxy in the grasp frame (m): fingers from x = −finger_back to +finger_tip, thickness along
    # y, half-height along z; a palm block behind the fingers. Sized like the Dex-3's fingers and palm.
    finger_back: float = 0.035
    finger_tip: float = 0.015
    finger_thickness: float = 0.015
    finger_half_height: float = 0.01
    palm_depth: float = 0.06
    # the wrist behind the palm, which comes in along the approach: the object's hidden inside gives no
    # depth points, so without it a top-down grasp low on a tall box put the palm inside the box (ours)
    approach_corridor: float = 0.08
    palm_half_height: float = 0.03
    table_clearance: float = 0.005  # m every gripper corner keeps above the support plane
    collision_voxel: float = 0.008  # m; points are thinned to this spacing for the collision test
    collision_tolerance: int = 1  # points tolerated inside the gripper (depth noise)
    context_radius: float = 0.20  # m; scene points farther than this from the object are not checked
    max_grasps: int = 300
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0 < self.min_width < self.max_width <= 0.3:
            raise InvalidInputError(f"need 0 < min_width < max_width ≤ 0.3 m, got {self.min_width}, {self.max_width}")
        if not 0 < self.friction_coefficient <= 2:
            raise InvalidInputError(f"friction coefficient must lie in (0, 2], got {self.friction_coefficient}")
        for name in (
            "voxel",
            "collision_voxel",
            "finger_back",
            "finger_tip",
            "finger_thickness",
            "finger_half_height",
            "palm_depth",
            "palm_half_height",
            "approach_corridor",
            "context_radius",
        ):
            if not getattr(self, name) > 0:
                raise InvalidInputError(f"{name} must be positive, got {getattr(self, name)}")
        cone_sin = math.sin(math.atan(self.friction_coefficient))
        if not 0.0 <= self.round_height_penalty <= 1.0:
            raise InvalidInputError(f"round_height_penalty must lie in [0, 1], got {self.round_height_penalty}")
        if not all(0.0 <= f <= cone_sin + 1e-9 for f in self.round_offsets):
            raise InvalidInputError(
                f"round_offsets must lie in [0, sin(atan μ) = {cone_sin:.3f}] (chord contacts "
                f"inside the friction cone), got {self.round_offsets}"
            )
        if not (
            self.round_slice > 0
            and self.round_step > 0
            and self.round_max_rms > 0
            and 0 < self.round_min_arc_deg <= 360
        ):
            raise InvalidInputError("round completion: slice, step and RMS must be positive, the arc in (0, 360]°")
        if not (
            0 < self.box_top_band <= 0.05
            and 0 < self.box_min_fill <= 1
            and 0 < self.box_inside <= 1
            and 0 < self.box_weight <= 1
            and all(0 < f < 1 for f in self.box_heights)
        ):
            raise InvalidInputError(
                "box completion: the top band must lie in (0, 0.05] m, fill, inside share and "
                "weight in (0, 1], heights in (0, 1) of the object's height"
            )
        if (
            min(
                self.max_points,
                self.max_pairs,
                self.approaches_per_pair,
                self.max_grasps,
                self.round_axes,
                self.round_min_points,
                self.box_min_points,
            )
            < 1
        ):
            raise InvalidInputError("point, pair, approach and grasp counts must be at least 1")

    @property
    def cone_cos(self) -> float:
        return math.cos(math.atan(self.friction_coefficient))


def fit_circle(xy: NDArray) -> tuple[NDArray[np.float64], float, float]:
    """Least-squares circle (Kåsa) through 2-D points: (centre, radius, RMS distance of the points)."""
    xy = np.asarray(xy, float)
    A = np.column_stack([2 * xy, np.ones(len(xy))])
    b = (xy**2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    centre = sol[:2]
    r2 = sol[2] + centre @ centre
    if r2 <= 0:
        return centre, 0.0, float("inf")
    radius = math.sqrt(r2)
    rms = float(np.sqrt(np.mean((np.linalg.norm(xy - centre, axis=1) - radius) ** 2)))
    return centre, radius, rms


@dataclass(frozen=True)
class UprightBox:
    """A box standing on the support, fitted to the visible top face (base frame, metres)."""

    base: NDArray[np.float64]  # centre of its footprint on the support
    axes: NDArray[np.float64]  # 2×3 unit horizontal side directions, the shorter side's first
    half: NDArray[np.float64]  # half-extents along them
    height: float
    fill: float  # share of the fitted rectangle the top face's hull fills


def fit_rectangle(xy: NDArray) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]:
    """Minimum-area rectangle around 2-D points (each edge direction of their convex hull tried): centre,
    unit side directions as rows (the shorter side's first), half-extents along them, and the share of the
    rectangle the hull fills. Degenerate point sets (collinear, fewer than 3) fill nothing."""
    xy = np.asarray(xy, float)
    try:
        hull = ConvexHull(xy)
    except (QhullError, ValueError):
        return xy.mean(axis=0) if len(xy) else np.zeros(2), np.eye(2), np.zeros(2), 0.0
    v = xy[hull.vertices]
    edges = np.roll(v, -1, axis=0) - v
    best = None
    for t in np.unique(np.round(np.arctan2(edges[:, 1], edges[:, 0]) % (np.pi / 2), 9)):
        axes = np.array([[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]])
        p = v @ axes.T
        lo, hi = p.min(axis=0), p.max(axis=0)
        area = float(np.prod(hi - lo))
        if best is None or area < best[0]:
            best = (area, axes, lo, hi)
    area, axes, lo, hi = best
    order = np.argsort(hi - lo)
    axes, lo, hi = axes[order], lo[order], hi[order]
    centre = ((lo + hi) / 2) @ axes
    return centre, axes, (hi - lo) / 2, float(hull.volume / area) if area > 0 else 0.0


def _pair_arrays(pairs: list[tuple[NDArray, NDArray, float, float]]) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """(centre, unit axis, width, quality) arrays of a list of pairs (empty arrays for none)."""
    if not pairs:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0)
    centre, axis, width, quality = zip(*pairs)
    return np.array(centre), np.array(axis), np.array(width, dtype=float), np.array(quality, dtype=float)


def _arc_span_deg(xy: NDArray, centre: NDArray) -> float:
    """Angle (deg) the points cover around ``centre``: 360° minus the largest empty gap."""
    ang = np.sort(np.arctan2(xy[:, 1] - centre[1], xy[:, 0] - centre[0]))
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
    return float(np.degrees(2 * np.pi - gaps.max()))


def _orthonormal_basis(a: NDArray) -> tuple[NDArray, NDArray]:
    """Two unit vectors (n×3 each) spanning the plane perpendicular to each unit row of ``a``."""
    ref = np.where(np.abs(a[:, 2:3]) < 0.9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    u = np.cross(a, ref)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u, np.cross(a, u)


def _horizontal_basis(up: NDArray) -> tuple[NDArray, NDArray]:
    """Two unit vectors spanning the plane perpendicular to ``up`` (the horizontal plane)."""
    e1, e2 = _orthonormal_basis(np.asarray(up, float)[None])
    return e1[0], e2[0]


@dataclass
class AntipodalGraspProposer:
    cfg: AntipodalConfig = field(default_factory=AntipodalConfig)

    def propose(self, ctx: GraspContext) -> list[Grasp]:
        c = self.cfg
        rng = np.random.default_rng(c.seed)
        up = np.asarray(ctx.up, float) / np.linalg.norm(ctx.up)
        obj = np.asarray(ctx.object_points, float)
        obj = obj[np.all(np.isfinite(obj), axis=1)]
        if len(obj) < 10:
            raise PerceptionError(f"the object has only {len(obj)} valid depth points; too few to grasp")
        obj = obj[voxel_downsample(obj, c.voxel)]
        rounds = self._round_pairs(obj, up, np.asarray(ctx.camera_position, float), ctx.support_height)
        box = self._fit_box(obj, up, ctx.support_height)
        boxes = self._box_pairs(box, up)
        if len(obj) > c.max_points:
            obj = obj[np.sort(rng.choice(len(obj), c.max_points, replace=False))]
        normals, _ = estimate_normals(obj, np.asarray(ctx.camera_position, float), k=c.normal_neighbours)

        centre, axis, width, quality = (
            np.concatenate(parts) for parts in zip(self._pairs(obj, normals, up, rng), rounds, boxes)
        )
        if box is not None:
            # a pair across a box side the jaw cannot span (the prism completion's far side came short of it)
            keep = np.abs(axis @ box.axes.T) @ (2 * box.half) <= c.max_width
            centre, axis, width, quality = centre[keep], axis[keep], width[keep], quality[keep]
        if len(centre) == 0:
            return []

        # ---- approach directions around each pair's axis, from the camera's side of the object
        u, v = _orthonormal_basis(axis)
        k = c.approaches_per_pair
        # u is horizontal (perpendicular to the axis and to z), so angle 0 and π are table-parallel approaches
        ang = np.arange(k) * (2 * np.pi / k)
        approach = (np.cos(ang)[None, :, None] * u[:, None, :] + np.sin(ang)[None, :, None] * v[:, None, :]).reshape(
            -1, 3
        )
        centre = np.repeat(centre, k, axis=0)
        axis = np.repeat(axis, k, axis=0)
        width = np.repeat(width, k)
        quality = np.repeat(quality, k)
        view = centre - np.asarray(ctx.camera_position, float)
        view /= np.linalg.norm(view, axis=1, keepdims=True)
        front = np.einsum("ij,ij->i", approach, view) > 0.0
        centre, axis, width, quality, approach = (
            centre[front],
            axis[front],
            width[front],
            quality[front],
            approach[front],
        )
        if len(centre) == 0:
            return []
        R = np.stack([approach, axis, np.cross(approach, axis)], axis=2)  # columns x, y, z

        keep = self._collision_free(R, centre, width, obj, ctx, up)
        R, centre, width, quality = R[keep], centre[keep], width[keep], quality[keep]
        order = np.argsort(-quality, kind="stable")[: c.max_grasps]
        grasps = []
        for n in order:
            T = np.eye(4)
            T[:3, :3] = R[n]
            T[:3, 3] = centre[n]
            grasps.append(Grasp(T, float(width[n]), float(quality[n])))
        return grasps

    def _pairs(
        self, obj: NDArray, normals: NDArray, up: NDArray, rng: np.random.Generator
    ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """Contact pairs (centre, unit axis, width, quality in [0, 1]).

        Visible pairs: the segment i→j leaves the surface at i against n_i and at j along n_j, both inside
        the friction cone. Completed pairs: a single camera sees one side of most objects, so for a visible
        contact with a near-horizontal normal the far contact is taken where the object's visible points
        (its top seen from above) end along −n at the same height — the object completed as a vertical
        prism of what depth shows. They score lower (``completion_weight``) than fully visible pairs.
        """
        c = self.cfg
        d = (obj[None, :, :] - obj[:, None, :]).astype(np.float32)
        dist = np.sqrt(np.einsum("ijk,ijk->ij", d, d))
        with np.errstate(invalid="ignore", divide="ignore"):
            a = d / dist[..., None]
        n32 = normals.astype(np.float32)
        cos_i = -np.einsum("ijk,ik->ij", a, n32)
        cos_j = np.einsum("ijk,jk->ij", a, n32)
        ok = (dist >= c.min_width) & (dist <= c.max_width) & (cos_i >= c.cone_cos) & (cos_j >= c.cone_cos)
        ok &= np.triu(np.ones_like(ok), 1)
        ii, jj = np.nonzero(ok)
        q_vis = (np.minimum(cos_i[ii, jj], cos_j[ii, jj]) - c.cone_cos) / (1 - c.cone_cos)
        vis = ((obj[ii] + obj[jj]) / 2, a[ii, jj], dist[ii, jj], q_vis)

        # completed pairs, from contacts whose normal is within the cone of the horizontal
        n_up = normals @ up
        n_h = normals - np.outer(n_up, up)
        n_h_norm = np.linalg.norm(n_h, axis=1)
        cand = np.nonzero(n_h_norm >= c.cone_cos)[0]
        comp = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0))
        if len(cand):
            into = -n_h[cand] / n_h_norm[cand, None]  # horizontal, into the object
            rel = d[cand]  # from contact to every point
            rel_h = rel - (rel @ up)[..., None] * up
            along = np.einsum("nk,nmk->nm", into, rel_h)
            lateral = np.linalg.norm(rel_h - along[..., None] * into[:, None, :], axis=2)
            along = np.where(lateral <= c.completion_tube, along, -np.inf)
            extent = along.max(axis=1)
            good = (extent >= c.min_width) & (extent <= c.max_width)
            cand, into, extent = cand[good], into[good], extent[good]
            q = (n_h_norm[cand] - c.cone_cos) / (1 - c.cone_cos) * c.completion_weight
            comp = (obj[cand] + into * extent[:, None] / 2, into, extent, q)
        centre, axis, width, quality = (np.concatenate([v, w]) for v, w in zip(vis, comp))
        if len(centre) > c.max_pairs:  # keep good pairs spread over the object: sample ∝ quality
            p = quality + 1e-3
            keep = rng.choice(len(centre), c.max_pairs, replace=False, p=p / p.sum())
            centre, axis, width, quality = centre[keep], axis[keep], width[keep], quality[keep]
        return centre, axis, width, quality

    def _round_pairs(
        self, obj: NDArray, up: NDArray, camera: NDArray, support_height: float
    ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """Pairs through the centres of round horizontal cross-sections (centre, unit axis, width, quality).

        Each slice of the visible points is fitted with a circle; a slice whose points lie on it (RMS ≤
        ``round_max_rms``) over an arc of at least ``round_min_arc_deg``, whose diameter the jaw spans and
        whose centre lies beyond the arc as seen from the camera (a convex surface facing it) gives
        ``round_axes`` axis directions; along each, chords offset from the centre towards the camera by
        ``round_offsets`` × r, scored by the fit, by the chord's share of the diameter and by the slice's
        distance from the middle height between the support and the object's top.
        """
        c = self.cfg
        e1, e2 = _horizontal_basis(up)
        h = obj @ up
        xy = np.column_stack([obj @ e1, obj @ e2])
        cam_xy = np.array([camera @ e1, camera @ e2])
        mid, half_height = (support_height + h.max()) / 2, max((h.max() - support_height) / 2, 1e-3)
        out: list[tuple[NDArray, NDArray, float, float]] = []
        for z in np.arange(h.min() + c.round_slice / 2, h.max() - c.round_slice / 2 + 1e-9, c.round_step):
            sl = np.abs(h - z) <= c.round_slice / 2
            if sl.sum() < c.round_min_points:
                continue
            centre, r, rms = fit_circle(xy[sl])
            if not (c.min_width <= 2 * r <= c.max_width and rms <= c.round_max_rms):
                continue
            if _arc_span_deg(xy[sl], centre) < c.round_min_arc_deg:
                continue
            if np.linalg.norm(centre - cam_xy) <= np.linalg.norm(xy[sl] - cam_xy, axis=1).mean():
                continue  # a concave arc (the inside of a bowl) or a fit behind the camera's view
            q = c.round_weight * (1.0 - rms / c.round_max_rms)
            q *= 1.0 - c.round_height_penalty * min(1.0, abs(z - mid) / half_height)
            p = centre[0] * e1 + centre[1] * e2 + z * up
            to_cam = camera - p
            for k in range(c.round_axes):
                t = np.pi * k / c.round_axes
                a = math.cos(t) * e1 + math.sin(t) * e2
                n = np.cross(up, a)
                n = n if n @ to_cam >= 0 else -n
                for f in c.round_offsets:
                    half = r * math.sqrt(1.0 - f * f)
                    if 2 * half >= c.min_width:
                        out.append((p + f * r * n, a, 2 * half, q * half / r))
        return _pair_arrays(out)

    def _fit_box(self, obj: NDArray, up: NDArray, support_height: float) -> UprightBox | None:
        """The upright box whose top face the camera sees, or None.

        The points within ``box_top_band`` of the top are fitted with a minimum-area rectangle; it is a box
        when the hull of those points fills at least ``box_min_fill`` of it and ``box_inside`` of all the
        object's points stand inside it."""
        c = self.cfg
        e1, e2 = _horizontal_basis(up)
        h = obj @ up
        top = h >= h.max() - c.box_top_band
        if top.sum() < c.box_min_points or h.max() - support_height < 2 * c.min_width:
            return None
        xy = np.column_stack([obj @ e1, obj @ e2])
        centre, axes, half, fill = fit_rectangle(xy[top])
        if fill < c.box_min_fill:
            return None
        local = np.abs((xy - centre) @ axes.T)
        if np.mean(np.all(local <= half + c.completion_tube, axis=1)) < c.box_inside:
            return None
        return UprightBox(
            centre[0] * e1 + centre[1] * e2 + support_height * up,
            axes @ np.stack([e1, e2]),
            half,
            float(h.max() - support_height),
            fill,
        )

    def _box_pairs(self, box: UprightBox | None, up: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """Pairs across ``box`` (centre, unit axis, width, quality): each side the jaw spans gives pairs through
        the box's vertical axis at ``box_heights``, through the middle of the other side and
        ``box_end_inset`` inside each of its ends, scored by the fill and, as round pairs are, by the
        distance from the middle height."""
        c = self.cfg
        out = []
        for side in range(2) if box is not None else ():
            if not c.min_width <= 2 * box.half[side] <= c.max_width:
                continue
            end = box.half[1 - side] - c.box_end_inset
            for f, t in itertools.product(c.box_heights, (0.0, -end, end) if end > 0 else (0.0,)):
                q = c.box_weight * box.fill * (1.0 - c.round_height_penalty * abs(2 * f - 1))
                out.append(
                    (box.base + f * box.height * up + t * box.axes[1 - side], box.axes[side], 2 * box.half[side], q)
                )
        return _pair_arrays(out)

    def _gripper_boxes(self, width: NDArray) -> tuple[NDArray, NDArray]:
        """Lower and upper corners (n×4×3: left finger, right finger, palm, the wrist's approach corridor)
        of the gripper proxy."""
        c = self.cfg
        n = len(width)
        half = width / 2 + 0.002  # the fingers' inner faces start 2 mm outside the contacts
        lo = np.zeros((n, 4, 3))
        hi = np.zeros((n, 4, 3))
        lo[:, 0] = np.stack([np.full(n, -c.finger_back), half, np.full(n, -c.finger_half_height)], 1)
        hi[:, 0] = np.stack([np.full(n, c.finger_tip), half + c.finger_thickness, np.full(n, c.finger_half_height)], 1)
        lo[:, 1] = np.stack(
            [np.full(n, -c.finger_back), -half - c.finger_thickness, np.full(n, -c.finger_half_height)], 1
        )
        hi[:, 1] = np.stack([np.full(n, c.finger_tip), -half, np.full(n, c.finger_half_height)], 1)
        lo[:, 2] = np.stack(
            [np.full(n, -c.finger_back - c.palm_depth), -half - c.finger_thickness, np.full(n, -c.palm_half_height)], 1
        )
        hi[:, 2] = np.stack([np.full(n, -c.finger_back), half + c.finger_thickness, np.full(n, c.palm_half_height)], 1)
        lo[:, 3] = lo[:, 2] - np.array([c.approach_corridor, 0.0, 0.0])
        hi[:, 3] = np.stack([lo[:, 2, 0], hi[:, 2, 1], hi[:, 2, 2]], 1)
        return lo, hi

    def _collision_free(
        self, R: NDArray, centre: NDArray, width: NDArray, obj: NDArray, ctx: GraspContext, up: NDArray
    ) -> NDArray[np.bool_]:
        c = self.cfg
        lo, hi = self._gripper_boxes(width)
        # support plane: every corner of every box above it by the clearance
        corners = np.stack(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij"), -1).reshape(8, 3)
        local = lo[:, :, None, :] + corners[None, None] * (hi - lo)[:, :, None, :]  # n×4×8×3
        world = np.einsum("nij,nbkj->nbki", R, local) + centre[:, None, None, :]
        ok = (world @ up).min(axis=(1, 2)) >= ctx.support_height + c.table_clearance
        # points: the object must not enter the fingers or palm; nothing else may enter the gripper at all
        scene = np.asarray(ctx.scene_points, float)
        scene = scene[np.all(np.isfinite(scene), axis=1)]
        oc = obj.mean(axis=0)
        rel = scene - oc
        horiz = np.linalg.norm(rel - np.outer(rel @ up, up), axis=1)
        scene = scene[(horiz < c.context_radius) & (scene @ up > ctx.support_height + 0.004)]
        if len(scene):
            scene = scene[voxel_downsample(scene, c.collision_voxel)]
        obj = obj[voxel_downsample(obj, c.collision_voxel)]
        pts = np.concatenate([obj, scene]).astype(np.float32)
        is_obj = np.arange(len(pts)) < len(obj)
        idx = np.nonzero(ok)[0]
        lo32, hi32 = lo.astype(np.float32), hi.astype(np.float32)
        reach_y = c.max_width / 2 + c.finger_thickness
        for start in range(0, len(idx), 256):
            b = idx[start : start + 256]
            local = np.matmul(pts[None] - centre[b, None].astype(np.float32), R[b].astype(np.float32))
            x, y, z = local[..., 0], local[..., 1], local[..., 2]
            inside = np.zeros(x.shape, bool)
            for k in range(lo.shape[1]):
                l, h = lo32[b, k], hi32[b, k]
                inside |= (
                    (x >= l[:, None, 0])
                    & (x <= h[:, None, 0])
                    & (y >= l[:, None, 1])
                    & (y <= h[:, None, 1])
                    & (z >= l[:, None, 2])
                    & (z <= h[:, None, 2])
                )
            # the volume the open fingers sweep while closing: nothing but the object may be in it
            swept = (
                (x >= -c.finger_back)
                & (x <= c.finger_tip)
                & (np.abs(y) <= reach_y)
                & (np.abs(z) <= c.finger_half_height)
            )
            hits = (inside & is_obj[None]).sum(axis=1) + ((inside | swept) & ~is_obj[None]).sum(axis=1)
            ok[b] = hits <= c.collision_tolerance
        return ok


@dataclass
class AnyGraspProposer:
    """AnyGrasp SDK adapter (``from gsnet import AnyGrasp``, licence and checkpoint from its authors).

    AnyGrasp predicts on the whole view; as in the paper, grasps whose centre is not within
    ``mask_radius`` of an object point are dropped. ``T_base_camera`` maps the SDK's camera-frame output
    back to the base frame.
    """

    checkpoint: str | Path
    T_base_camera: NDArray[np.float64]
    max_gripper_width: float = 0.10
    mask_radius: float = 0.01
    workspace_half: float = 1.0  # m, the SDK's lims box around the camera
    _net: object = field(default=None, init=False, repr=False)

    def _load(self):
        if self._net is not None:
            return self._net
        try:
            from gsnet import AnyGrasp  # type: ignore[import-not-found]
        except ImportError as exc:
            raise HeroError(
                "AnyGrasp's SDK (module 'gsnet') is not installed; it is licensed by its authors "
                "(github.com/graspnet/anygrasp_sdk). The default antipodal proposer needs nothing extra."
            ) from exc
        ck = Path(self.checkpoint).expanduser()
        if not ck.is_file():
            raise HeroError(f"AnyGrasp checkpoint not found: {ck}")
        from types import SimpleNamespace

        cfg = SimpleNamespace(
            checkpoint_path=str(ck),
            max_gripper_width=self.max_gripper_width,
            gripper_height=0.03,
            top_down_grasp=False,
            debug=False,
        )
        net = AnyGrasp(cfg)
        net.load_net()
        self._net = net
        return net

    def propose(self, ctx: GraspContext) -> list[Grasp]:
        from scipy.spatial import cKDTree

        net = self._load()
        T = np.asarray(self.T_base_camera, float)
        pts_base = np.concatenate([ctx.object_points, ctx.scene_points])
        pts_cam = ((pts_base - T[:3, 3]) @ T[:3, :3]).astype(np.float32)
        colors = np.full_like(pts_cam, 0.5)
        h = self.workspace_half
        gg, _ = net.get_grasp(
            pts_cam,
            colors,
            lims=[-h, h, -h, h, 0.0, 2 * h],
            apply_object_mask=True,
            dense_grasp=False,
            collision_detection=True,
        )
        if gg is None or len(gg) == 0:
            return []
        tree = cKDTree(ctx.object_points)
        out = []
        for t, Rm, w, s in zip(gg.translations, gg.rotation_matrices, gg.widths, gg.scores):
            T_cam_grasp = np.eye(4)
            T_cam_grasp[:3, :3] = Rm
            T_cam_grasp[:3, 3] = t
            T_base_grasp = T @ T_cam_grasp
            if tree.query(T_base_grasp[:3, 3])[0] <= self.mask_radius + w / 2:
                out.append(Grasp(T_base_grasp, float(w), float(s)))
        return sorted(out, key=lambda g: -g.score)
