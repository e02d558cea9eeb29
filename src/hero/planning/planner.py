"""Collision-free upper-body reference q_t and matching palm reference ee_t at 50 Hz (paper §3).

The paper plans with cuRobo on the GPU; on the CPU we plan the path with OMPL and time it with Ruckig:

1. Path. The 17 upper-body joints plus one progress coordinate s ∈ [0, 1] that carries the legs and the
   pelvis from start to goal (legs linear in s, pelvis translation linear, rotation slerp). Tried in order:
   (a) the straight segment; (b) a lift detour, what a person does over a table: the palm rises from the
   start (beside the hip) to above the table top, moves over to above the goal and comes down onto it;
   the rising and lowering parts follow a straight palm line by differential IK of the active arm (the
   lowering part is traced backwards from the goal configuration, so it ends there exactly), the idle arm
   swings out a little on the way; (c) RRTConnect in the 18-D box of joint limits × progress (seeded per
   plan), shortcut. Every candidate polyline is checked segment by segment at a joint resolution.
2. Time. A C¹ piecewise-cubic path through the waypoints (shape-preserving tangents, so no coordinate
   overshoots its neighbouring waypoints; the start tangent continues the measured joint velocity) is
   timed by one scalar Ruckig profile under velocity / acceleration / jerk limits bounded through the
   path's derivatives, stretched to at least the authors' T_reach (data_tools/hero_reach_generator.py): the arm
   does not stop at interior waypoints. If that smooth path fails verification, the same waypoints are
   retried with zero tangents at interior waypoints, which traces the checked polyline exactly (stopping
   at each waypoint).
3. Verification. The sampled reference is rejected unless every sample is collision-free, within joint
   limits and within the velocity/acceleration limits by finite differences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import ruckig
from numpy.typing import ArrayLike, NDArray
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou
from scipy.interpolate import CubicHermiteSpline, PchipInterpolator
from scipy.spatial.transform import Rotation

from hero.errors import InvalidInputError, PlanningError
from hero.geometry import matrix_from_rotvec, rotvec_from_matrix, skew
from hero.kinematics.fk import Kinematics
from hero.planning.collision import CollisionWorld
from hero.planning.trajectory import ReferenceTrajectory
from hero.robot import g1
from hero.robot.g1 import Hand

ou.setLogLevel(ou.LOG_ERROR)  # OMPL prints an info line per solve otherwise

_UPPER = g1.UPPER_BODY_SLICE
_LEGS = g1.LOWER_BODY_SLICE
_N_UPPER = 17
_LIMIT_TOL = 1e-9
_LIMIT_SNAP = 0.01  # rad: overshoot of a limit that is snapped back instead of failing
# The active arm's 7 joints inside the 17 upper-body coordinates (BODY_JOINTS order, waist first).
_ARM = {Hand.LEFT: slice(3, 10), Hand.RIGHT: slice(10, 17)}
_SHOULDER_ROLL = 1  # within an arm's 7 joints
_STRETCH_TRIES = 6  # times a smooth path's duration is stretched to meet the limits
_TABLE_MARGIN = 0.10  # m: a table counts as "under the goal" when the goal palm lies within this of its top


@dataclass(frozen=True)
class LiftDetour:
    """One try of the lift detour: palm up beside the body, over to above the goal, down onto it."""

    height: float = 0.15  # m, palm height above the table top under the goal while moving over it
    lateral: float = 0.0  # m, extra outward palm offset while rising (keeps the upper arm off the torso)
    retreat: float = 0.0  # m, the palm moves back this much while rising (keeps the fingers off a near edge)
    s_up: float = 0.3  # progress of legs / pelvis / waist when the palm is up
    s_over: float = 0.7  # progress when the palm is above the goal

    def __post_init__(self) -> None:
        if not (np.isfinite(self.height) and 0.0 <= self.height <= 0.5):
            raise InvalidInputError(f"LiftDetour.height must lie in [0, 0.5] m, got {self.height}")
        if not (np.isfinite(self.lateral) and 0.0 <= self.lateral <= 0.3):
            raise InvalidInputError(f"LiftDetour.lateral must lie in [0, 0.3] m, got {self.lateral}")
        if not (np.isfinite(self.retreat) and 0.0 <= self.retreat <= 0.3):
            raise InvalidInputError(f"LiftDetour.retreat must lie in [0, 0.3] m, got {self.retreat}")
        if not 0.0 <= self.s_up <= self.s_over <= 1.0:
            raise InvalidInputError(f"LiftDetour needs 0 ≤ s_up ≤ s_over ≤ 1, got {self.s_up}, {self.s_over}")


@dataclass(frozen=True)
class PlannerConfig:
    """Limits and budgets of the reference planner (SI units)."""

    dt: float = 0.02  # paper §3: references at 50 Hz
    # Planning limits, well under the authors' re-time thresholds (hero_reach_generator.py: 6 rad/s, 60 rad/s²) and the motors'
    # velocity limits (the authors' sim2sim/plant_params.py, ≥ 20 rad/s).
    max_velocity: float = 1.5  # rad/s
    max_acceleration: float = 6.0  # rad/s²
    max_jerk: float = 30.0  # rad/s³
    max_pelvis_speed: float = 0.3  # m/s, pelvis translation in the heading frame
    max_pelvis_angular_speed: float = 1.0  # rad/s
    # Duration floor, the authors' data_tools/hero_reach_generator.py: T_reach = clip(0.8 + 1.6·path + 0.35·base_travel, 1.5, 6.0)·scale,
    # path = palm path length (m) of the active hand, base_travel = pelvis translation (m).
    duration_base: float = 0.8
    duration_per_palm_metre: float = 1.6
    duration_per_base_metre: float = 0.35
    duration_floor_min: float = 1.5
    duration_floor_max: float = 6.0
    time_scale: float = 1.0
    collision_check_resolution: float = 0.05  # rad: largest joint step between two checked configurations
    # RRTConnect's budget, all attempts together, in collision checks rather than seconds, so that a seeded plan
    # is the same on a busy machine as on an idle one (20 000 checks take about 1 s on one idle laptop core)
    ompl_max_checks: int = 20_000
    start_limit_tolerance: float = 0.05  # rad a start joint may lie outside its limits (it is clipped in)
    # A start inside a clearance (tracking error) is planned away from; its offending pairs may come this much
    # (m) nearer on the way out. A start that touches or penetrates up to ``start_max_penetration`` (fingers
    # resting on the table top at a grasp's pre-grasp) is planned from too, never deeper; a deeper one is refused.
    start_slack: float = 0.0005
    start_max_penetration: float = 0.005
    seed: int = 0  # OMPL is reseeded from this at every plan, so plans are deterministic
    # Lift detours, tried in order after the straight segment (our choice, measured on the benchmark goals).
    lift_detours: tuple[LiftDetour, ...] = (
        LiftDetour(),
        LiftDetour(height=0.2, lateral=0.06),
        LiftDetour(height=0.15, lateral=0.06, retreat=0.10),
    )
    lift_steps: int = 4  # waypoints along each traced palm line (rising, lowering)
    # Waypoints of a straight palm line from the start to the goal, tried after the straight joint-space
    # segment and before the lift detours; 0 = not tried. A short move near the table (a grasp's final
    # approach from its pre-grasp) can bow into the table top in joint space while the palm line stays clear.
    palm_line_steps: int = 0
    lift_orientation_weight: float = 0.3  # m/rad: palm rotation against position in the traced lines
    idle_arm_abduction: float = 0.2  # rad, the idle arm swings out this much while the palm rises

    def __post_init__(self) -> None:
        def check(name: str, lo: float, hi: float) -> None:
            v = getattr(self, name)
            if not (np.isfinite(v) and lo <= v <= hi):
                raise InvalidInputError(f"PlannerConfig.{name} must lie in [{lo}, {hi}], got {v}")

        check("dt", 1e-3, 0.1)
        check("max_velocity", 0.05, 6.0)  # hero_reach_generator.py: re-time above 6 rad/s
        check("max_acceleration", 0.1, 60.0)  # hero_reach_generator.py: re-time above 60 rad/s²
        check("max_jerk", 0.5, 1e4)
        check("max_pelvis_speed", 0.01, 2.0)
        check("max_pelvis_angular_speed", 0.01, 6.0)
        check("start_slack", 0.0, 0.01)
        check("start_max_penetration", 0.0, 0.02)
        check("duration_base", 0.0, 10.0)
        check("duration_per_palm_metre", 0.0, 20.0)
        check("duration_per_base_metre", 0.0, 20.0)
        check("duration_floor_min", 0.0, 30.0)
        check("duration_floor_max", self.duration_floor_min, 60.0)
        check("time_scale", 0.1, 10.0)
        check("collision_check_resolution", 1e-3, 0.5)
        if int(self.ompl_max_checks) != self.ompl_max_checks or not 100 <= self.ompl_max_checks <= 10_000_000:
            raise InvalidInputError(
                f"PlannerConfig.ompl_max_checks must be an integer in [100, 1e7], got {self.ompl_max_checks}"
            )
        check("start_limit_tolerance", 0.0, 0.5)
        check("lift_orientation_weight", 0.0, 10.0)
        check("idle_arm_abduction", 0.0, 1.0)
        if int(self.lift_steps) != self.lift_steps or not 1 <= self.lift_steps <= 50:
            raise InvalidInputError(f"PlannerConfig.lift_steps must be an integer in [1, 50], got {self.lift_steps}")
        if int(self.palm_line_steps) != self.palm_line_steps or not 0 <= self.palm_line_steps <= 50:
            raise InvalidInputError(
                f"PlannerConfig.palm_line_steps must be an integer in [0, 50], got {self.palm_line_steps}"
            )
        if int(self.seed) != self.seed or self.seed < 0:
            raise InvalidInputError(f"PlannerConfig.seed must be an integer ≥ 0, got {self.seed}")
        if not all(isinstance(d, LiftDetour) for d in self.lift_detours):
            raise InvalidInputError("PlannerConfig.lift_detours must hold LiftDetour values")

    def duration_floor(self, palm_path: float, base_travel: float) -> float:
        """hero_reach_generator.py: T_reach = clip(0.8 + 1.6·path + 0.35·base_travel, 1.5, 6.0)·time_scale."""
        raw = self.duration_base + self.duration_per_palm_metre * palm_path + self.duration_per_base_metre * base_travel
        return float(np.clip(raw, self.duration_floor_min, self.duration_floor_max) * self.time_scale)


class _WholeBodyPath:
    """Start and goal of the legs and pelvis, and the map from (upper joints, progress s) to a whole-body
    configuration: legs linear in s, pelvis translation linear, rotation slerp."""

    def __init__(self, q_start: NDArray, T_start: NDArray, q_goal: NDArray, T_goal: NDArray, cfg: PlannerConfig):
        self.legs0, self.legs1 = q_start[_LEGS].copy(), q_goal[_LEGS].copy()
        self.p0, self.p1 = T_start[:3, 3].copy(), T_goal[:3, 3].copy()
        self.R0 = Rotation.from_matrix(T_start[:3, :3])
        self.rotvec = (self.R0.inv() * Rotation.from_matrix(T_goal[:3, :3])).as_rotvec()
        self.base_travel = float(np.linalg.norm(self.p1 - self.p0))
        self._T0 = T_start.copy()
        self.moves = self.base_travel > 0.0 or bool(np.any(self.rotvec != 0.0))
        self._R0m = T_start[:3, :3].copy()
        self._angle = float(np.linalg.norm(self.rotvec))
        axis = self.rotvec / self._angle if self._angle > 0.0 else np.zeros(3)
        self._K = skew(axis)
        self._K2 = self._K @ self._K
        self._I3 = np.eye(3)
        # Pelvis progress as a joint-like coordinate λ ∈ [0, pelvis_range]: moving λ at the joint velocity
        # limit moves the pelvis at its own speed limits.
        self.pelvis_range = cfg.max_velocity * max(
            self.base_travel / cfg.max_pelvis_speed, float(np.linalg.norm(self.rotvec)) / cfg.max_pelvis_angular_speed
        )
        # (upper joints, s) → joint-like units: s moves the legs and the pelvis progress by this much
        self.scale = np.ones(_N_UPPER + 1)
        self.scale[_N_UPPER] = max(self.pelvis_range, float(np.abs(self.legs1 - self.legs0).max(initial=0.0)))
        # palm poses and traced palm lines already computed on this path (the lift detours share their
        # start, goal and some lines, and each waypoint list is timed up to twice)
        self.memo: dict[tuple, object] = {}

    def legs(self, s: NDArray | float) -> NDArray:
        s = np.asarray(s, dtype=float)[..., None]
        return self.legs0 + s * (self.legs1 - self.legs0)

    def pelvis(self, s: NDArray | float) -> NDArray:
        """(…, 4, 4) pelvis poses at progress s (clipped to [0, 1]); the rotation by Rodrigues' formula
        (scipy's Rotation costs ~100 µs a call, and this runs once per collision check)."""
        if np.ndim(s) == 0:
            return self._pelvis_at(min(max(float(s), 0.0), 1.0))
        s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
        flat = np.atleast_1d(s).ravel()
        T = np.broadcast_to(self._T0, (flat.size, 4, 4)).copy()
        if self.moves:
            theta = flat * self._angle
            sin, cos = np.sin(theta)[:, None, None], np.cos(theta)[:, None, None]
            R_rel = np.eye(3) + sin * self._K + (1.0 - cos) * self._K2
            T[:, :3, :3] = self._R0m @ R_rel
            T[:, :3, 3] = self.p0 + flat[:, None] * (self.p1 - self.p0)
        return T.reshape(s.shape + (4, 4))

    def _pelvis_at(self, s: float) -> NDArray:
        """One pelvis pose, s ∈ [0, 1] (the collision checks' hot path: no array broadcasting)."""
        T = self._T0.copy()
        if self.moves:
            theta = s * self._angle
            T[:3, :3] = self._R0m @ (self._I3 + np.sin(theta) * self._K + (1.0 - np.cos(theta)) * self._K2)
            T[:3, 3] = self.p0 + s * (self.p1 - self.p0)
        return T

    def body(self, q_upper: NDArray, s: float) -> NDArray:
        q = np.empty(29)
        q[_LEGS] = self.legs(s)
        q[_UPPER] = q_upper
        return q


class _Spline:
    """C¹ piecewise-cubic x(u), u ∈ [0, 1], through (K, 18) waypoints, knots spaced by segment length.
    ``smooth``: shape-preserving (PCHIP) tangents, so no coordinate overshoots its neighbouring waypoints; otherwise zero tangents at interior waypoints and chord tangents at the ends,
    which traces the polyline exactly. ``start_tangent`` replaces the tangent at u = 0 (a moving start)."""

    def __init__(self, xs: NDArray, scale: NDArray, smooth: bool, start_tangent: NDArray | None = None):
        self.knots = _knots(xs, scale)
        secant = np.diff(xs, axis=0) / np.diff(self.knots)[:, None]
        if len(xs) == 2:
            m = np.stack([secant[0], secant[0]])
        elif smooth:
            m = PchipInterpolator(self.knots, xs, axis=0).derivative()(self.knots)
        else:
            m = np.zeros_like(xs)
            m[0], m[-1] = secant[0], secant[-1]
        if start_tangent is not None:
            m[0] = start_tangent
        self.curve = CubicHermiteSpline(self.knots, xs, m, axis=0)
        self.d1 = self.curve.derivative()

    def speed_bound(self, scale: NDArray) -> float:
        """Largest |dx/du| over the path (scaled coordinates), from a fine grid over every piece."""
        f = np.linspace(0.0, 1.0, 17)
        u = np.concatenate([a + f * (b - a) for a, b in zip(self.knots[:-1], self.knots[1:])])
        return float(np.abs(self.d1(u) * scale).max())


def _knots(xs: NDArray, scale: NDArray) -> NDArray:
    """Knots in [0, 1] spaced by each segment's length (scaled coordinates)."""
    chord = np.linalg.norm(np.diff(xs, axis=0) * scale, axis=1)
    return np.concatenate([[0.0], np.cumsum(chord)]) / chord.sum()


def _start_tangent(xs: NDArray, scale: NDArray, smooth: bool) -> NDArray:
    """The tangent the spline uses at u = 0 when the start is at rest."""
    u = _knots(xs, scale)
    if len(xs) == 2 or not smooth:
        return (xs[1] - xs[0]) / u[1]
    return PchipInterpolator(u, xs, axis=0).derivative()(0.0)


class _PathTiming:
    """Time-scaling u(t) of a spline path by a forward–backward pass on a fine grid of u: the path speed u̇
    is capped by the velocity limit (|x'| u̇ ≤ v) and half the acceleration limit for the curvature term
    (|x''| u̇² ≤ a/2), and changes at most by the other half (|x'| |ü| ≤ a/2); piecewise-constant ü between
    grid points. Starts at u̇0 and ends at rest; slows down only where the path bends."""

    def __init__(self, spline: _Spline, scale: NDArray, cfg: PlannerConfig, u_dot0: float):
        inner = np.linspace(1e-9, 1.0 - 1e-9, 24)  # both sides of every knot (x'' jumps there)
        u = np.concatenate([a + inner * (b - a) for a, b in zip(spline.knots[:-1], spline.knots[1:])])
        self.u = np.concatenate([[0.0], u, [1.0]])
        x1 = np.abs(spline.d1(self.u) * scale).max(axis=1)
        x2 = np.abs(spline.curve.derivative(2)(self.u) * scale).max(axis=1)
        with np.errstate(divide="ignore"):
            self.w_cap = np.minimum((cfg.max_velocity / x1) ** 2, 0.5 * cfg.max_acceleration / x2)  # u̇² caps
            acc = 0.5 * cfg.max_acceleration / np.maximum(x1[:-1], x1[1:])
        self.acc = np.minimum(acc, 1e12)
        self.du = np.diff(self.u)
        self.w0 = u_dot0**2

    def _profile(self, cruise: float) -> tuple[NDArray, NDArray]:
        """u̇² at the grid points and the time at each, with u̇ also capped at ``cruise``."""
        cap = np.minimum(self.w_cap, cruise**2).tolist()
        reach = (2.0 * self.acc * self.du).tolist()
        w = [float(self.w0)] + [0.0] * len(reach)  # Python floats: the same doubles, a fraction of the cost
        for i, r in enumerate(reach):
            w[i + 1] = min(cap[i + 1], w[i] + r)
        w[-1] = 0.0
        for i in range(len(reach) - 1, -1, -1):
            w[i] = min(w[i], w[i + 1] + reach[i])
        w = np.array(w)
        v = np.sqrt(w)
        dt = 2.0 * self.du / np.maximum(v[:-1] + v[1:], 1e-12)
        return w, np.concatenate([[0.0], np.cumsum(dt)])

    def sample(self, floor: float, dt: float, stretch: float) -> tuple[NDArray, NDArray]:
        """(u, u̇) every dt; the profile is slowed (cruise cap, or uniformly from rest) to last ≥ floor, then
        stretched to a whole number of samples (and by ``stretch``)."""
        w, t = self._profile(np.inf)
        if t[-1] < floor and self.w0 > 0.0:  # moving start: keep u̇0, lower the cruise speed
            lo, hi = 0.0, float(np.sqrt(w.max()))
            for _ in range(12):
                mid = 0.5 * (lo + hi)
                w_mid, t_mid = self._profile(mid)
                lo, hi = (lo, mid) if t_mid[-1] < floor else (mid, hi)
            w, t = self._profile(hi)
        total = max(t[-1], floor) * stretch
        n = int(np.ceil(total / dt - 1e-9))
        k = n * dt / t[-1]  # uniform time stretch factor ≥ 1
        v = np.sqrt(w)
        acc = (w[1:] - w[:-1]) / (2.0 * self.du)
        ts = np.minimum(np.arange(n + 1) * dt / k, t[-1])
        i = np.clip(np.searchsorted(t, ts, side="right") - 1, 0, len(self.du) - 1)
        tau = ts - t[i]
        u = np.clip(self.u[i] + v[i] * tau + 0.5 * acc[i] * tau**2, 0.0, 1.0)
        u_dot = np.maximum(v[i] + acc[i] * tau, 0.0) / k
        u[-1], u_dot[-1] = 1.0, 0.0
        return u, u_dot


class ReferencePlanner:
    """Plans (q_t, dq_t, h_t, ee_t, pelvis_t) at 50 Hz from a start to an IK goal, collision-free."""

    def __init__(self, collision_world: CollisionWorld, config: PlannerConfig | None = None):
        self.world = collision_world
        self.config = config or PlannerConfig()
        self.kinematics = Kinematics(collision_world.robot)
        robot = collision_world.robot
        self.lower = robot.body_lower_limits
        self.upper = robot.body_upper_limits
        self.last_used_ompl = False  # whether the last successful plan needed the OMPL fallback
        self.last_strategy = ""  # "straight", "line", "lift" or "ompl": the path of the last successful plan
        self.last_smooth = False  # whether the last plan passed its interior waypoints without stopping

    # ------------------------------------------------------------------ public
    def plan(
        self,
        q_body_start: ArrayLike,
        T_heading_pelvis_start: ArrayLike,
        q_body_goal: ArrayLike,
        T_heading_pelvis_goal: ArrayLike,
        hand: Hand,
        dq_body_start: ArrayLike | None = None,
    ) -> ReferenceTrajectory:
        """A verified reference from the start state to rest at the goal (raises PlanningError).

        Afterwards ``last_strategy`` names the path used ("straight", "line", "lift" or "ompl") and
        ``last_smooth`` whether it was timed without stopping at interior waypoints."""
        q0, T0, q1, T1, dq0 = self._check_inputs(
            q_body_start, T_heading_pelvis_start, q_body_goal, T_heading_pelvis_goal, hand, dq_body_start
        )
        # a start inside some clearance (tracking error), or just touching, is planned from: those pairs may
        # keep the distance they have, along the path and at the goal; a start that penetrates deeper is refused
        cfg = self.config
        hits = self.world.contacts(q0, T0)
        if any(h.distance - cfg.start_slack <= -cfg.start_max_penetration for h in hits):
            raise PlanningError(f"start configuration in collision: {_describe(hits)}")
        with self.world.tolerating(hits, cfg.start_slack, cfg.start_max_penetration):
            goal_hits = self.world.contacts(q1, T1)
            if goal_hits:
                raise PlanningError(f"goal configuration in collision: {_describe(goal_hits)}")
            try:
                return self._plan_checked(q0, T0, q1, T1, hand, dq0)
            except PlanningError as exc:
                if not np.any(dq0) or "joint limits exceeded" not in str(exc):
                    raise
            # a start velocity towards a limit can make the jerk-limited profile overshoot it: start from rest
            return self._plan_checked(q0, T0, q1, T1, hand, np.zeros_like(dq0))

    def _plan_checked(
        self, q0: NDArray, T0: NDArray, q1: NDArray, T1: NDArray, hand: Hand, dq0: NDArray
    ) -> ReferenceTrajectory:
        cfg = self.config
        path = _WholeBodyPath(q0, T0, q1, T1, cfg)
        a, b = np.append(q0[_UPPER], 0.0), np.append(q1[_UPPER], 1.0)  # (upper joints, progress s)
        reasons = []
        candidates = [("straight", lambda: np.stack([a, b]))]
        if cfg.palm_line_steps:
            candidates.append(("line", lambda: self._palm_line_waypoints(path, a, b, hand)))
        candidates += [("lift", lambda d=d: self._lift_waypoints(path, a, b, hand, d)) for d in cfg.lift_detours]
        for strategy, make in candidates:
            waypoints = make()
            if strategy == "straight" and not self._coarse_free(path, waypoints[0], waypoints[-1]):
                reasons.append("straight: the straight segment collides")
                continue
            traj, reason = self._time_and_verify(path, waypoints, dq0, hand, polyline_checked=False)
            if traj is not None:
                return self._done(traj, strategy)
            reasons.append(f"{strategy}: {reason}")
        # OMPL fallback, retried while the budget lasts (a found path can still fail verification).
        attempt = 0
        self._ompl_checks = 0
        while self._ompl_checks < cfg.ompl_max_checks:
            waypoints = self._ompl_path(path, a, b, cfg.seed + attempt)
            attempt += 1
            if waypoints is None:
                reasons.append("RRTConnect found no collision-free path")
                break
            traj, reason = self._time_and_verify(path, waypoints, dq0, hand, polyline_checked=True)
            if traj is not None:
                return self._done(traj, "ompl")
            reasons.append(f"ompl: {reason}")
        raise PlanningError(
            f"no verified reference within the OMPL budget ({cfg.ompl_max_checks} collision checks): "
            f"{_summarise(reasons)}"
        )

    def _done(self, traj: tuple[ReferenceTrajectory, bool], strategy: str) -> ReferenceTrajectory:
        self.last_strategy = strategy
        self.last_used_ompl = strategy == "ompl"
        self.last_smooth = traj[1]
        return traj[0]

    # ------------------------------------------------------------------ inputs
    def _check_inputs(self, qs, Ts, qg, Tg, hand, dqs):
        cfg = self.config
        if not isinstance(hand, Hand):
            raise InvalidInputError(f"hand must be a hero.robot.g1.Hand, got {hand!r}")
        q0, q1 = np.asarray(qs, dtype=float), np.asarray(qg, dtype=float)
        T0, T1 = np.asarray(Ts, dtype=float), np.asarray(Tg, dtype=float)
        dq0 = np.zeros(29) if dqs is None else np.asarray(dqs, dtype=float)
        for name, v, shape in (
            ("q_body_start", q0, (29,)),
            ("q_body_goal", q1, (29,)),
            ("dq_body_start", dq0, (29,)),
            ("T_heading_pelvis_start", T0, (4, 4)),
            ("T_heading_pelvis_goal", T1, (4, 4)),
        ):
            if v.shape != shape or not np.all(np.isfinite(v)):
                raise InvalidInputError(f"{name} must be finite with shape {shape}, got {v.shape}")
        for name, T in (("T_heading_pelvis_start", T0), ("T_heading_pelvis_goal", T1)):
            R = T[:3, :3]
            if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or abs(np.linalg.det(R) - 1.0) > 1e-6:
                raise InvalidInputError(f"{name} must hold a rotation matrix")
        bad = np.flatnonzero((q1 < self.lower - _LIMIT_TOL) | (q1 > self.upper + _LIMIT_TOL))
        if bad.size:
            raise PlanningError(f"goal outside joint limits: {', '.join(g1.BODY_JOINTS[i] for i in bad)}")
        tol = cfg.start_limit_tolerance
        bad = np.flatnonzero((q0 < self.lower - tol) | (q0 > self.upper + tol))
        if bad.size:
            raise PlanningError(
                f"start outside joint limits by more than {tol} rad: {', '.join(g1.BODY_JOINTS[i] for i in bad)}"
            )
        q0 = np.clip(q0, self.lower, self.upper)
        dq0 = np.clip(dq0, -cfg.max_velocity, cfg.max_velocity)  # the reference never asks for more
        # a joint moving towards a limit it cannot stop before (at half the acceleration limit) starts slower
        brake = 0.5 * cfg.max_acceleration
        dq0 = np.clip(dq0, -np.sqrt(2.0 * brake * (q0 - self.lower)), np.sqrt(2.0 * brake * (self.upper - q0)))
        return q0, T0, np.clip(q1, self.lower, self.upper), T1, dq0

    # ------------------------------------------------------------------ path
    def _valid(self, path: _WholeBodyPath, x: NDArray) -> bool:
        """x = (17 upper joints, progress s)."""
        s = float(np.clip(x[_N_UPPER], 0.0, 1.0))
        return not self.world.in_collision(path.body(x[:_N_UPPER], s), path.pelvis(s))

    def _coarse_free(self, path: _WholeBodyPath, a: NDArray, b: NDArray, samples: int = 8) -> bool:
        """A cheap early rejection of a segment: a few evenly spaced configurations, middle first (where
        a reach across the table edge collides). Passing it proves nothing; the timed samples are verified."""
        order = sorted(range(1, samples), key=lambda k: abs(k - samples / 2))
        return all(self._valid(path, a + (b - a) * k / samples) for k in order)

    def _segment_free(self, path: _WholeBodyPath, a: NDArray, b: NDArray) -> bool:
        """Every configuration on a → b, at the joint resolution, from the far end back (a is known free)."""
        n = max(1, int(np.ceil(np.abs((b - a) * path.scale).max() / self.config.collision_check_resolution)))
        return all(self._valid(path, a + (b - a) * k / n) for k in range(n, 0, -1))

    def _polyline_free(self, path: _WholeBodyPath, waypoints: NDArray) -> bool:
        """Waypoints first (cheap early exit), then every segment."""
        if not all(self._valid(path, x) for x in waypoints[1:-1]):
            return False
        return all(self._segment_free(path, x, y) for x, y in zip(waypoints[:-1], waypoints[1:]))

    # ------------------------------------------------------------------ lift detour
    def _lift_waypoints(self, path: _WholeBodyPath, a: NDArray, b: NDArray, hand: Hand, d: LiftDetour) -> NDArray:
        """Palm up beside the body, over to above the goal, down onto it: (K, 18) waypoints a … b.

        The rising part traces a straight palm line from the start with the other coordinates moving to
        progress ``d.s_up`` (the idle arm to its goal pose, swung out); the lowering part is traced from
        the goal backwards to progress ``d.s_over``; the middle is one straight joint-space segment."""
        p_start, _ = self._palm(path, a, hand)
        p_goal, R_goal = self._palm(path, b, hand)
        z = max(p_goal[2], p_start[2], self._table_top_under(p_goal) + d.height)
        outward = np.sign(p_start[1]) * (max(abs(p_start[1]), abs(p_goal[1])) + d.lateral)
        idle = _ARM[hand.other]
        up = a + d.s_up * (b - a)
        up[idle] = b[idle]
        up[idle.start + _SHOULDER_ROLL] += self.config.idle_arm_abduction * (
            1.0 if hand is Hand.RIGHT else -1.0
        )  # outwards
        over = a + d.s_over * (b - a)
        over[idle] = b[idle]
        rising = self._trace(path, a, up, hand, np.array([p_start[0] - d.retreat, outward, z]), R_goal)
        lowering = self._trace(path, b, over, hand, np.array([p_goal[0], p_goal[1], z]), R_goal)
        return np.vstack([a[None], rising, lowering[::-1], b[None]])

    def _palm_line_waypoints(self, path: _WholeBodyPath, a: NDArray, b: NDArray, hand: Hand) -> NDArray:
        """The palm on the straight line from its start to its goal pose, every other coordinate linear:
        (palm_line_steps + 2, 18) waypoints a … b."""
        p_goal, R_goal = self._palm(path, b, hand)
        line = self._trace(path, a, b, hand, p_goal, R_goal, self.config.palm_line_steps)
        return np.vstack([a[None], line, b[None]])

    def _table_top_under(self, p: NDArray) -> float:
        """Highest obstacle top whose footprint holds the point's xy (within _TABLE_MARGIN); −inf if none."""
        tops = [
            c[2] + h[2]
            for c, h in self.world.obstacles
            if abs(p[0] - c[0]) <= h[0] + _TABLE_MARGIN and abs(p[1] - c[1]) <= h[1] + _TABLE_MARGIN
        ]
        return max(tops, default=-np.inf)

    def _palm(self, path: _WholeBodyPath, x: NDArray, hand: Hand) -> tuple[NDArray, NDArray]:
        """Palm position and rotation in the heading frame at x = (upper joints, s)."""
        key = ("palm", hand, x.tobytes())
        if key not in path.memo:
            s = float(np.clip(x[_N_UPPER], 0.0, 1.0))
            T = path.pelvis(s) @ self.kinematics.T_pelvis_palm(hand, path.body(x[:_N_UPPER], s))
            path.memo[key] = (T[:3, 3], T[:3, :3])
        return path.memo[key]  # type: ignore[return-value]

    def _trace(
        self,
        path: _WholeBodyPath,
        x_from: NDArray,
        x_to: NDArray,
        hand: Hand,
        p_end: NDArray,
        R_end: NDArray,
        steps: int | None = None,
    ) -> NDArray:
        """(steps, 18), by default lift_steps: the active arm moves the palm along the straight line to p_end
        (rotation slerped to R_end) by damped least squares, while every other coordinate goes linearly to
        x_to."""
        cfg = self.config
        steps = steps or cfg.lift_steps
        key = ("trace", hand, steps, x_from.tobytes(), x_to.tobytes(), p_end.tobytes(), R_end.tobytes())
        if key in path.memo:
            return path.memo[key]  # type: ignore[return-value]
        arm = _ARM[hand]
        lo, hi = self.lower[_UPPER][arm], self.upper[_UPPER][arm]
        p0, R0 = self._palm(path, x_from, hand)
        turn = rotvec_from_matrix(R0.T @ R_end)  # R0 → R_end about one axis, in R0's frame
        x = x_from.copy()
        out = np.empty((steps, len(x)))
        for k in range(1, steps + 1):
            f = k / steps
            q_arm = x[arm].copy()
            x = x_from + f * (x_to - x_from)
            x[arm] = q_arm
            target_p, target_R = p0 + f * (p_end - p0), R0 @ matrix_from_rotvec(f * turn)
            for _ in range(2 if k < steps else 4):
                x[arm] = np.clip(x[arm] + self._arm_step(path, x, hand, target_p, target_R), lo, hi)
            out[k - 1] = x
        path.memo[key] = out
        return out

    def _arm_step(self, path: _WholeBodyPath, x: NDArray, hand: Hand, p: NDArray, R: NDArray) -> NDArray:
        """One damped least-squares step of the active arm towards palm pose (p, R) in the heading frame."""
        w = self.config.lift_orientation_weight
        s = float(np.clip(x[_N_UPPER], 0.0, 1.0))
        q = path.body(x[:_N_UPPER], s)
        T_pelvis = path.pelvis(s)
        T = T_pelvis @ self.kinematics.T_pelvis_palm(hand, q)
        e = np.concatenate([p - T[:3, 3], w * rotvec_from_matrix(R @ T[:3, :3].T)])
        J = self.kinematics.palm_jacobian_body(hand, q)[:, _UPPER][:, _ARM[hand]]
        Rp = T_pelvis[:3, :3]
        J = np.vstack([Rp @ J[:3], w * (Rp @ J[3:])])
        step = np.linalg.solve(J.T @ J + 1e-2 * np.eye(7), J.T @ e)
        return step * min(1.0, 0.3 / max(float(np.abs(step).max()), 1e-12))  # ≤ 0.3 rad per step

    def _ompl_path(self, path: _WholeBodyPath, a: NDArray, b: NDArray, seed: int) -> NDArray | None:
        """RRTConnect in (17 upper joints × progress), then shortcutting; None when no exact path within what is
        left of the collision-check budget. OMPL's generator is reseeded first, so the same inputs give the same
        path."""
        cfg = self.config
        dim = _N_UPPER + 1
        # The progress axis is scaled like a joint moving the legs/pelvis the same amount.
        s_scale = max(float(path.scale[_N_UPPER]), 1e-2)
        ou.setLogLevel(ou.LOG_NONE)  # reseeding after first use logs an error, but works
        ou.RNG.setSeed(int(seed) + 1)  # OMPL rejects seed 0
        ou.setLogLevel(ou.LOG_ERROR)
        space = ob.RealVectorStateSpace(dim)
        bounds = ob.RealVectorBounds(dim)
        for i in range(_N_UPPER):
            bounds.setLow(i, float(self.lower[12 + i]))
            bounds.setHigh(i, float(self.upper[12 + i]))
        bounds.setLow(_N_UPPER, 0.0)
        bounds.setHigh(_N_UPPER, s_scale)
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)

        def to_x(state) -> NDArray:
            x = np.array([state[i] for i in range(dim)])
            x[_N_UPPER] /= s_scale
            return x

        def valid(state) -> bool:
            self._ompl_checks += 1
            return self._valid(path, to_x(state))

        ss.setStateValidityChecker(valid)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(cfg.collision_check_resolution / space.getMaximumExtent())
        start, goal = space.allocState(), space.allocState()
        for i in range(dim):
            scale = s_scale if i == _N_UPPER else 1.0
            start[i], goal[i] = float(a[i] * scale), float(b[i] * scale)
        ss.setStartAndGoalStates(start, goal)
        ss.setPlanner(og.RRTConnect(si))
        limit = self.config.ompl_max_checks
        solved = ss.solve(ob.PlannerTerminationCondition(lambda: self._ompl_checks >= limit))
        if not solved or not ss.haveExactSolutionPath():
            return None
        sol = ss.getSolutionPath()
        return self._shortcut(path, np.array([to_x(sol.getState(i)) for i in range(sol.getStateCount())]))

    def _shortcut(self, path: _WholeBodyPath, xs: NDArray) -> NDArray:
        """Greedy shortcutting: from each kept waypoint jump to the farthest later one it sees directly.
        (OMPL's own simplifier overruns its time budget by ~0.1 s on this problem.)"""
        keep = [0]
        i = 0
        while i < len(xs) - 1:
            j = len(xs) - 1
            while j > i + 1 and not self._segment_free(path, xs[i], xs[j]):
                j -= 1
            keep.append(j)
            i = j
        return xs[keep]

    # ------------------------------------------------------------------ time
    def _time_and_verify(
        self, path: _WholeBodyPath, waypoints: NDArray, dq0: NDArray, hand: Hand, polyline_checked: bool
    ) -> tuple[tuple[ReferenceTrajectory, bool] | None, str]:
        """The smooth timing through the waypoints, else the exact polyline (stopping at each waypoint),
        which is only tried once its segments are known to be free. The samples are verified either way,
        so a straight segment needs no separate check."""
        waypoints = _distinct(waypoints, path.scale)
        reason = ""
        for smooth in (True, False) if len(waypoints) > 2 else (True,):
            if not smooth and not (polyline_checked or self._polyline_free(path, waypoints)):
                return None, reason + "; the waypoint polyline collides"
            try:
                pos, vel = self._timed_samples(path, waypoints, dq0, hand, smooth)
            except PlanningError as exc:
                reason = str(exc)
                continue
            traj, reason = self._reference(path, pos, vel, hand)
            if traj is not None:
                return (traj, smooth), ""
        return None, reason

    def _timed_samples(
        self, path: _WholeBodyPath, xs: NDArray, dq0: NDArray, hand: Hand, smooth: bool
    ) -> tuple[NDArray, NDArray]:
        """(T, 18) positions and velocities every dt along the spline through xs, from the start velocity to
        rest, lasting at least the authors' duration floor."""
        cfg = self.config
        if len(xs) < 2:  # start == goal: hold for the floor
            n = int(np.ceil(cfg.duration_floor(0.0, 0.0) / cfg.dt - 1e-9)) + 1
            return np.repeat(xs[:1], n, axis=0), np.zeros((n, xs.shape[1]))
        u_dot0, tangent = self._start_rate(xs, dq0, path.scale, smooth)
        spline = _Spline(xs, path.scale, smooth, tangent)
        floor = cfg.duration_floor(self._palm_path_length(path, xs, hand), path.base_travel)
        if len(xs) == 2:  # a straight segment: one jerk-limited Ruckig profile along it, exact
            return self._straight_samples(spline, path.scale, u_dot0, floor)
        timing = _PathTiming(spline, path.scale, cfg, u_dot0)
        stretch = 1.0
        for _ in range(_STRETCH_TRIES):
            u, u_dot = timing.sample(floor, cfg.dt, stretch)
            pos = spline.curve(u)
            ratio = self._limit_ratio(pos * path.scale)
            if ratio <= 1.0:
                return pos, spline.d1(u) * u_dot[:, None]
            stretch *= ratio * 1.02
        raise PlanningError(f"the path could not be timed within the limits in {_STRETCH_TRIES} stretches")

    def _straight_samples(
        self, spline: _Spline, scale: NDArray, u_dot0: float, floor: float
    ) -> tuple[NDArray, NDArray]:
        """Ruckig along a straight segment: joint limits divided by the largest coordinate change."""
        cfg = self.config
        p1 = spline.speed_bound(scale)
        profile = self._ruckig(u_dot0, cfg.max_velocity / p1, cfg.max_acceleration / p1, cfg.max_jerk / p1, floor)
        n = int(round(profile.duration / cfg.dt))
        t = np.minimum(np.arange(n + 1) * cfg.dt, profile.duration)
        uv = np.array([profile.at_time(float(tk))[:2] for tk in t])[:, :, 0]
        u = np.clip(uv[:, 0], 0.0, 1.0)
        return spline.curve(u), spline.d1(u) * uv[:, 1:2]

    def _limit_ratio(self, x: NDArray) -> float:
        """How far sampled (scaled) coordinates exceed the velocity / acceleration limits: ≤ 1 when within;
        stretching the timing uniformly by this factor brings them to the limits."""
        cfg = self.config
        ratio = np.abs(np.diff(x, axis=0)).max(initial=0.0) / cfg.dt / cfg.max_velocity
        if len(x) > 2:
            acc = np.abs(np.diff(x, n=2, axis=0)).max() / cfg.dt**2 / cfg.max_acceleration
            ratio = max(ratio, np.sqrt(acc))
        return float(ratio)

    def _start_rate(self, xs: NDArray, dq0: NDArray, scale: NDArray, smooth: bool) -> tuple[float, NDArray | None]:
        """(u̇ at t = 0, the spline's start tangent or None): a moving start keeps its upper-body velocity by
        pointing the tangent along it, sized like the tangent a start at rest would get."""
        if not np.any(dq0[_UPPER] != 0.0):
            return 0.0, None
        rest = _start_tangent(xs, scale, smooth)
        u_dot0 = float(np.linalg.norm(dq0[_UPPER]) / max(np.linalg.norm(rest[:_N_UPPER]), 1e-9))
        tangent = rest.copy()
        tangent[:_N_UPPER] = dq0[_UPPER] / u_dot0
        return u_dot0, tangent

    def _ruckig(self, u_dot0: float, v: float, a: float, j: float, min_duration: float) -> ruckig.Trajectory:
        """Scalar profile u: 0 → 1 from velocity u_dot0 to rest, duration a multiple of dt, ≥ min_duration."""
        inp = ruckig.InputParameter(1)
        inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [u_dot0], [0.0]
        inp.target_position, inp.target_velocity, inp.target_acceleration = [1.0], [0.0], [0.0]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [max(v, u_dot0)], [a], [j]
        inp.duration_discretization = ruckig.DurationDiscretization.Discrete  # durations are k·dt
        inp.minimum_duration = min_duration
        traj = ruckig.Trajectory(1)
        try:
            result = ruckig.Ruckig(1, self.config.dt).calculate(inp, traj)
        except RuntimeError as exc:
            raise PlanningError(f"time parameterisation failed: {exc}") from exc
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise PlanningError(f"time parameterisation failed: {result}")
        return traj

    def _reference(
        self, path: _WholeBodyPath, pos: NDArray, vel: NDArray, hand: Hand
    ) -> tuple[ReferenceTrajectory | None, str]:
        """Whole-body samples from (upper, s) samples, verified; None and why when they fail."""
        s = np.clip(pos[:, _N_UPPER], 0.0, 1.0)
        q = np.empty((len(pos), 29))
        dq = np.empty((len(pos), 29))
        q[:, _UPPER], dq[:, _UPPER] = pos[:, :_N_UPPER], vel[:, :_N_UPPER]
        q[:, _LEGS] = path.legs(s)
        dq[:, _LEGS] = vel[:, _N_UPPER:] * (path.legs1 - path.legs0)
        T_pelvis = path.pelvis(s)
        # a start at a joint limit (clipped in from the measured state) may overshoot it by a rounding
        # amount while braking; such samples are put back on the limit, larger overshoots still fail
        over = np.maximum(q - self.upper, self.lower - q).max()
        if 0.0 < over <= _LIMIT_SNAP:
            q = np.clip(q, self.lower, self.upper)
        palms = {h: np.empty((len(q), 4, 4)) for h in Hand}
        reason = self._verify(q, T_pelvis, palms)
        if reason:
            return None, reason
        return (
            ReferenceTrajectory(
                dt=self.config.dt,
                q_body=q,
                dq_body=dq,
                base_height=T_pelvis[:, 2, 3].copy(),
                T_pelvis_palm=palms,
                T_heading_pelvis=T_pelvis,
                hand=hand,
            ),
            "",
        )

    def _palm_path_length(self, path: _WholeBodyPath, xs: NDArray, hand: Hand) -> float:
        """Length (m) of the active palm's polyline through the waypoints, in the heading frame."""
        pts = np.array([self._palm(path, x, hand)[0] for x in xs])
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())

    # ------------------------------------------------------------------ verification
    def _verify(self, q: NDArray, T_pelvis: NDArray, palms: dict[Hand, NDArray]) -> str:
        """'' when the sampled reference is acceptable, else why not. Fills ``palms`` (ee_t per hand, in
        the pelvis frame) for every sample."""
        cfg = self.config
        bad = np.flatnonzero(((q < self.lower - _LIMIT_TOL) | (q > self.upper + _LIMIT_TOL)).any(axis=0))
        if bad.size:
            return f"joint limits exceeded: {', '.join(g1.BODY_JOINTS[i] for i in bad)}"
        if len(q) > 1:
            v = np.abs(np.diff(q, axis=0)) / cfg.dt
            if v.max() > cfg.max_velocity * (1 + 1e-6) + 1e-9:
                return f"velocity limit exceeded: {v.max():.3f} > {cfg.max_velocity} rad/s"
        if len(q) > 2:
            a = np.abs(np.diff(q, n=2, axis=0)) / cfg.dt**2
            if a.max() > cfg.max_acceleration * (1 + 1e-6) + 1e-6:
                return f"acceleration limit exceeded: {a.max():.3f} > {cfg.max_acceleration} rad/s²"
        steps = np.ceil(np.abs(np.diff(q, axis=0)).max(axis=1, initial=0.0) / cfg.collision_check_resolution)
        for k in np.flatnonzero(steps > 1.0) + 1:
            n = int(steps[k - 1])
            for j in range(1, n):  # in-between configurations when a step is coarser than the resolution
                f = j / n
                T = T_pelvis[k - 1] if f < 0.5 else T_pelvis[k]
                if self.world.in_collision(q[k - 1] + f * (q[k] - q[k - 1]), T):
                    return f"collision between samples {k - 1} and {k}"
        # samples at the joint resolution (consecutive checked samples at most one resolution apart, the
        # same guarantee as checking every sample), in a scattered (golden-ratio) order so that a colliding
        # path is usually rejected early
        checked = _resolution_subset(q, cfg.collision_check_resolution)
        for k in checked[np.argsort((np.arange(len(checked)) * 0.6180339887) % 1.0)]:
            if self.world.in_collision(q[k], T_pelvis[k]):
                hits = self.world.contacts(q[k], T_pelvis[k])
                return f"sample {k} (t = {k * cfg.dt:.2f} s) in collision: {_describe(hits)}"
        for h in Hand:
            palms[h][:] = self.kinematics.T_pelvis_palm_batch(h, q)
        return ""


