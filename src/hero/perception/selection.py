"""Grasp selection (paper appendix "Grasp Selection"): choose the hand by the object's side, drop grasps
approaching from the side opposite the hand, drop grasps too high or too low for the object's
gravity-aligned height (estimated from depth), then take the most table-parallel grasp with the highest
confidence.

Everything here is computed from the object's depth points and the support height — never from the
simulator's object pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError, NoGraspError
from hero.perception.grasp_proposer import Grasp
from hero.robot.g1 import Hand


@dataclass(frozen=True)
class SelectionConfig:
    # Paper: "filter out the grasp poses that lie on the opposite side of the object relative to the
    # robot's hand". A grasp is dropped when its approach points back towards the hand's side by more
    # than this lateral component, or back towards the hand by more than this component along the
    # horizontal hand-to-object direction (0 = any approach with a component towards the hand is dropped).
    side_tolerance: float = 0.1
    # Paper: "filter out grasps that are too high or too low based on a gravity-aligned height estimation".
    # Thresholds are not given; ours: keep grasp centres between 15 % and 85 % of the object's height and
    # at least 2 cm above the support.
    height_band: tuple[float, float] = (0.15, 0.85)
    min_height_above_support: float = 0.02
    # "select the grasp that lies most parallel to the ground with the highest confidence": grasps whose
    # approach is within this many degrees of the most horizontal one compete on score.
    parallel_tolerance_deg: float = 10.0
    # hand by the object's side: right hand for objects at y < center_y in the base frame (paper §5.1's
    # baselines use the right hand; HERO picks the hand on the object's side)
    center_y: float = 0.0

    def __post_init__(self) -> None:
        lo, hi = self.height_band
        if not 0.0 <= lo < hi <= 1.0:
            raise InvalidInputError(f"height_band must satisfy 0 ≤ low < high ≤ 1, got {self.height_band}")
        if not 0.0 <= self.parallel_tolerance_deg <= 90.0:
            raise InvalidInputError(f"parallel_tolerance_deg must lie in [0, 90], got {self.parallel_tolerance_deg}")
        if not -1.0 <= self.side_tolerance <= 1.0:
            raise InvalidInputError(f"side_tolerance must lie in [-1, 1], got {self.side_tolerance}")
        if self.min_height_above_support < 0:
            raise InvalidInputError("min_height_above_support must be non-negative")


@dataclass(frozen=True, eq=False)
class ObjectGeometry:
    """What depth tells about the object: centroid of its visible points (base frame), the support
    height and the object's top, both along ``up``."""

    centroid: NDArray[np.float64]
    support_height: float
    top_height: float
    up: NDArray[np.float64]

    @property
    def height(self) -> float:
        return self.top_height - self.support_height

    @classmethod
    def from_points(cls, object_points: NDArray, up: NDArray, support_height: float) -> ObjectGeometry:
        up = np.asarray(up, float) / np.linalg.norm(up)
        pts = np.asarray(object_points, float)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts) == 0:
            raise NoGraspError("the object has no valid depth points")
        h = pts @ up
        return cls(pts.mean(axis=0), float(support_height), float(np.percentile(h, 99.5)), up)


def narrowing(
    object_points: NDArray, axis: NDArray, up: NDArray, height: float, rise: float, thickness: float = 0.01
) -> float:
    """How much narrower (a fraction of its extent there) the object's visible points span along ``axis``,
    projected horizontal, in a slice ``rise`` m above ``height`` (along ``up``) than in the slice at ``height``;
    0 when either slice holds fewer than 8 points or the axis is vertical. Contacts raised where a round object
    narrows lie above its widest part, where closing presses it down."""
    u = np.asarray(up, float) / np.linalg.norm(up)
    a = np.asarray(axis, float) - (np.asarray(axis, float) @ u) * u
    if np.linalg.norm(a) < 1e-6 or not thickness > 0.0:
        return 0.0
    a /= np.linalg.norm(a)
    pts = np.asarray(object_points, float)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    h, x = pts @ u, pts @ a

    def extent(z: float) -> float | None:
        inside = np.abs(h - z) <= thickness / 2
        return float(np.ptp(x[inside])) if inside.sum() >= 8 else None

    at, above = extent(height), extent(height + rise)
    if at is None or above is None or at <= 0.0:
        return 0.0
    return max(0.0, 1.0 - above / at)


