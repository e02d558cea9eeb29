"""The base posture of a reach target, as the authors choose it (``data_tools/reach_specs.py`` ``_bench_base``).

A target carries a pelvis drop below the standing height. The torso lean is ramped from upright to the table's
maximum in :attr:`ReachProtocol.lean_steps` steps, split between pelvis pitch (40 %) and waist pitch (60 %, at most the
waist limit); a lean is usable when a flat-foot leg solution exists for the pelvis height and pitch and the thigh
stays clear of the torso, and the first usable lean whose shoulder can reach the target (and whose palm point is
clear of the torso column and the legs) is kept. When none passes, the last usable lean is kept and the target says
so. The result is what the reach IK is pulled towards (:class:`hero.kinematics.ik.BaseTarget`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hero.bench.protocol import HERO_BENCH_V1, LegModel, ReachProtocol
from hero.errors import InvalidInputError
from hero.robot.g1 import Hand


def _rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@dataclass(frozen=True)
class LegPrior:
    """A sagittal flat-foot leg solution: joint angles (rad) for a pelvis height and pitch."""

    hip_pitch: float
    knee: float
    ankle_pitch: float
    pelvis_x: float  # m, pelvis ahead of the ankle
    feasible: bool


def leg_prior(height: float, pelvis_pitch: float, legs: LegModel = HERO_BENCH_V1.legs) -> LegPrior:
    """Hip, knee and ankle pitch that put the pelvis at ``height`` above a flat sole with the pelvis pitched by
    ``pelvis_pitch`` (forward lean positive). Over a grid of pelvis x offsets from the ankle the two-link leg is solved
    in closed form; among the offsets within the joint ranges (less a margin), the knee's soft maximum and the
    flat-foot closure rule, the one nearest the preferred offset wins (a tiny knee term breaks ties)."""
    L1, L2, m = legs.thigh, legs.shank, legs.joint_margin
    start, stop, step = legs.pelvis_x_grid
    d = np.arange(start, stop + 1e-9, step)
    ankle_x, ankle_z = -d, -(height - legs.ankle_to_sole)  # the ankle relative to the pelvis
    hip_x, hip_z = -legs.hip_drop * np.sin(pelvis_pitch), -legs.hip_drop * np.cos(pelvis_pitch)
    dx, dz = ankle_x - hip_x, ankle_z - hip_z
    L = np.hypot(dx, dz)
    lo_len, hi_len = abs(L1 - L2) + 1e-6, L1 + L2 - 1e-6
    in_reach = (L >= lo_len) & (L <= hi_len)
    L = np.clip(L, lo_len, hi_len)
    knee = np.arccos(np.clip((L**2 - L1**2 - L2**2) / (2.0 * L1 * L2), -1.0, 1.0))
    thigh_angle = np.arctan2(-dx, -dz) - np.arctan2(L2 * np.sin(knee), L1 + L2 * np.cos(knee))
    hip = thigh_angle - pelvis_pitch
    ankle = -(pelvis_pitch + hip + knee)  # the sole flat on the floor
    (a_lo, a_hi), (k_lo, _), (h_lo, h_hi) = legs.ankle_pitch_range, legs.knee_range, legs.hip_pitch_range
    violation = np.maximum(0.0, a_lo + m - ankle) + np.maximum(0.0, ankle - (a_hi - m))
    ok = (
        in_reach
        & (violation <= 0.0)
        & (knee <= legs.knee_soft_max)
        & (knee >= k_lo + m)
        & (hip >= h_lo + m)
        & (hip <= h_hi - m)
        & (knee - np.abs(hip) + pelvis_pitch <= legs.flat_foot_closure_max + 1e-9)
    )
    if np.any(ok):
        i = int(np.argmin(np.where(ok, (d - legs.pelvis_x_preferred) ** 2 + 1e-4 * knee, np.inf)))
        return LegPrior(float(hip[i]), float(knee[i]), float(ankle[i]), float(d[i]), True)
    score = np.where(in_reach, violation + 0.05 * np.abs(d - legs.pelvis_x_preferred), np.inf)
    i = int(np.argmin(score)) if np.isfinite(score).any() else int(np.argmin(np.abs(d - legs.pelvis_x_preferred)))
    return LegPrior(float(hip[i]), float(knee[i]), float(ankle[i]), float(d[i]), False)


@dataclass(frozen=True)
class BasePosture:
    """A target's base: pelvis height and pitch, waist pitch, and the leg prior they imply."""

    pelvis_drop: float  # m below the standing height
    pelvis_height: float  # m above the floor
    lean: float  # rad, the whole torso lean
    pelvis_pitch: float  # rad, forward positive
    waist_pitch: float  # rad, forward positive
    legs: LegPrior
    reach_prefilter_ok: bool  # whether the kept lean passed the geometric reach check

    def __post_init__(self) -> None:
        if not (0.0 <= self.pelvis_drop < self.pelvis_height + self.pelvis_drop):
            raise InvalidInputError(
                f"pelvis drop must be ≥ 0 and leave the pelvis above the floor, got {self.pelvis_drop}"
            )


