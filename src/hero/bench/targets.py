"""The paper's reach-benchmark targets: palm poses over tables at three heights (facts §7 "Placement").

Each target carries its own table (edge distance and height), the palm pose in the heading frame, the
sampled roll/pitch/yaw and the base posture (squat drop, lean limit) its reference uses. Candidates
alternate hands by goal index; an optional feasibility check (the IK) filters them, keeping the first
``per_height / 2`` accepted per hand (facts §7: "100 candidates ... the first 30 accepted per hand are kept,
strict level first").
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from hero.errors import InvalidInputError
from hero.geometry.rotations import matrix_from_rpy
from hero.geometry.se3 import make_pose
from hero.robot.g1 import Hand

# ---- protocol constants (facts §7 "Placement", all in the heading frame, SI units)
TOE_LINE_X = 0.12  # m, the toe line the table edge is measured from
TABLE_EDGE_OFFSET = (0.16, 0.20)  # m, edge = toe line + U(...)
TARGET_X = (0.30, 0.50)  # m
MIN_PAST_EDGE = 0.03  # m, the target stays at least this far past the table edge
TARGET_ABS_Y = (0.10, 0.35)  # m, on the active hand's side (left hand: +y)
TARGET_HEIGHT_ABOVE_TABLE = (0.05, 0.15)  # m
TABLE_CLEARANCE = 0.02  # m, the hand envelope clears the table top by this much
YAW_RANGE = (np.deg2rad(-45.0), np.deg2rad(45.0))
PITCH_RANGE = (np.deg2rad(-15.0), np.deg2rad(10.0))  # negative pitch = fingers down (facts §8)
ROLL_RANGE = (np.deg2rad(-10.0), np.deg2rad(10.0))
SQUAT_TABLE_BELOW = 0.60  # m, lower tables make the base squat
SQUAT_DROP = (0.08, 0.14)  # m, base drop for low tables
STAND_DROP = (0.0, 0.04)  # m, base drop otherwise
SQUAT_LEAN_LIMIT = np.deg2rad(55.0)
STAND_LEAN_LIMIT = np.deg2rad(45.0)
LEAN_PELVIS_SHARE = 0.4  # facts §7: lean split 40 % pelvis / 60 % waist
MAX_CANDIDATES_PER_HEIGHT = 100  # facts §7
PAPER_TABLE_HEIGHTS = (0.50, 0.74, 0.88)  # m, h050 / h074 / h088 (facts §7, paper §4)
TABLE_DEPTH = 0.6  # m (facts §7)
TABLE_WIDTH = 1.4  # m (facts §7)

# Our modelling choice, not from the facts: the hand is enclosed by a sphere of this radius around the
# palm point (the Dex-3 palm is about 9 cm across, the open fingers reach ~5 cm past the palm point).
PALM_ENVELOPE_RADIUS = 0.05  # m

Acceptor = Callable[["ReachTarget"], bool]


def identity_rotation(hand: Hand) -> np.ndarray:
    """Neutral palm rotation used when none is given: the palm frame aligned with the heading frame."""
    return np.eye(3)


@dataclass(frozen=True)
class ReachTarget:
    """One benchmark goal: a palm pose for one hand over its own table (heading frame, SI units)."""

    index: int  # position in the returned benchmark list
    candidate: int  # goal index among this height's candidates (hands alternate by it)
    hand: Hand
    table_height: float  # m, table top
    table_edge_x: float  # m, near edge of the table
    T_heading_palm: np.ndarray = field(repr=False, compare=False)  # (4, 4); compared in __eq__
    roll: float  # rad, sampled offset about x
    pitch: float  # rad, negative = fingers down
    yaw: float  # rad
    base_drop: float  # m, how far the base lowers from standing height
    lean_limit: float  # rad, the most the trunk may lean for this goal
    level: int = 0  # index of the acceptance level that kept it (0 = strict)

    def __post_init__(self) -> None:
        T = np.asarray(self.T_heading_palm, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidInputError(f"T_heading_palm must be a finite 4×4 pose, got shape {T.shape}")
        T = T.copy()
        T.setflags(write=False)
        object.__setattr__(self, "T_heading_palm", T)
        if not 0.0 < self.table_height <= 1.5:
            raise InvalidInputError(f"table height must lie in (0, 1.5] m, got {self.table_height}")
        if self.base_drop < 0 or not 0 < self.lean_limit < np.pi / 2:
            raise InvalidInputError("base drop must be ≥ 0 and the lean limit in (0, π/2) rad")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ReachTarget):
            return NotImplemented
        same = all(getattr(self, f) == getattr(other, f) for f in _SCALAR_FIELDS)
        return same and bool(np.array_equal(self.T_heading_palm, other.T_heading_palm))

    @property
    def position(self) -> np.ndarray:
        return self.T_heading_palm[:3, 3].copy()

    @property
    def rotation(self) -> np.ndarray:
        return self.T_heading_palm[:3, :3].copy()

    @property
    def height_tag(self) -> str:
        """The authors' split name, e.g. 'h074' for a 0.74 m table."""
        return f"h{round(self.table_height * 100):03d}"

    @property
    def name(self) -> str:
        return f"{self.height_tag}_{self.candidate:03d}_{self.hand.value}"


