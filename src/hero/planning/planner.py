"""Collision-free upper-body reference q_t and matching palm reference ee_t at 50 Hz (paper §3).

The paper plans with cuRobo on the GPU; on the CPU we plan the path with OMPL and time it with Ruckig:

1. Path. The 17 upper-body joints plus one progress coordinate s ∈ [0, 1] that carries the legs and the
   pelvis from start to goal (legs linear in s, pelvis translation linear, rotation slerp). The straight
   segment is tried first; if any configuration on it collides, RRTConnect searches the 18-D box of joint
   limits × progress, and the path is shortcut.
2. Time. Ruckig moves every joint (and a scaled pelvis-progress coordinate) segment by segment, rest to rest
   at each interior waypoint, under velocity, acceleration and jerk limits, from the measured joint velocity
   to rest at the goal; segments are stretched so that the whole reach lasts at least the reference
   implementation's T_reach (facts §5). Each segment's duration is a multiple of dt, so samples land on it.
3. Verification. The sampled reference is rejected (PlanningError) unless every sample is collision-free,
   within joint limits and within the velocity/acceleration limits by finite differences.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import ruckig
from numpy.typing import ArrayLike, NDArray
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou
from scipy.spatial.transform import Rotation

from hero.errors import InvalidInputError, PlanningError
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


@dataclass(frozen=True)
class PlannerConfig:
    """Limits and budgets of the reference planner (SI units)."""

    dt: float = 0.02  # paper §3: references at 50 Hz
    # Planning limits, well under facts §5's re-time thresholds (6 rad/s, 60 rad/s²) and the motors'
    # velocity limits (facts §1, ≥ 20 rad/s).
    max_velocity: float = 1.5  # rad/s
    max_acceleration: float = 6.0  # rad/s²
    max_jerk: float = 30.0  # rad/s³
    max_pelvis_speed: float = 0.3  # m/s, pelvis translation in the heading frame
    max_pelvis_angular_speed: float = 1.0  # rad/s
    # Duration floor, facts §5 (IK generator): T_reach = clip(0.8 + 1.6·path + 0.35·base_travel, 1.5, 6.0)·scale,
    # path = palm path length (m) of the active hand, base_travel = pelvis translation (m).
    duration_base: float = 0.8
    duration_per_palm_metre: float = 1.6
    duration_per_base_metre: float = 0.35
    duration_floor_min: float = 1.5
    duration_floor_max: float = 6.0
    time_scale: float = 1.0
    collision_check_resolution: float = 0.05  # rad: largest joint step between two checked configurations
    ompl_time_budget: float = 1.0  # s for RRTConnect, all attempts together
    start_limit_tolerance: float = 0.05  # rad a start joint may lie outside its limits (it is clipped in)

    def __post_init__(self) -> None:
        def check(name: str, lo: float, hi: float) -> None:
            v = getattr(self, name)
            if not (np.isfinite(v) and lo <= v <= hi):
                raise InvalidInputError(f"PlannerConfig.{name} must lie in [{lo}, {hi}], got {v}")

        check("dt", 1e-3, 0.1)
        check("max_velocity", 0.05, 6.0)  # facts §5: re-time above 6 rad/s
        check("max_acceleration", 0.1, 60.0)  # facts §5: re-time above 60 rad/s²
        check("max_jerk", 0.5, 1e4)
        check("max_pelvis_speed", 0.01, 2.0)
        check("max_pelvis_angular_speed", 0.01, 6.0)
        check("duration_base", 0.0, 10.0)
        check("duration_per_palm_metre", 0.0, 20.0)
        check("duration_per_base_metre", 0.0, 20.0)
        check("duration_floor_min", 0.0, 30.0)
        check("duration_floor_max", self.duration_floor_min, 60.0)
        check("time_scale", 0.1, 10.0)
        check("collision_check_resolution", 1e-3, 0.5)
        check("ompl_time_budget", 0.01, 60.0)
        check("start_limit_tolerance", 0.0, 0.5)

    def duration_floor(self, palm_path: float, base_travel: float) -> float:
        """facts §5: T_reach = clip(0.8 + 1.6·path + 0.35·base_travel, 1.5, 6.0)·time_scale."""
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
        # Pelvis progress as a joint-like coordinate λ ∈ [0, pelvis_range]: moving λ at the joint velocity
        # limit moves the pelvis at its own speed limits.
        self.pelvis_range = cfg.max_velocity * max(
            self.base_travel / cfg.max_pelvis_speed, float(np.linalg.norm(self.rotvec)) / cfg.max_pelvis_angular_speed
        )

    def legs(self, s: NDArray | float) -> NDArray:
        s = np.asarray(s, dtype=float)[..., None]
        return self.legs0 + s * (self.legs1 - self.legs0)

    def pelvis(self, s: NDArray | float) -> NDArray:
        """(…, 4, 4) pelvis poses at progress s (clipped to [0, 1])."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
        flat = np.atleast_1d(s).ravel()
        T = np.broadcast_to(self._T0, (flat.size, 4, 4)).copy()
        if self.moves:
            T[:, :3, :3] = (self.R0 * Rotation.from_rotvec(flat[:, None] * self.rotvec)).as_matrix()
            T[:, :3, 3] = self.p0 + flat[:, None] * (self.p1 - self.p0)
        return T.reshape(s.shape + (4, 4))

    def body(self, q_upper: NDArray, s: float) -> NDArray:
        q = np.empty(29)
        q[_LEGS] = self.legs(s)
        q[_UPPER] = q_upper
        return q