def _shoulder(pelvis: np.ndarray, pelvis_pitch: float, waist_pitch: float, hand: Hand, p: ReachProtocol) -> np.ndarray:
    f = p.prefilter
    R_pelvis = _rot_y(pelvis_pitch)
    waist = pelvis + R_pelvis @ np.array([0.0, 0.0, f.waist_to_torso_z])
    local = np.array(f.shoulder_offset_pelvis) * np.array([1.0, hand.sign, 1.0])
    local[2] -= f.waist_to_torso_z
    return waist + R_pelvis @ _rot_y(waist_pitch) @ local


def _segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip(np.dot(x - a, ab) / max(1e-12, float(np.dot(ab, ab))), 0.0, 1.0))
    return float(np.linalg.norm(x - (a + t * ab)))


def reach_prefilter(
    target: np.ndarray,
    hand: Hand,
    height: float,
    pelvis_pitch: float,
    waist_pitch: float,
    legs: LegPrior,
    p: ReachProtocol = HERO_BENCH_V1,
) -> bool:
    """The authors' geometric reach check of a palm point ``target`` (heading frame, pelvis above the origin): the
    shoulder within the arm's reach, the point outside the torso column and clear of both legs."""
    f, g = p.prefilter, p.legs
    x = np.asarray(target, dtype=float)
    pelvis = np.array([0.0, 0.0, height])
    shoulder = _shoulder(pelvis, pelvis_pitch, waist_pitch, hand, p)
    if not f.arm_reach[0] <= float(np.linalg.norm(x - shoulder)) <= f.arm_reach[1]:
        return False
    mid = 0.5 * (
        _shoulder(pelvis, pelvis_pitch, waist_pitch, Hand.LEFT, p)
        + _shoulder(pelvis, pelvis_pitch, waist_pitch, Hand.RIGHT, p)
    )
    if pelvis[2] - f.body_column_below_pelvis <= x[2] <= mid[2] + f.body_column_above_shoulders:
        a = float(np.clip((x[2] - pelvis[2]) / max(1e-6, mid[2] - pelvis[2]), 0.0, 1.0)) if x[2] >= pelvis[2] else 0.0
        axis = pelvis + a * (mid - pelvis)
        if float(np.hypot(x[0] - axis[0], x[1] - axis[1])) < f.body_exclusion_radius:
            return False
    R_pelvis = _rot_y(pelvis_pitch)
    for side in Hand:
        hip = pelvis + R_pelvis @ np.array([0.0, side.sign * g.hip_lateral, -g.hip_drop])
        R_thigh = R_pelvis @ _rot_y(legs.hip_pitch)
        knee = hip + R_thigh @ np.array([0.0, 0.0, -g.thigh])
        ankle = knee + R_thigh @ _rot_y(legs.knee) @ np.array([0.0, 0.0, -g.shank])
        if _segment_distance(x, hip, knee) < f.thigh_clearance or _segment_distance(x, knee, ankle) < f.shank_clearance:
            return False
    return True


def bench_base(
    table_height: float, drop: float, target: np.ndarray, hand: Hand, p: ReachProtocol = HERO_BENCH_V1
) -> BasePosture:
    """The base of one target: its sampled pelvis drop and the first lean of the ramp that passes the prefilter."""
    squat = table_height < p.squat_below
    lean_max = np.deg2rad(p.squat_lean_deg_max if squat else p.stand_lean_deg_max)
    height = p.standing_root_z - drop
    last: BasePosture | None = None
    for k in range(p.lean_steps):
        lean = lean_max * k / (p.lean_steps - 1)
        pelvis_pitch = p.lean_pelvis_share * lean
        waist_pitch = min((1.0 - p.lean_pelvis_share) * lean, p.waist_pitch_limit)
        legs = leg_prior(height, pelvis_pitch, p.legs)
        if not legs.feasible or abs(legs.hip_pitch) + max(0.0, waist_pitch) > p.legs.thigh_torso_max_fold + 1e-9:
            continue
        ok = reach_prefilter(target, hand, height, pelvis_pitch, waist_pitch, legs, p)
        last = BasePosture(float(drop), float(height), float(lean), float(pelvis_pitch), float(waist_pitch), legs, ok)
        if ok:
            return last
    if last is None:
        raise InvalidInputError(f"no flat-foot base for a {table_height:.2f} m table with a {drop:.3f} m pelvis drop")
    return last