_SCALAR_FIELDS = tuple(f for f in ReachTarget.__dataclass_fields__ if f != "T_heading_palm")


@dataclass(frozen=True)
class HeightSelection:
    """What happened at one table height: how many candidates were drawn and accepted per hand."""

    table_height: float
    candidates_drawn: int
    accepted: dict[Hand, int]
    wanted_per_hand: int

    @property
    def shortfall(self) -> int:
        return sum(max(0, self.wanted_per_hand - k) for k in self.accepted.values())


@dataclass(frozen=True)
class ReachBenchmark:
    """The selected targets and the per-height selection record."""

    targets: list[ReachTarget]
    heights: list[HeightSelection]

    @property
    def n_expected(self) -> int:
        return sum(2 * h.wanted_per_hand for h in self.heights)

    @property
    def complete(self) -> bool:
        return all(h.shortfall == 0 for h in self.heights)


def hand_for_candidate(candidate: int) -> Hand:
    """Hands alternate by goal index: even → right, odd → left (30 right + 30 left per height)."""
    return Hand.RIGHT if candidate % 2 == 0 else Hand.LEFT


def _draw_candidate(
    rng: np.random.Generator,
    candidate: int,
    table_height: float,
    neutral_rotation: Callable[[Hand], np.ndarray],
    envelope_radius: float,
) -> ReachTarget:
    """One candidate, drawn in a fixed order so a seed always gives the same targets."""
    hand = hand_for_candidate(candidate)
    edge = TOE_LINE_X + rng.uniform(*TABLE_EDGE_OFFSET)
    x = max(rng.uniform(*TARGET_X), edge + MIN_PAST_EDGE)
    y = hand.sign * rng.uniform(*TARGET_ABS_Y)
    z = table_height + rng.uniform(*TARGET_HEIGHT_ABOVE_TABLE)
    z = max(z, table_height + envelope_radius + TABLE_CLEARANCE)  # the envelope's bottom clears the top
    yaw = rng.uniform(*YAW_RANGE)
    pitch = rng.uniform(*PITCH_RANGE)
    roll = rng.uniform(*ROLL_RANGE)
    squat = table_height < SQUAT_TABLE_BELOW
    drop = rng.uniform(*(SQUAT_DROP if squat else STAND_DROP))
    lean = SQUAT_LEAN_LIMIT if squat else STAND_LEAN_LIMIT
    R0 = np.asarray(neutral_rotation(hand), dtype=float)
    if R0.shape != (3, 3) or not np.allclose(R0.T @ R0, np.eye(3), atol=1e-6):
        raise InvalidInputError(f"neutral_rotation({hand.value}) must return a 3×3 rotation matrix")
    # facts §8: target rotation = Rz(yaw)·Ry(−pitch)·Rx(roll), applied (in the heading frame) to the neutral palm
    R = matrix_from_rpy(roll, -pitch, yaw) @ R0
    return ReachTarget(
        index=-1, candidate=candidate, hand=hand, table_height=float(table_height), table_edge_x=float(edge),
        T_heading_palm=make_pose(R, [x, y, z]), roll=float(roll), pitch=float(pitch), yaw=float(yaw),
        base_drop=float(drop), lean_limit=float(lean),
    )