class _Segment:
    """A timed piece of the reference: either a Ruckig trajectory of every coordinate (``a``/``b`` None),
    or a scalar Ruckig profile σ(t) ∈ [0, 1] along the straight segment a → b (``traj`` None: at rest)."""

    def __init__(self, traj: ruckig.Trajectory | None, a: NDArray | None, b: NDArray | None, duration: float = 0.0):
        self.traj, self.a, self.b = traj, a, b
        self.duration = float(traj.duration) if traj is not None else duration

    def at(self, t: float) -> tuple[NDArray, NDArray]:
        if self.a is None:
            p, v, _ = self.traj.at_time(t)
            return np.asarray(p), np.asarray(v)
        if self.traj is None:
            return self.a.copy(), np.zeros_like(self.a)
        p, v, _ = self.traj.at_time(t)
        return self.a + p[0] * (self.b - self.a), v[0] * (self.b - self.a)


class ReferencePlanner:
    """Plans (q_t, dq_t, h_t, ee_t, pelvis_t) at 50 Hz from a start to an IK goal, collision-free."""

    def __init__(self, collision_world: CollisionWorld, config: PlannerConfig | None = None):
        self.world = collision_world
        self.config = config or PlannerConfig()
        self.kinematics = Kinematics(collision_world.robot)
        robot = collision_world.robot
        self.lower = robot.body_lower_limits
        self.upper = robot.body_upper_limits
        self._dofs = 29 + 1  # body joints + pelvis progress
        self.last_used_ompl = False  # whether the last successful plan needed the OMPL fallback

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
        """A verified reference from the start state to rest at the goal (raises PlanningError)."""
        cfg = self.config
        q0, T0, q1, T1, dq0 = self._check_inputs(
            q_body_start, T_heading_pelvis_start, q_body_goal, T_heading_pelvis_goal, hand, dq_body_start
        )
        for name, q, T in (("start", q0, T0), ("goal", q1, T1)):
            hits = self.world.contacts(q, T)
            if hits:
                raise PlanningError(f"{name} configuration in collision: {_describe(hits)}")
        path = _WholeBodyPath(q0, T0, q1, T1, cfg)
        t_start = time.perf_counter()

        reason = ""
        a, b = np.append(q0[_UPPER], 0.0), np.append(q1[_UPPER], 1.0)  # (upper joints, progress s)
        if self._segment_free(path, a, b):
            traj, reason = self._time_and_verify(path, np.stack([a, b]), q0, dq0, hand)
            if traj is not None:
                self.last_used_ompl = False
                return traj
        # OMPL fallback, retried while the budget lasts (a found path can still fail verification).
        while time.perf_counter() - t_start < cfg.ompl_time_budget:
            remaining = cfg.ompl_time_budget - (time.perf_counter() - t_start)
            waypoints = self._ompl_path(path, a, b, remaining)
            if waypoints is None:
                reason = "RRTConnect found no collision-free path" + (f" (earlier: {reason})" if reason else "")
                break
            traj, reason = self._time_and_verify(path, waypoints, q0, dq0, hand)
            if traj is not None:
                self.last_used_ompl = True
                return traj
        raise PlanningError(
            f"no verified reference within the OMPL time budget ({cfg.ompl_time_budget:.2f} s): {reason}"
        )

    # ------------------------------------------------------------------ inputs
    def _check_inputs(self, qs, Ts, qg, Tg, hand, dqs):
        cfg = self.config
        if not isinstance(hand, Hand):
            raise InvalidInputError(f"hand must be a hero.robot.g1.Hand, got {hand!r}")
        q0, q1 = np.asarray(qs, dtype=float), np.asarray(qg, dtype=float)
        T0, T1 = np.asarray(Ts, dtype=float), np.asarray(Tg, dtype=float)
        dq0 = np.zeros(29) if dqs is None else np.asarray(dqs, dtype=float)
        for name, v, shape in (("q_body_start", q0, (29,)), ("q_body_goal", q1, (29,)), ("dq_body_start", dq0, (29,)),
                               ("T_heading_pelvis_start", T0, (4, 4)), ("T_heading_pelvis_goal", T1, (4, 4))):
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
        return q0, T0, np.clip(q1, self.lower, self.upper), T1, dq0

    # ------------------------------------------------------------------ path
    def _valid(self, path: _WholeBodyPath, x: NDArray) -> bool:
        """x = (17 upper joints, progress s)."""
        s = float(np.clip(x[_N_UPPER], 0.0, 1.0))
        return not self.world.in_collision(path.body(x[:_N_UPPER], s), path.pelvis(s))

    def _segment_free(self, path: _WholeBodyPath, a: NDArray, b: NDArray) -> bool:
        step = np.abs(b - a)
        step[_N_UPPER] *= max(path.pelvis_range, float(np.abs(path.legs1 - path.legs0).max(initial=0.0)))
        n = max(1, int(np.ceil(step.max() / self.config.collision_check_resolution)))
        return all(self._valid(path, a + (b - a) * k / n) for k in range(1, n + 1))

    def _ompl_path(self, path: _WholeBodyPath, a: NDArray, b: NDArray, budget: float) -> NDArray | None:
        """RRTConnect in (17 upper joints × progress), then shortcutting; None when no exact path in time."""
        cfg = self.config
        dim = _N_UPPER + 1
        # The progress axis is scaled like a joint moving the legs/pelvis the same amount.
        s_scale = max(path.pelvis_range, float(np.abs(path.legs1 - path.legs0).max(initial=0.0)), 1e-2)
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

        ss.setStateValidityChecker(lambda state: self._valid(path, to_x(state)))
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(cfg.collision_check_resolution / space.getMaximumExtent())
        start, goal = space.allocState(), space.allocState()
        for i in range(dim):
            scale = s_scale if i == _N_UPPER else 1.0
            start[i], goal[i] = float(a[i] * scale), float(b[i] * scale)
        ss.setStartAndGoalStates(start, goal)
        ss.setPlanner(og.RRTConnect(si))
        solved = ss.solve(budget)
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
        self, path: _WholeBodyPath, waypoints: NDArray, q0: NDArray, dq0: NDArray, hand: Hand
    ) -> tuple[ReferenceTrajectory | None, str]:
        try:
            segments = self._time_parameterise(path, waypoints, q0, dq0, hand)
        except PlanningError as exc:
            return None, str(exc)
        pos, vel = self._sample(segments)
        q = pos[:, :29]
        # λ = s·pelvis_range; a pelvis that does not move (range 0) is the same pose at every s.
        s = pos[:, 29] / path.pelvis_range if path.pelvis_range > 0 else np.zeros(len(q))
        T_pelvis = path.pelvis(s)
        reason = self._verify(q, T_pelvis)
        if reason:
            return None, reason
        palms = {h: np.empty((len(q), 4, 4)) for h in Hand}
        for k in range(len(q)):
            for h in Hand:
                palms[h][k] = self.kinematics.T_pelvis_palm(h, q[k])
        return (
            ReferenceTrajectory(
                dt=self.config.dt, q_body=q, dq_body=vel[:, :29], base_height=T_pelvis[:, 2, 3].copy(),
                T_pelvis_palm=palms, T_heading_pelvis=T_pelvis, hand=hand,
            ),
            "",
        )

    def _whole_waypoints(self, path: _WholeBodyPath, waypoints: NDArray) -> NDArray:
        """(K, 30): body joints and pelvis progress λ at each (upper, s) waypoint."""
        out = np.empty((len(waypoints), self._dofs))
        out[:, _UPPER] = waypoints[:, :_N_UPPER]
        out[:, _LEGS] = path.legs(waypoints[:, _N_UPPER])
        out[:, 29] = waypoints[:, _N_UPPER] * path.pelvis_range
        return out

    def _time_parameterise(
        self, path: _WholeBodyPath, waypoints: NDArray, q0: NDArray, dq0: NDArray, hand: Hand
    ) -> list[_Segment]:
        cfg = self.config
        targets = self._whole_waypoints(path, waypoints)
        targets[0, :29] = q0
        palm_path = self._palm_path_length(path, targets, hand)
        floor = cfg.duration_floor(palm_path, path.base_travel)
        minimal = self._segments(targets, dq0, None)
        total = sum(seg.duration for seg in minimal)
        if total >= floor:
            return minimal
        if total == 0.0:  # start == goal: hold for the floor
            return self._segments(targets, dq0, [floor / len(minimal)] * len(minimal))
        return self._segments(targets, dq0, [seg.duration * floor / total for seg in minimal])

    def _segments(self, targets: NDArray, dq0: NDArray, min_durations: list[float] | None) -> list[_Segment]:
        """One Ruckig trajectory per waypoint pair. Rest-to-rest segments are timed as a scalar σ ∈ [0, 1]
        along the straight segment (so every coordinate shares one time scaling); a segment starting in
        motion is timed joint by joint (time-synchronised)."""
        cfg = self.config
        out: list[_Segment] = []
        for k in range(1, len(targets)):
            a, b = targets[k - 1], targets[k]
            v0 = np.zeros(self._dofs)
            if k == 1:
                v0[:29] = dq0
            min_duration = None if min_durations is None else float(min_durations[k - 1])
            if np.any(v0 != 0.0):
                traj = self._ruckig(a, b, v0, np.full(self._dofs, cfg.max_velocity),
                                    np.full(self._dofs, cfg.max_acceleration), np.full(self._dofs, cfg.max_jerk),
                                    min_duration, k)
                out.append(_Segment(traj, None, None))
                continue
            span = float(np.abs(b - a).max())
            if span == 0.0:
                n = 0 if min_duration is None else int(np.ceil(min_duration / cfg.dt - 1e-9))
                out.append(_Segment(None, a, b, n * cfg.dt))
                continue
            # σ limits: the coordinate with the largest change reaches the joint limits first.
            traj = self._ruckig(np.zeros(1), np.ones(1), np.zeros(1), np.array([cfg.max_velocity / span]),
                                np.array([cfg.max_acceleration / span]), np.array([cfg.max_jerk / span]),
                                min_duration, k)
            out.append(_Segment(traj, a, b))
        return out

    def _ruckig(self, a, b, v0, vmax, amax, jmax, min_duration: float | None, k: int) -> ruckig.Trajectory:
        n = len(a)
        inp = ruckig.InputParameter(n)
        inp.current_position = a.tolist()
        inp.current_velocity = v0.tolist()
        inp.current_acceleration = [0.0] * n
        inp.target_position = b.tolist()
        inp.target_velocity = [0.0] * n
        inp.target_acceleration = [0.0] * n
        inp.max_velocity = vmax.tolist()
        inp.max_acceleration = amax.tolist()
        inp.max_jerk = jmax.tolist()
        inp.duration_discretization = ruckig.DurationDiscretization.Discrete  # durations are k·dt
        if min_duration is not None:
            inp.minimum_duration = min_duration
        traj = ruckig.Trajectory(n)
        try:
            result = ruckig.Ruckig(n, self.config.dt).calculate(inp, traj)
        except RuntimeError as exc:
            raise PlanningError(f"time parameterisation failed on segment {k}: {exc}") from exc
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise PlanningError(f"time parameterisation failed on segment {k}: {result}")
        return traj

    def _palm_path_length(self, path: _WholeBodyPath, targets: NDArray, hand: Hand) -> float:
        """Length (m) of the active palm's polyline through the waypoints, in the heading frame."""
        s = targets[:, 29] / path.pelvis_range if path.pelvis_range > 0 else np.linspace(0, 1, len(targets))
        T_pel = path.pelvis(s)
        pts = np.array([(T_pel[k] @ self.kinematics.T_pelvis_palm(hand, targets[k, :29]))[:3, 3] for k in range(len(targets))])
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())

    def _sample(self, segments: list[_Segment]) -> tuple[NDArray, NDArray]:
        """Positions and velocities every dt over the concatenated segments (each a multiple of dt)."""
        dt = self.config.dt
        pos, vel = [], []
        for k, seg in enumerate(segments):
            n = int(round(seg.duration / dt))
            for i in range(0 if k == 0 else 1, n + 1):
                p, v = seg.at(min(i * dt, seg.duration))
                pos.append(p)
                vel.append(v)
        return np.array(pos), np.array(vel)

    # ------------------------------------------------------------------ verification
    def _verify(self, q: NDArray, T_pelvis: NDArray) -> str:
        """'' when the sampled reference is acceptable, else why not."""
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
        for k in range(len(q)):
            if k > 0:
                n = int(np.ceil(np.abs(q[k] - q[k - 1]).max() / cfg.collision_check_resolution))
                for j in range(1, n):  # in-between configurations when a step is coarser than the resolution
                    f = j / n
                    T = T_pelvis[k - 1] if f < 0.5 else T_pelvis[k]
                    if self.world.in_collision(q[k - 1] + f * (q[k] - q[k - 1]), T):
                        return f"collision between samples {k - 1} and {k}"
            if self.world.in_collision(q[k], T_pelvis[k]):
                hits = self.world.contacts(q[k], T_pelvis[k])
                return f"sample {k} (t = {k * cfg.dt:.2f} s) in collision: {_describe(hits)}"
        return ""


def _describe(hits) -> str:
    return "; ".join(f"{h.geom1} – {h.geom2} at {h.distance * 100:.1f} cm (needs {h.clearance * 100:.0f} cm)" for h in hits[:3])
