"""The reach benchmark's targets, drawn as the authors draw ``hero_bench_v1`` (``data_tools/reach_specs.py``
``sample_bench_specs``) and selected as they select them (``data_tools/build_reach_bench.py`` ``select_goals``).

Per table height (index k in the protocol's order) one Latin hypercube of ``candidates_per_height`` rows and eight
columns, seeded with ``seed + 7919 + k``, places every candidate: x, |y| (on the hand's side), z above the table,
yaw, pitch, roll, the table edge's gap to the toe line and the pelvis drop, each mapped linearly onto its range.
Goal index g uses row g; even indices are right-hand goals, odd ones left-hand. The palm point is raised until the
hand's box clears the table top by the margin, then moved onto the table when it lies less than 3 cm past the edge
(the table stays where it is). One generator seeded with ``seed`` then draws, candidate after candidate and height
after height, the stance half-width and a clip seed, as the authors' sampler does (our plant keeps the default
stance; the value is recorded). The base posture comes from :func:`hero.bench.base_posture.bench_base`.

Selection keeps, per (height, hand), the first ``per_hand`` accepted candidates by goal index; with several
acceptance levels (strictest first) the later levels only fill what the earlier left short, in goal-index order.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from hero.bench.base_posture import bench_base
from hero.bench.protocol import HERO_BENCH_V1, ReachProtocol
from hero.errors import InvalidInputError
from hero.geometry.se3 import make_pose
from hero.kinematics.ik import target_rotation
from hero.robot.g1 import Hand

Acceptor = Callable[["ReachTarget"], bool]


def stratified_lhs(count: int, dims: int, seed: int) -> np.ndarray:
    """A Latin hypercube in [0, 1)^dims: in every column each of the ``count`` strata holds one row. Column by
    column, a permutation of the strata and then a uniform offset inside each are drawn from one generator."""
    if count < 1 or dims < 1:
        raise InvalidInputError(f"a Latin hypercube needs count ≥ 1 and dims ≥ 1, got {count}, {dims}")
    rng = np.random.default_rng(seed)
    columns = []
    for _ in range(dims):
        strata = rng.permutation(count).astype(float)
        columns.append((strata + rng.random(count)) / count)
    return np.stack(columns, axis=1)


def hand_box_lowest(R_heading_palm: np.ndarray, hand: Hand, protocol: ReachProtocol = HERO_BENCH_V1) -> float:
    """How far (m, ≤ 0) the hand's box reaches below the palm point when the palm is turned by ``R_heading_palm``."""
    (x0, x1), (y0, y1), (z0, z1) = protocol.hand_box
    mirror = 1.0 if hand is Hand.RIGHT else -1.0  # the box is given for the right hand: the thumb side mirrors
    corners = np.array([[x, mirror * y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)])
    return float(min(0.0, (corners @ np.asarray(R_heading_palm, float).T)[:, 2].min()))


def hand_for_goal(goal_index: int) -> Hand:
    """Hands alternate by goal index: even → right, odd → left."""
    return Hand.RIGHT if goal_index % 2 == 0 else Hand.LEFT