def _levels(accept: Acceptor | Sequence[Acceptor] | None) -> list[Acceptor]:
    if accept is None:
        return [lambda _t: True]
    if callable(accept):
        return [accept]
    levels = list(accept)
    if not levels or not all(callable(a) for a in levels):
        raise InvalidInputError("accept must be a callable or a non-empty sequence of callables (strict first)")
    return levels


def select_reach_benchmark(
    table_heights: Sequence[float] = PAPER_TABLE_HEIGHTS,
    per_height: int = 60,
    seed: int = 0,
    neutral_rotation: Callable[[Hand], np.ndarray] | None = None,
    accept: Acceptor | Sequence[Acceptor] | None = None,
    max_candidates: int = MAX_CANDIDATES_PER_HEIGHT,
    envelope_radius: float = PALM_ENVELOPE_RADIUS,
) -> ReachBenchmark:
    """Draw and filter the benchmark targets; see :func:`sample_reach_targets`. Returns the selection record too.

    ``accept`` may be a sequence of checks, strictest first: every candidate is tried at the strict level
    first, and looser levels only fill the hands still short, in candidate order.
    """
    heights = [float(h) for h in table_heights]
    if not heights or not all(0.0 < h <= 1.5 for h in heights):
        raise InvalidInputError(f"table heights must be a non-empty list of values in (0, 1.5] m, got {heights}")
    if per_height < 2 or per_height % 2:
        raise InvalidInputError(f"per_height must be an even number ≥ 2 (half per hand), got {per_height}")
    if max_candidates < per_height:
        raise InvalidInputError(f"max_candidates ({max_candidates}) must be at least per_height ({per_height})")
    if not 0.0 <= envelope_radius <= 0.2:
        raise InvalidInputError(f"envelope radius must lie in [0, 0.2] m, got {envelope_radius}")
    neutral = neutral_rotation or identity_rotation
    levels = _levels(accept)
    want = per_height // 2
    targets: list[ReachTarget] = []
    record: list[HeightSelection] = []
    for h in heights:
        # one independent stream per height, keyed by the height in mm so the list order does not matter
        rng = np.random.default_rng(np.random.SeedSequence([seed, round(h * 1000)]))
        cands = [_draw_candidate(rng, i, h, neutral, envelope_radius) for i in range(max_candidates)]
        chosen: dict[int, int] = {}  # candidate → level
        count = {hand: 0 for hand in Hand}
        drawn = 0
        for level, ok in enumerate(levels):
            for c in cands:
                if count[Hand.LEFT] >= want and count[Hand.RIGHT] >= want:
                    break
                if c.candidate in chosen or count[c.hand] >= want:
                    continue
                drawn = max(drawn, c.candidate + 1)
                if ok(c):
                    chosen[c.candidate] = level
                    count[c.hand] += 1
        for c in cands:
            if c.candidate in chosen:
                targets.append(replace(c, index=len(targets), level=chosen[c.candidate]))
        record.append(HeightSelection(table_height=h, candidates_drawn=drawn, accepted=count, wanted_per_hand=want))
    return ReachBenchmark(targets=targets, heights=record)


def sample_reach_targets(
    table_heights: Sequence[float] = PAPER_TABLE_HEIGHTS,
    per_height: int = 60,
    seed: int = 0,
    neutral_rotation: Callable[[Hand], np.ndarray] | None = None,
    accept: Acceptor | Sequence[Acceptor] | None = None,
    max_candidates: int = MAX_CANDIDATES_PER_HEIGHT,
    envelope_radius: float = PALM_ENVELOPE_RADIUS,
) -> list[ReachTarget]:
    """The paper's reach targets: ``per_height`` per table height, half per hand (facts §7).

    Deterministic under ``seed``. Without ``accept`` every candidate is kept, so the first ``per_height``
    candidates form the set. Warns (UserWarning) when a height ends with fewer accepted than wanted; use
    :func:`select_reach_benchmark` for the counts.
    """
    bench = select_reach_benchmark(
        table_heights, per_height, seed, neutral_rotation, accept, max_candidates, envelope_radius
    )
    for h in bench.heights:
        if h.shortfall:
            got = ", ".join(f"{hand.value} {k}/{h.wanted_per_hand}" for hand, k in h.accepted.items())
            warnings.warn(
                f"table {h.table_height:.2f} m: only {got} targets accepted from {h.candidates_drawn} candidates",
                stacklevel=2,
            )
    return bench.targets

