"""The authors' released reach protocol ``hero_bench_v1`` (its paper layer: 180 targets), as configuration.

Every number of the protocol lives here, each with the file of the authors' repository (RunpeiDong/HERO) it comes
from. The sampler that uses them is :mod:`hero.bench.targets`, the base posture of a target
:mod:`hero.bench.base_posture`, the scoring :mod:`hero.bench.metrics`. Positions are in the heading frame: x forward,
y left, z up, origin on the floor midway between the two ankle joints (the authors' stance centre). SI units; angles
in radians unless a name says degrees.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hero.errors import InvalidInputError

Range = tuple[float, float]


def _check_range(name: str, r: Range, lo: float = -np.inf, hi: float = np.inf) -> None:
    if len(r) != 2 or not all(np.isfinite(v) for v in r) or r[0] > r[1] or r[0] < lo or r[1] > hi:
        raise InvalidInputError(f"{name} must be a finite range [low, high] within [{lo}, {hi}], got {r}")


@dataclass(frozen=True)
class LegModel:
    """The authors' sagittal leg chain pelvis → hip pitch → knee → ankle pitch → sole and its joint ranges, with which
    they choose a flat-foot base for a target (``data_tools/reach_specs.py``: ``LegGeometry``, ``HIP_PITCH_RANGE``,
    ``KNEE_RANGE``, ``ANKLE_PITCH_RANGE``, ``FLAT_FOOT_CLOSURE_MAX``, ``THIGH_TORSO_MAX_FOLD``, ``KNEE_SOFT_MAX``,
    ``solve_leg_prior``)."""

    hip_drop: float = 0.1027  # m, pelvis origin to the hip pitch axis
    hip_lateral: float = 0.1186  # m, pelvis midline to the knee / ankle
    thigh: float = 0.3366  # m, hip pitch axis to knee axis
    shank: float = 0.30001  # m, knee axis to ankle pitch axis
    ankle_to_sole: float = 0.05256  # m, ankle pitch axis to the sole plane
    hip_pitch_range: Range = (-2.5307, 2.8798)  # rad
    knee_range: Range = (-0.0873, 2.8798)  # rad
    ankle_pitch_range: Range = (-0.8727, 0.5236)  # rad
    joint_margin: float = 0.01  # rad kept from every range end by the prior
    flat_foot_closure_max: float = 0.87  # rad, knee − |hip pitch| + pelvis pitch ≤ this with the sole flat
    thigh_torso_max_fold: float = 2.05  # rad, |hip pitch| + waist pitch ≤ this (thigh clear of the torso)
    knee_soft_max: float = 2.4  # rad
    pelvis_x_grid: tuple[float, float, float] = (-0.30, 0.15, 0.0025)  # m, pelvis ahead of the ankle: start, stop, step
    pelvis_x_preferred: float = -0.02  # m, the prior picks the feasible pelvis x nearest to this

    def __post_init__(self) -> None:
        for name in ("hip_drop", "hip_lateral", "thigh", "shank", "ankle_to_sole"):
            if not 0 < getattr(self, name) < 1:
                raise InvalidInputError(f"LegModel.{name} must lie in (0, 1) m, got {getattr(self, name)}")
        for name in ("hip_pitch_range", "knee_range", "ankle_pitch_range"):
            _check_range(f"LegModel.{name}", getattr(self, name), -np.pi, np.pi)
        a, b, step = self.pelvis_x_grid
        if not (a < b and step > 0):
            raise InvalidInputError(
                f"LegModel.pelvis_x_grid must be (start < stop, step > 0), got {self.pelvis_x_grid}"
            )


@dataclass(frozen=True)
class ReachPrefilter:
    """The authors' cheap geometric reachability check that picks the torso lean of a target
    (``data_tools/reach_specs.py``: ``SHOULDER_OFFSET_PELVIS``, ``WAIST_TO_TORSO_Z``, ``ARM_REACH_MIN`` /
    ``ARM_REACH_MAX``, ``BODY_EXCLUSION_RADIUS``, ``LEG_CLEARANCE_THIGH`` / ``LEG_CLEARANCE_SHANK``,
    ``target_reachable``)."""

    shoulder_offset_pelvis: tuple[float, float, float] = (0.0, 0.1002, 0.2918)  # m, left shoulder pitch link
    waist_to_torso_z: float = 0.054  # m
    arm_reach: Range = (0.12, 0.38)  # m, palm point to the shoulder
    body_exclusion_radius: float = 0.24  # m, palm point to the torso axis (xy)
    body_column_above_shoulders: float = 0.12  # m, the body column ends this far above the shoulders ...
    body_column_below_pelvis: float = 0.55  # m, ... and this far below the pelvis
    thigh_clearance: float = 0.15  # m, palm point to the hip → knee segment
    shank_clearance: float = 0.14  # m, palm point to the knee → ankle segment

    def __post_init__(self) -> None:
        _check_range("ReachPrefilter.arm_reach", self.arm_reach, 0.0, 2.0)


@dataclass(frozen=True)
class ReachProtocol:
    """``hero_bench_v1``'s paper layer: how its 180 targets are drawn and selected, and how an episode is scored."""

    name: str = "hero_bench_v1"
    # the generator bank of hero_bench_v1 (data_tools/reach_specs.py BENCH_V1_LEGACY_SEEDS)
    seed: int = 20260906
    # ---- targets (data_tools/reach_specs.py, PROFILES["hero_bench_v1"] and sample_bench_specs)
    table_heights: tuple[float, ...] = (0.50, 0.74, 0.88)  # m, table tops: h050 / h074 / h088
    candidates_per_height: int = 100  # goal indices 0..99 per height; even → right hand, odd → left hand
    per_hand: int = 30  # data_tools/build_reach_bench.py DEFAULT_PER_HAND: the first 30 accepted per (height, hand)
    lhs_dimensions: int = 8  # x, |y|, z above the table, yaw, pitch, roll, edge gap, pelvis drop (in this order)
    lhs_seed_offset: int = 7919  # the Latin hypercube of height index k is seeded with seed + 7919 + k
    x_range: Range = (0.30, 0.50)  # m, palm point
    abs_y_range: Range = (0.10, 0.35)  # m, |y| on the hand's own side (left hand: +y)
    z_above_range: Range = (0.05, 0.15)  # m, palm point above the table top before the clearance raise
    yaw_deg: Range = (-45.0, 45.0)  # about the canonical side grasp (fingers forward, palm to the midline)
    pitch_deg: Range = (-15.0, 10.0)  # negative: fingers down
    roll_deg: Range = (-10.0, 10.0)
    toe_x: float = 0.12  # m, the foot front ahead of the ankle line (reach_specs.py TOE_LOCAL), the edge reference
    edge_gap_range: Range = (0.16, 0.20)  # m, table edge = toe line + gap
    min_past_edge: float = 0.03  # m, the palm point at least this far over the table (BENCH_TARGET_MIN_BEHIND_EDGE)
    clearance_margin: float = 0.02  # m, the hand box clears the table top by this (HAND_SURFACE_CLEARANCE_MARGIN)
    # the Dex-3 hand's box around the palm point in the palm frame, for the right hand (the left mirrors y)
    # (reach_specs.py HAND_BBOX_PALM_FRAME): fingertips 0.175 m ahead, thumb 0.12 m to the midline, ±4.5 cm thick
    hand_box: tuple[Range, Range, Range] = ((-0.06, 0.175), (-0.03, 0.12), (-0.045, 0.045))
    table_depth: float = 0.60  # m
    table_width: float = 1.40  # m (data_tools/hero_reach_generator.py TABLE_WIDTH)
    # ---- base posture (reach_specs.py _bench_base, PROFILES["hero_bench_v1"])
    standing_root_z: float = 0.7567  # m, pelvis height of the default pose with both soles on the floor
    squat_below: float = 0.60  # m, tables lower than this use the squat drops
    stand_drop_range: Range = (0.00, 0.04)  # m, pelvis drop below the standing height
    squat_drop_range: Range = (0.08, 0.14)  # m
    stand_lean_deg_max: float = 45.0
    squat_lean_deg_max: float = 55.0
    lean_pelvis_share: float = 0.4  # of the torso lean; the waist takes the rest (BENCH_LEAN_PELVIS_SHARE)
    lean_steps: int = 8  # the lean ramps 0 → max in this many steps; the first that passes the prefilter is kept
    waist_pitch_limit: float = 0.52  # rad (reach_specs.py WAIST_PITCH_LIMIT)
    stance_half_width_range: Range = (0.11, 0.14)  # m, drawn per target (bench_stance_half_width_range)
    legs: LegModel = field(default_factory=LegModel)
    prefilter: ReachPrefilter = field(default_factory=ReachPrefilter)
    # ---- episodes and windows (docs/benchmark.md; scripts/hero_bench.py REPLAN_ARGS; sim2sim/bench/summary.py,
    # closed_loop_summary.py)
    hold_s: float = 3.0  # s, the reference's hold after the reach; the open-loop hold window [reach end, + 3 s)
    closed_loop_pad_s: float = 4.0  # s, the closed loop runs this long past the hold (--pad-s 4)
    final_window_s: float = 1.0  # s, C3's window: the last second of the padded run
    # ---- failure (sim2sim/bench/terminations.py; the protocol's --fail-causes fall,anchor_xy)
    fall_pelvis_z: float = 0.30  # m: pelvis below this ...
    fall_reference_pelvis_z: float = 0.50  # m: ... while the reference pelvis is above this is a fall
    anchor_xy: float = 0.5  # m, pelvis xy farther than this from the reference pelvis xy
    # ---- success (sim2sim/bench/summary.py DEFAULT_SUCCESS): (m, rad), fail-free and window mean ≤ both
    s75: tuple[float, float] = (0.075, float(np.deg2rad(15.0)))  # open loop, hold window
    s5: tuple[float, float] = (0.05, float(np.deg2rad(10.0)))  # open loop, hold window
    c3: tuple[float, float] = (0.03, float(np.deg2rad(15.0)))  # closed loop, final window

    def __post_init__(self) -> None:
        if not self.table_heights or not all(0.05 <= h <= 1.5 for h in self.table_heights):
            raise InvalidInputError(
                f"table heights must be a non-empty list in [0.05, 1.5] m, got {self.table_heights}"
            )
        if len(set(self.table_heights)) != len(self.table_heights):
            raise InvalidInputError(f"table heights must differ, got {self.table_heights}")
        if self.per_hand < 1 or 2 * self.per_hand > self.candidates_per_height:
            raise InvalidInputError(
                f"per_hand must lie in [1, candidates_per_height / 2], got {self.per_hand} "
                f"of {self.candidates_per_height} candidates"
            )
        if self.lhs_dimensions != 8:
            raise InvalidInputError("the protocol's Latin hypercube has 8 dimensions")
        for name, lo, hi in (
            ("x_range", -1, 2),
            ("abs_y_range", 0, 2),
            ("z_above_range", 0, 1),
            ("yaw_deg", -180, 180),
            ("pitch_deg", -90, 90),
            ("roll_deg", -180, 180),
            ("edge_gap_range", 0, 2),
            ("stand_drop_range", 0, 0.5),
            ("squat_drop_range", 0, 0.5),
            ("stance_half_width_range", 0.02, 0.5),
        ):
            _check_range(f"ReachProtocol.{name}", getattr(self, name), lo, hi)
        for i, r in enumerate(self.hand_box):
            _check_range(f"ReachProtocol.hand_box[{i}]", r, -1, 1)
        if not 0 < self.lean_pelvis_share <= 1:
            raise InvalidInputError(f"lean_pelvis_share must lie in (0, 1], got {self.lean_pelvis_share}")
        if self.lean_steps < 2:
            raise InvalidInputError(f"lean_steps must be ≥ 2, got {self.lean_steps}")
        for name in ("hold_s", "closed_loop_pad_s", "final_window_s", "fall_pelvis_z", "anchor_xy", "standing_root_z"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise InvalidInputError(f"ReachProtocol.{name} must be positive, got {getattr(self, name)}")
        if self.final_window_s > self.hold_s + self.closed_loop_pad_s:
            raise InvalidInputError("the final window must fit in the hold and the padding")
        for name in ("s75", "s5", "c3"):
            t, r = getattr(self, name)
            if not (0 < t < 1 and 0 < r < np.pi):
                raise InvalidInputError(f"ReachProtocol.{name} must be (m in (0, 1), rad in (0, π)), got {(t, r)}")

    # ---- derived windows (relative to the end of the first reach)
    @property
    def closed_loop_s(self) -> float:
        """How long a run continues after the end of its first reach: the hold and the padding (7 s)."""
        return self.hold_s + self.closed_loop_pad_s

    @property
    def final_window(self) -> Range:
        """C3's window after the end of the first reach: [6 s, 7 s)."""
        return self.closed_loop_s - self.final_window_s, self.closed_loop_s

    @property
    def n_targets(self) -> int:
        return 2 * self.per_hand * len(self.table_heights)


HERO_BENCH_V1 = ReachProtocol()