@dataclass(frozen=True)
class ReachTarget:
    """One benchmark goal: a palm pose for one hand over its own table, with the base posture its reach uses."""

    index: int  # position in the selected benchmark list
    candidate: int  # goal index within its table height
    hand: Hand
    table_height: float  # m, table top
    table_edge_x: float  # m, near edge of the table
    T_heading_palm: np.ndarray = field(repr=False, compare=False)  # (4, 4); compared in __eq__
    roll: float = 0.0  # rad
    pitch: float = 0.0  # rad, negative = fingers down
    yaw: float = 0.0  # rad
    base_drop: float = 0.0  # m, pelvis drop below the standing height
    pelvis_pitch: float = 0.0  # rad, the base's forward lean of the pelvis
    waist_pitch: float = 0.0  # rad, the base's forward bend of the waist
    reach_prefilter_ok: bool = True  # whether the base's lean passed the authors' geometric reach check
    x_shifted: bool = False  # the palm point was moved onto the table (3 cm past its edge)
    clearance_raised: bool = False  # the palm point was raised so that the hand's box clears the table
    stance_half_width: float = 0.0  # m, the authors' sampled stance (not used by our plant)
    bank_index: int = -1  # the candidate's number in the authors' bank: height index × candidates + goal index
    protocol_name: str = HERO_BENCH_V1.name
    level: int = 0  # index of the acceptance level that kept it (0 = strictest)

    def __post_init__(self) -> None:
        T = np.asarray(self.T_heading_palm, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidInputError(f"T_heading_palm must be a finite 4×4 pose, got shape {T.shape}")
        T = T.copy()
        T.setflags(write=False)
        object.__setattr__(self, "T_heading_palm", T)
        if not 0.0 < self.table_height <= 1.5:
            raise InvalidInputError(f"table height must lie in (0, 1.5] m, got {self.table_height}")
        if self.base_drop < 0:
            raise InvalidInputError(f"base drop must be ≥ 0, got {self.base_drop}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ReachTarget):
            return NotImplemented
        same = all(getattr(self, f) == getattr(other, f) for f in _SCALAR_FIELDS)
        return same and bool(np.array_equal(self.T_heading_palm, other.T_heading_palm))

    def __hash__(self) -> int:
        return hash(tuple(getattr(self, f) for f in _SCALAR_FIELDS))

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
        """The authors' file stem of this candidate, e.g. ``h050__hero_bench_v1_000001``."""
        return f"{self.height_tag}__{self.protocol_name}_{self.bank_index:06d}"


_SCALAR_FIELDS = tuple(f for f in ReachTarget.__dataclass_fields__ if f != "T_heading_palm")


def _candidate(u: np.ndarray, goal: int, height_index: int, table: float, p: ReachProtocol) -> ReachTarget:
    """The candidate of one Latin-hypercube row ``u`` (before the generator's stance draw)."""
    hand = hand_for_goal(goal)
    lerp = lambda r, v: r[0] + (r[1] - r[0]) * float(v)  # noqa: E731
    x = lerp(p.x_range, u[0])
    y = hand.sign * lerp(p.abs_y_range, u[1])
    z_raw = table + lerp(p.z_above_range, u[2])
    yaw, pitch, roll = (np.deg2rad(lerp(r, v)) for r, v in ((p.yaw_deg, u[3]), (p.pitch_deg, u[4]), (p.roll_deg, u[5])))
    R = target_rotation(hand, roll, pitch, yaw)
    z_min = table - hand_box_lowest(R, hand, p) + p.clearance_margin
    z = max(z_raw, z_min)
    edge = p.toe_x + lerp(p.edge_gap_range, u[6])
    shifted = edge + p.min_past_edge > x
    if shifted:  # the robot–table distance is kept; the goal moves onto the table
        x = edge + p.min_past_edge
    squat = table < p.squat_below
    drop = lerp(p.squat_drop_range if squat else p.stand_drop_range, u[7])
    position = np.array([x, y, z])
    base = bench_base(table, drop, position, hand, p)
    return ReachTarget(
        index=-1,
        candidate=goal,
        hand=hand,
        table_height=float(table),
        table_edge_x=float(edge),
        T_heading_palm=make_pose(R, position),
        roll=float(roll),
        pitch=float(pitch),
        yaw=float(yaw),
        base_drop=float(drop),
        pelvis_pitch=base.pelvis_pitch,
        waist_pitch=base.waist_pitch,
        reach_prefilter_ok=base.reach_prefilter_ok,
        x_shifted=bool(shifted),
        clearance_raised=bool(z > z_raw + 1e-12),
        bank_index=height_index * p.candidates_per_height + goal,
        protocol_name=p.name,
    )


def candidate_pool(protocol: ReachProtocol = HERO_BENCH_V1) -> list[ReachTarget]:
    """Every candidate of the protocol, height by height in the protocol's order, goal index by goal index."""
    p = protocol
    rng = np.random.default_rng(p.seed)
    pool: list[ReachTarget] = []
    for k, table in enumerate(p.table_heights):
        lhs = stratified_lhs(p.candidates_per_height, p.lhs_dimensions, p.seed + p.lhs_seed_offset + k)
        for goal in range(p.candidates_per_height):
            c = _candidate(lhs[goal], goal, k, table, p)
            half_width = float(rng.uniform(*p.stance_half_width_range))
            rng.integers(0, 2**31 - 1)  # the clip seed the authors' sampler draws next (unused here)
            pool.append(replace(c, stance_half_width=half_width))
    return pool


@dataclass(frozen=True)
class HeightSelection:
    """What happened at one table height: how many candidates were examined and accepted per hand."""

    table_height: float
    candidates_drawn: int  # the highest goal index examined + 1
    accepted: dict[Hand, int]
    wanted_per_hand: int
    selected_goals: dict[Hand, tuple[int, ...]] = field(default_factory=dict)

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


def _levels(accept: Acceptor | Sequence[Acceptor] | None) -> list[Acceptor]:
    if accept is None:
        return [lambda _t: True]
    if callable(accept):
        return [accept]
    levels = list(accept)
    if not levels or not all(callable(a) for a in levels):
        raise InvalidInputError("accept must be a callable or a non-empty sequence of callables (strictest first)")
    return levels


def select_reach_benchmark(
    protocol: ReachProtocol = HERO_BENCH_V1,
    accept: Acceptor | Sequence[Acceptor] | None = None,
    progress: Callable[[], None] | None = None,
) -> ReachBenchmark:
    """Per (height, hand) the first ``protocol.per_hand`` accepted candidates by goal index (see the module
    docstring). A check runs only on candidates the selection still needs; ``progress`` is called after each."""
    levels = _levels(accept)
    want = protocol.per_hand
    pool = candidate_pool(protocol)
    targets: list[ReachTarget] = []
    record: list[HeightSelection] = []
    for table in protocol.table_heights:
        cands = [c for c in pool if c.table_height == table]
        chosen: dict[int, int] = {}  # goal index → level
        count = {hand: 0 for hand in Hand}
        drawn = 0
        for level, ok in enumerate(levels):
            for c in cands:
                if all(n >= want for n in count.values()):
                    break
                if c.candidate in chosen or count[c.hand] >= want:
                    continue
                drawn = max(drawn, c.candidate + 1)
                passed = ok(c)
                if progress is not None:
                    progress()
                if passed:
                    chosen[c.candidate] = level
                    count[c.hand] += 1
        kept = [c for c in cands if c.candidate in chosen]
        targets += [replace(c, index=len(targets) + i, level=chosen[c.candidate]) for i, c in enumerate(kept)]
        goals = {hand: tuple(c.candidate for c in kept if c.hand is hand) for hand in Hand}
        record.append(
            HeightSelection(
                table_height=table, candidates_drawn=drawn, accepted=count, wanted_per_hand=want, selected_goals=goals
            )
        )
    return ReachBenchmark(targets=targets, heights=record)


def sample_reach_targets(
    per_height: int = 2 * HERO_BENCH_V1.per_hand,
    seed: int = HERO_BENCH_V1.seed,
    table_heights: Sequence[float] = HERO_BENCH_V1.table_heights,
    accept: Acceptor | Sequence[Acceptor] | None = None,
    max_candidates: int | None = None,
    protocol: ReachProtocol = HERO_BENCH_V1,
) -> list[ReachTarget]:
    """``per_height`` targets per table height, half per hand, drawn as the protocol draws them from
    ``max_candidates`` candidates per height (default: the protocol's, at least ``per_height``). Without ``accept``
    every candidate is kept, so the first ``per_height`` goal indices form the set. Warns (UserWarning) when a height
    ends short; :func:`select_reach_benchmark` gives the counts."""
    if per_height < 2 or per_height % 2:
        raise InvalidInputError(f"per_height must be an even number ≥ 2 (half per hand), got {per_height}")
    n = max(per_height, protocol.candidates_per_height) if max_candidates is None else max_candidates
    if n < per_height:
        raise InvalidInputError(f"max_candidates ({n}) must be at least per_height ({per_height})")
    p = replace(
        protocol,
        seed=seed,
        table_heights=tuple(float(h) for h in table_heights),
        candidates_per_height=n,
        per_hand=per_height // 2,
    )
    bench = select_reach_benchmark(p, accept)
    for h in bench.heights:
        if h.shortfall:
            got = ", ".join(f"{hand.value} {k}/{h.wanted_per_hand}" for hand, k in h.accepted.items())
            warnings.warn(
                f"table {h.table_height:.2f} m: only {got} targets accepted from {h.candidates_drawn} candidates",
                stacklevel=2,
            )
    return bench.targets
