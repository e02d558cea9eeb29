"""The HERO loop (paper §3.3): plan → track at 50 Hz → replan every k steps toward the odometry-corrected
goal → goal adjustment on translation → grasp trigger when the palm is within δ of the grasp."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from hero.control.tracker import History, Tracker, TrackerInput
from hero.errors import HeroError, InvalidInputError
from hero.estimation.ee import EndEffectorEstimator
from hero.estimation.odometry import BaseOdometry
from hero.geometry import compose, inverse_compose
from hero.kinematics.ik import BaseTarget, IkSolution, ReachIK
from hero.planning.planner import ReferencePlanner
from hero.planning.trajectory import ReferencePoint, ReferenceTrajectory
from hero.robot.g1 import Hand
from hero.robot.interface import JointCommand, Proprioception, RobotInterface


@dataclass(frozen=True)
class LoopConfig:
    replan: bool = True
    replan_every_steps: int = 300  # paper §3.3: k = 300 control steps (6 s)
    goal_adjust: bool = True
    goal_adjust_gain: float = 0.6  # paper §3.3: β = 0.6
    goal_adjust_radius: float = 0.15  # paper §3.3: active only when |e| ≤ 15 cm
    goal_adjust_max_step: float = (
        0.005  # paper §3.3: clipped to 5 mm per step (the authors' sim2sim/bench/replan.py: 1 cm)
    )
    goal_adjust_stop: float = 0.015  # paper §3.3: stopped once |e| < 1.5 cm
    grasp_threshold: float = 0.015  # appendix "Grasping Threshold": δ = 1.5 cm
    # Goal adjustment corrects a steady-state offset, so it waits until the reference has ended and the
    # palm has had this many control steps to settle (the transient right after a reach is not an offset).
    goal_adjust_settle_steps: int = 25
    waist: bool = True
    # Ours, beyond the paper: once the reference has ended, ee_t for the active hand is the commanded goal seen
    # from the current odometry estimate (T_heading_pelvis⁻¹ · g), so a pelvis that settled away from where the
    # plan put it is corrected at once instead of at the next replan. Off: the paper's ΔE against the plan.
    hold_goal_after_reach: bool = True
    # Ours, beyond the paper: a due replan is skipped while the reference has ended and the estimated palm is
    # within this distance (m) of the goal — δ, the grasp threshold. A replan from a settled palm restarts a
    # reference that moves it by a centimetre or more before the hold brings it back (docs/decisions.md, "quiet
    # replanning"). None: replan every k steps whatever the error (§3.3).
    replan_only_beyond: float | None = 0.015

    def __post_init__(self) -> None:
        if self.goal_adjust_settle_steps < 0:
            raise InvalidInputError(f"goal-adjust settle steps must be ≥ 0, got {self.goal_adjust_settle_steps}")
        if self.replan_every_steps < 1:
            raise InvalidInputError(f"replan interval must be ≥ 1 control step, got {self.replan_every_steps}")
        if not 0.0 < self.goal_adjust_gain <= 1.0:
            raise InvalidInputError(f"goal-adjust gain β must lie in (0, 1], got {self.goal_adjust_gain}")
        if self.replan_only_beyond is not None and not (
            np.isfinite(self.replan_only_beyond) and self.replan_only_beyond > 0
        ):
            raise InvalidInputError(
                f"replan_only_beyond must be a positive distance in metres or None, got {self.replan_only_beyond}"
            )
        for name in ("goal_adjust_radius", "goal_adjust_max_step", "goal_adjust_stop", "grasp_threshold"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise InvalidInputError(f"{name} must be a positive distance in metres, got {v}")


@dataclass
class LoopStep:
    """What one control step did, for logs and plots."""

    time: float
    ref: ReferencePoint
    command: JointCommand
    obs: Proprioception
    T_heading_pelvis_est: np.ndarray
    T_heading_palm_est: np.ndarray
    goal_error_est: float  # |f_EE ⊕ odometry − T_EE| translation (m), estimated
    replanned: bool = False
    goal_adjusted: bool = False
    grasp_triggered: bool = False


@dataclass(frozen=True)
class GoalUpdate:
    """A goal source's new goal for the current reach (the object moved). The loop plans toward it at once, with
    ``planner`` when given (a collision world that has the object where it is now), and adopts the goal, that
    planner and the new reference only when the plan succeeds; then it calls ``on_adopted``. A goal it cannot plan
    to is dropped: the current goal and reference stay, so the palm is never pulled toward a pose without a
    verified path."""

    T_heading_goal: np.ndarray
    planner: ReferencePlanner | None = None
    on_adopted: Callable[[], None] | None = None


@dataclass
class LoopEvents:
    replans: list[float] = field(default_factory=list)
    failed_replans: list[tuple[float, str]] = field(default_factory=list)
    goal_adjustments: list[tuple[float, float]] = field(default_factory=list)  # (time, step size m)
    retargets: list[float] = field(default_factory=list)  # times a new goal from the goal source was adopted
    grasp_trigger: float | None = None


class HeroLoop:
    """Closed-loop end-effector control of one hand toward a goal fixed in the heading frame."""

    def __init__(
        self,
        robot: RobotInterface,
        tracker: Tracker,
        ee_estimator: EndEffectorEstimator,
        odometry: BaseOdometry,
        ik: ReachIK,
        planner: ReferencePlanner,
        config: LoopConfig | None = None,
        on_grasp_trigger: Callable[[HeroLoop], None] | None = None,
        goal_source: Callable[[Proprioception], GoalUpdate | None] | None = None,
    ):
        self.robot = robot
        self.tracker = tracker
        self.ee = ee_estimator
        self.odometry = odometry
        self.ik = ik
        self.planner = planner
        self.cfg = config or LoopConfig()
        self.on_grasp_trigger = on_grasp_trigger
        # asked for a fresh goal whenever a replan is due (visual replanning: perception runs again and the goal
        # follows an object that moved); None from it keeps the goal
        self.goal_source = goal_source
        self.events = LoopEvents()
        self.trajectory: ReferenceTrajectory | None = None
        self.base: BaseTarget | None = None
        self.hand_closure = {Hand.LEFT: 0.0, Hand.RIGHT: 0.0}
        self.last_step: LoopStep | None = None  # what the latest step() did (viewers, per-step callbacks)

    # ------------------------------------------------------------------ setup
    def start(self, T_heading_goal: np.ndarray, hand: Hand, base: BaseTarget | None = None) -> IkSolution:
        """Solve IK for the goal from the current state, plan the first reference, reset the tracker. ``base``: the
        base posture every IK solve of this goal is pulled towards (None: the IK chooses it).

        Raises UnreachableTargetError (with the IK residual) or PlanningError before any motion.
        """
        T_heading_goal = np.asarray(T_heading_goal, dtype=float)
        if T_heading_goal.shape != (4, 4) or not np.all(np.isfinite(T_heading_goal)):
            raise InvalidInputError("the goal must be a finite 4×4 pose")
        self.hand = hand
        self.base = base
        self.events = LoopEvents()  # replans, adjustments and the grasp trigger of this goal
        self.T_heading_target = T_heading_goal.copy()  # T_EE: never changes
        self.T_heading_command = T_heading_goal.copy()  # g: the adjusted command
        obs = self.robot.read()
        self.odometry.reset(obs)
        self.history = History()
        solution = self._plan_from(obs, self.T_heading_command, raise_errors=True)
        self.tracker.reset(obs, self.odometry.T_heading_pelvis(obs))
        self._steps_since_plan = 0
        self._steps_since_replan_attempt = 0
        self._plans = 1
        self._looked_at_end = False  # the goal source has seen the end of the current reference
        self._goal_adjust_done = False
        return solution

    def _plan_from(self, obs: Proprioception, T_heading_goal: np.ndarray, raise_errors: bool) -> IkSolution | None:
        T_heading_pelvis = self.odometry.T_heading_pelvis(obs)
        try:
            world = self.planner.world
            sol = self.ik.solve_or_raise(
                T_heading_goal,
                self.hand,
                obs.q,
                T_heading_pelvis,
                waist=self.cfg.waist,
                accept=lambda s: not world.in_collision(s.q_body, s.T_heading_pelvis),
                base=self.base,
            )
            traj = self.planner.plan(obs.q, T_heading_pelvis, sol.q_body, sol.T_heading_pelvis, self.hand, obs.dq)
        except HeroError as exc:
            if raise_errors:
                raise
            self.events.failed_replans.append((obs.time, str(exc)))
            return None
        self.trajectory = traj
        self._steps_since_plan = 0
        self._looked_at_end = False
        return sol

    # ------------------------------------------------------------------ 50 Hz
    def step(self) -> LoopStep:
        if self.trajectory is None:
            raise RuntimeError("HeroLoop.start() must be called before step()")
        obs = self.robot.read()
        T_heading_pelvis = self.odometry.T_heading_pelvis(obs)
        T_pelvis_palm = {h: self.ee.T_pelvis_palm(h, obs) for h in Hand}
        T_heading_palm = compose(T_heading_pelvis, T_pelvis_palm[self.hand])
        goal_error = float(np.linalg.norm(T_heading_palm[:3, 3] - self.T_heading_target[:3, 3]))

        replanned = adjusted = triggered = False
        settled = self._steps_since_plan >= len(self.trajectory) - 1 + self.cfg.goal_adjust_settle_steps
        if self.goal_source is not None and self.cfg.replan and (self._replan_due() or self._at_end_unseen()):
            self._looked_at_end = True
            update = self.goal_source(obs)
            if update is not None and self.adopt(update, obs):
                goal_error = float(np.linalg.norm(T_heading_palm[:3, 3] - self.T_heading_target[:3, 3]))
                settled, replanned = False, True
        if self.cfg.replan and self._replan_due() and not self._settled_on_goal(goal_error):
            self._plans += 1
            self._steps_since_replan_attempt = 0
            command = self.T_heading_command
            if self.cfg.goal_adjust and settled:
                command = self._adjusted_goal(T_heading_palm)
            replanned = self._plan_from(obs, command, raise_errors=False) is not None
            if replanned:
                self.events.replans.append(obs.time)
                if command is not self.T_heading_command:
                    step = float(np.linalg.norm(command[:3, 3] - self.T_heading_command[:3, 3]))
                    self.T_heading_command = command
                    self.events.goal_adjustments.append((obs.time, step))
                    adjusted = True

        ref = self.trajectory.at(self._steps_since_plan)
        at_end = self._steps_since_plan >= len(self.trajectory) - 1
        if at_end and self.cfg.hold_goal_after_reach:
            T_pelvis_goal = inverse_compose(self.T_heading_command, T_heading_pelvis)
            ref = replace(ref, T_pelvis_palm={**ref.T_pelvis_palm, self.hand: T_pelvis_goal})
        delta_ee = {h: inverse_compose(T_pelvis_palm[h], ref.T_pelvis_palm[h]) for h in Hand}
        if self.events.grasp_trigger is None and at_end and goal_error <= self.cfg.grasp_threshold:
            self.events.grasp_trigger = obs.time
            triggered = True
            if self.on_grasp_trigger is not None:
                self.on_grasp_trigger(self)
        inp = TrackerInput(
            obs=obs,
            ref=ref,
            delta_ee=delta_ee,
            T_heading_pelvis=T_heading_pelvis,
            obs_history=tuple(self.history.obs),
            action_history=tuple(self.history.actions),
            hand_closure=dict(self.hand_closure),
            reference_restarted=replanned,
        )
        cmd = self.tracker.step(inp)
        self.robot.send(cmd)
        self.history.push(obs, cmd)
        self._steps_since_plan += 1
        self._steps_since_replan_attempt += 1
        self.last_step = LoopStep(
            time=obs.time,
            ref=ref,
            command=cmd,
            obs=obs,
            T_heading_pelvis_est=T_heading_pelvis,
            T_heading_palm_est=T_heading_palm,
            goal_error_est=goal_error,
            replanned=replanned,
            goal_adjusted=adjusted,
            grasp_triggered=triggered,
        )
        return self.last_step

    def adopt(self, update: GoalUpdate, obs: Proprioception) -> bool:
        """Plan from ``obs`` toward a goal source's new goal and adopt it when the plan succeeds (goal adjustment
        starts over); else keep the current goal and reference. Either way it counts as a replan attempt."""
        T = np.asarray(update.T_heading_goal, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidInputError("the goal must be a finite 4×4 pose")
        self._plans += 1
        self._steps_since_replan_attempt = 0
        planner = self.planner
        self.planner = update.planner or planner
        if self._plan_from(obs, T, raise_errors=False) is None:
            self.planner = planner
            return False
        self.T_heading_target = T.copy()
        self.T_heading_command = T.copy()
        self._goal_adjust_done = False
        self.events.retargets.append(float(obs.time))
        self.events.replans.append(float(obs.time))
        if update.on_adopted is not None:
            update.on_adopted()
        return True

    @property
    def reference_ended(self) -> bool:
        """Whether the current reference has been played to its end (the loop now holds its goal)."""
        return self._steps_since_plan >= len(self.trajectory)

    def _at_end_unseen(self) -> bool:
        """The current reference is at its last sample and the goal source has not looked since it was planned
        (it looks before the grasp trigger can fire on a goal the object has left)."""
        return not self._looked_at_end and self._steps_since_plan >= len(self.trajectory) - 1

    def _replan_due(self) -> bool:
        """Replan when the first reach ends (the authors' sim2sim/bench/replan.py), then every k steps; a failed
        attempt (the current plan is kept) waits k steps before the next one."""
        if self._plans == 1:
            return self.reference_ended
        return self._steps_since_replan_attempt >= self.cfg.replan_every_steps

    def _settled_on_goal(self, goal_error: float) -> bool:
        """The reference has ended and the estimated palm is within ``replan_only_beyond`` of the goal."""
        limit = self.cfg.replan_only_beyond
        return limit is not None and self.reference_ended and goal_error <= limit

    def _adjusted_goal(self, T_heading_palm: np.ndarray) -> np.ndarray:
        """g^p − β·e^p on translation only (paper §3.3), e measured against the original target; returns the
        current command unchanged when the rule is inactive. Kept only if the replan toward it succeeds."""
        if self._goal_adjust_done:
            return self.T_heading_command
        e = T_heading_palm[:3, 3] - self.T_heading_target[:3, 3]
        norm = float(np.linalg.norm(e))
        if norm < self.cfg.goal_adjust_stop:
            self._goal_adjust_done = True
            return self.T_heading_command
        if norm > self.cfg.goal_adjust_radius:
            return self.T_heading_command
        delta = -self.cfg.goal_adjust_gain * e
        step = float(np.linalg.norm(delta))
        if step > self.cfg.goal_adjust_max_step:
            delta *= self.cfg.goal_adjust_max_step / step
        g = self.T_heading_command.copy()
        g[:3, 3] += delta
        return g