def choose_hand(geometry: ObjectGeometry, cfg: SelectionConfig | None = None) -> Hand:
    """The hand on the object's side of the body."""
    cfg = cfg or SelectionConfig()
    return Hand.RIGHT if geometry.centroid[1] < cfg.center_y else Hand.LEFT


@dataclass(frozen=True, eq=False)
class Selection:
    grasp: Grasp
    hand: Hand
    counts: dict[str, int] = field(default_factory=dict)  # grasps left after each filter


def select_grasp(
    grasps: list[Grasp],
    geometry: ObjectGeometry,
    hand: Hand,
    hand_position_base: NDArray,
    cfg: SelectionConfig | None = None,
) -> Selection:
    """The selected grasp for ``hand`` (whose palm is at ``hand_position_base``); NoGraspError when a filter
    leaves nothing, naming the filter."""
    cfg = cfg or SelectionConfig()
    counts = {"proposed": len(grasps)}
    if not grasps:
        raise NoGraspError("the grasp proposer found no collision-free grasp on the object")
    up = geometry.up
    A = np.array([g.approach for g in grasps])
    P = np.array([g.position for g in grasps])
    S = np.array([g.score for g in grasps])

    # 1. side: the gripper must come from the hand's side of the object — neither from beside it away
    # from the hand (the lateral component) nor from behind it (the component along the horizontal
    # hand-to-object direction); either would take the hand round the object
    lateral = np.cross(up, np.array([1.0, 0.0, 0.0]))  # base +y made horizontal
    lateral /= np.linalg.norm(lateral)
    towards = geometry.centroid - np.asarray(hand_position_base, float)
    towards = towards - (towards @ up) * up
    side = float(np.sign(towards @ lateral)) or 1.0
    keep = (A @ lateral) * side >= -cfg.side_tolerance
    n = float(np.linalg.norm(towards))
    if n > 1e-6:  # a hand right above the object has no "behind"
        keep &= A @ (towards / n) >= -cfg.side_tolerance
    counts["side"] = int(keep.sum())
    if not keep.any():
        raise NoGraspError(f"every proposed grasp approaches from the side opposite the {hand.value} hand")

    # 2. height band along gravity
    h = P @ up - geometry.support_height
    lo = max(cfg.min_height_above_support, cfg.height_band[0] * geometry.height)
    hi = cfg.height_band[1] * geometry.height
    keep &= (h >= lo) & (h <= hi)
    counts["height"] = int(keep.sum())
    if not keep.any():
        raise NoGraspError(
            f"no grasp lies between {lo * 100:.1f} and {hi * 100:.1f} cm above the support "
            f"(object height {geometry.height * 100:.1f} cm)"
        )

    # 3. most table-parallel, then highest confidence
    elevation = np.degrees(np.arcsin(np.clip(np.abs(A @ up), 0.0, 1.0)))
    best_elev = elevation[keep].min()
    keep &= elevation <= best_elev + cfg.parallel_tolerance_deg
    counts["parallel"] = int(keep.sum())
    idx = np.nonzero(keep)[0]
    chosen = int(idx[np.argmax(S[idx])])
    return Selection(grasps[chosen], hand, counts)


def approach_elevation_deg(grasp: Grasp, up: NDArray) -> float:
    """Angle between the grasp's approach and the horizontal plane (0 = table-parallel)."""
    u = np.asarray(up, float) / np.linalg.norm(up)
    return math.degrees(math.asin(min(1.0, abs(float(grasp.approach @ u)))))