def _resolution_subset(q: NDArray, resolution: float) -> NDArray:
    """Indices of samples to check so that consecutive ones differ by at most ``resolution`` in every
    joint (first and last always included); consecutive samples are themselves within the resolution."""
    keep = [0]
    for k in range(1, len(q)):
        if np.abs(q[k] - q[keep[-1]]).max() > resolution:
            if keep[-1] != k - 1:
                keep.append(k - 1)
            if np.abs(q[k] - q[keep[-1]]).max() > resolution:
                keep.append(k)
    if keep[-1] != len(q) - 1:
        keep.append(len(q) - 1)
    return np.asarray(keep)


def _distinct(xs: NDArray, scale: NDArray, tol: float = 1e-9) -> NDArray:
    """Waypoints without repeats (a spline needs distinct knots); the last one is always kept."""
    keep = [xs[0]]
    for x in xs[1:]:
        if np.abs((x - keep[-1]) * scale).max() > tol:
            keep.append(x)
    keep[-1] = xs[-1]  # the goal itself, or a point within tol of it
    return np.array(keep)


def _summarise(reasons: list[str]) -> str:
    """The reasons in first-seen order, each once, with a count where it repeated (OMPL retries)."""
    counts: dict[str, int] = {}
    for r in reasons:
        counts[r] = counts.get(r, 0) + 1
    return "; ".join(r if n == 1 else f"{r} (× {n})" for r, n in counts.items())


def _describe(hits) -> str:
    return "; ".join(
        f"{h.geom1} – {h.geom2} at {h.distance * 100:.1f} cm (needs {h.clearance * 100:.1f} cm)" for h in hits[:3]
    )
