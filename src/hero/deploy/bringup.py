"""Bring-up as Unitree's users do it: release the built-in controller, wait for a fresh state, ramp to the default
pose, hold, run the task, return to the default pose, damp.

:class:`BringUp` refuses to start — before anything is commanded — when no state arrives, the state is not finite,
the robot is tilted, a joint is outside its range, or the pose is far from standing. The built-in motion controller
must be released: the bring-up asks the motion switcher (CheckMode / ReleaseMode, until no mode is active) or, with
``motion_switcher="skip"``, relies on the operator having put the robot in debug mode (L2+R2 on the remote).

Ramps. Unitree's examples interpolate joint targets (1 − r)·q₀ + r·q_default with fixed gains while the robot hangs
on its hoist (``ramp="pd"``). With HERO's gains the G1 cannot stand on joint targets alone (in simulation it falls
within 1.5 s), so by default (``ramp="tracker"``) the ramps, holds and the return are tracked by the task's own
controller along a statically balanced reference, the robot standing on its feet. A trip, an exception, SIGINT
or SIGTERM at any point ends in damping; the program then exits.
"""

from __future__ import annotations

import logging
import math
import signal
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from enum import Enum
from typing import TypeVar

import numpy as np

from hero.deploy.real_g1 import LowStateSample, RealG1
from hero.deploy.safety import TripReason
from hero.errors import BringUpError, HeroError, InvalidInputError, SafetyTripError
from hero.geometry import matrix_from_quat
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.interface import JointCommand

log = logging.getLogger("hero.deploy.bringup")
T = TypeVar("T")


class Phase(str, Enum):
    WAIT_STATE = "wait_state"
    RELEASE = "release"
    RAMP = "ramp"
    HOLD = "hold"
    RUN = "run"
    RETURN = "return"
    DAMP = "damp"
    DONE = "done"


@dataclass(frozen=True)
class BringUpConfig:
    state_timeout: float = 5.0  # s to wait for the first LowState_
    ramp_seconds: float = 3.0  # measured pose -> default pose (unitree_sdk2_python's G1 low-level examples: 3 s)
    hold_seconds: float = 1.0
    return_seconds: float = 3.0
    ramp: str = "tracker"  # "tracker": the controller balances along the ramp; "pd": joint targets, robot hoisted
    motion_switcher: str = "release"  # "release": CheckMode/ReleaseMode; "skip": the robot is in debug mode
    release_tries: int = 5
    rpc_timeout: float = 2.0
    max_start_tilt: float = 0.35  # rad (20°) from upright, from the IMU
    max_start_deviation: float = 1.2  # rad: any joint farther from the default pose refuses the start
    no_ramp_tolerance: float = 0.05  # rad: ramp_seconds = 0 is accepted only this close to the default pose

    def __post_init__(self) -> None:
        for name, lo, hi in (
            ("state_timeout", 0.1, 120.0),
            ("ramp_seconds", 0.0, 30.0),
            ("hold_seconds", 0.0, 600.0),
            ("return_seconds", 0.0, 30.0),
            ("rpc_timeout", 0.1, 30.0),
            ("max_start_tilt", 0.01, 1.0),
            ("max_start_deviation", 0.05, 3.0),
            ("no_ramp_tolerance", 0.0, 0.5),
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and lo <= v <= hi):
                raise InvalidInputError(f"bring-up {name} must lie in [{lo}, {hi}], got {v}")
        if self.ramp not in ("tracker", "pd"):
            raise InvalidInputError(f"ramp must be 'tracker' or 'pd', got {self.ramp!r}")
        if self.motion_switcher not in ("release", "skip"):
            raise InvalidInputError(f"motion_switcher must be 'release' or 'skip', got {self.motion_switcher!r}")
        if not 1 <= self.release_tries <= 50:
            raise InvalidInputError(f"release_tries must lie in [1, 50], got {self.release_tries}")


def check_start_state(
    s: LowStateSample, lower: np.ndarray, upper: np.ndarray, cfg: BringUpConfig, now: float, stale_after: float
) -> None:
    """Refuse (BringUpError) a state that is stale, not finite, tilted, out of range or far from standing."""
    age = now - s.monotonic
    if age > stale_after:
        raise BringUpError(f"the latest LowState is {age * 1e3:.0f} ms old (limit {stale_after * 1e3:.0f} ms)")
    if not (np.all(np.isfinite(s.q)) and np.all(np.isfinite(s.dq)) and np.all(np.isfinite(s.quat))):
        raise BringUpError("the robot reports NaN/Inf joints or IMU values; check the motors and the IMU")
    n = float(np.linalg.norm(s.quat))
    if not 0.9 < n < 1.1:
        raise BringUpError(f"the IMU quaternion has norm {n:.3f}, not a rotation")
    R = matrix_from_quat(s.quat / n)
    tilt = math.acos(min(1.0, max(-1.0, R[2, 2])))
    if tilt > cfg.max_start_tilt:
        raise BringUpError(
            f"the pelvis is tilted {math.degrees(tilt):.0f}° (at most "
            f"{math.degrees(cfg.max_start_tilt):.0f}° to start); stand the robot up or hang it straight "
            "on its hoist"
        )
    tol = 0.05
    out = np.flatnonzero((s.q < lower - tol) | (s.q > upper + tol))
    if out.size:
        j = int(out[0])
        raise BringUpError(
            f"{g1.BODY_JOINTS[j]} reads {s.q[j]:+.3f} rad, outside its range [{lower[j]:+.3f}, "
            f"{upper[j]:+.3f}]; check the joint's calibration"
        )
    dev = np.abs(s.q - g1.default_body_pose())
    j = int(np.argmax(dev))
    if dev[j] > cfg.max_start_deviation:
        raise BringUpError(
            f"{g1.BODY_JOINTS[j]} is {dev[j]:.2f} rad from the default pose (at most "
            f"{cfg.max_start_deviation} rad to start): far from a standing pose"
        )


class ReferenceFollower:
    """A tracker along a joint reference on a robot, from encoders and IMU only (leg odometry, palm FK)."""

    def __init__(self, robot, tracker, kinematics):
        from hero.estimation.odometry import LegOdometry, standing_pelvis_estimate

        self.robot, self.tracker, self.kin = robot, tracker, kinematics
        obs = robot.read()
        self.odometry = LegOdometry(kinematics, standing_pelvis_estimate(kinematics, obs))
        self.odometry.reset(obs)

    def follow(
        self,
        q_goal: np.ndarray,
        seconds: float,
        hold_seconds: float = 0.0,
        on_step: Callable[[int, JointCommand], JointCommand] | None = None,
    ) -> None:
        """Ramp to ``q_goal`` over ``seconds`` and hold it ``hold_seconds`` (``on_step(k, command)`` may replace
        each command before it is sent: fault injection)."""
        from hero.control.ramp import interpolated_reference
        from hero.control.stance import StanceModel
        from hero.control.tracker import History, TrackerInput
        from hero.geometry import inverse_compose

        obs = self.robot.read()
        stance = getattr(self, "_stance", None) or StanceModel()
        self._stance = stance
        ref = interpolated_reference(
            stance,
            q_goal,
            0.0,
            Hand.RIGHT,
            duration=max(seconds, self.robot.control_dt),
            hold=hold_seconds,
            q_start=obs.q,
            dt=self.robot.control_dt,
        )
        self.tracker.reset(obs, self.odometry.T_heading_pelvis(obs))
        hist = History()
        for k in range(len(ref)):
            obs = self.robot.read()
            r = ref.at(k)
            T_hp = self.odometry.T_heading_pelvis(obs)
            delta = {h: inverse_compose(self.kin.T_pelvis_palm(h, obs.q), r.T_pelvis_palm[h]) for h in Hand}
            cmd = self.tracker.step(
                TrackerInput(
                    obs=obs,
                    ref=r,
                    delta_ee=delta,
                    T_heading_pelvis=T_hp,
                    obs_history=tuple(hist.obs),
                    action_history=tuple(hist.actions),
                )
            )
            if on_step is not None:
                cmd = on_step(k, cmd)
            self.robot.send(cmd)
            hist.push(obs, cmd)


class BringUp:
    """The state machine (module docstring). ``run(task)`` returns what ``task(robot)`` returns."""

    def __init__(
        self,
        robot: RealG1,
        controller: str = "wbc",
        cfg: BringUpConfig | None = None,
        on_phase: Callable[[Phase], None] | None = None,
    ):
        self.robot, self.controller = robot, controller
        self.cfg = cfg or BringUpConfig()
        self.on_phase = on_phase
        self.phase: Phase | None = None
        self.phase_log: list[tuple[str, float]] = []

    def _enter(self, phase: Phase) -> None:
        self.phase = phase
        self.phase_log.append((phase.value, time.monotonic()))
        log.info("bring-up: %s", phase.value)
        if self.on_phase is not None:
            self.on_phase(phase)

    def run(self, task: Callable[[RealG1], T]) -> T:
        robot, cfg = self.robot, self.cfg
        self._enter(Phase.WAIT_STATE)
        robot.wait_for_state(cfg.state_timeout)
        self._check_start()
        self._enter(Phase.RELEASE)
        self._release()
        self._check_start()  # the release takes a moment; the state must still be good
        try:
            with _signals_trip(robot):
                from hero.control.registry import make_tracker
                from hero.kinematics.fk import Kinematics

                kin = Kinematics()
                follower = ReferenceFollower(robot, make_tracker(self.controller), kin)
                self._enter(Phase.RAMP)
                self._ramp(follower, cfg.ramp_seconds)
                self._enter(Phase.HOLD)
                if cfg.hold_seconds > 0:
                    follower.follow(g1.default_body_pose(), robot.control_dt, cfg.hold_seconds)
                self._enter(Phase.RUN)
                result = task(robot)
                self._enter(Phase.RETURN)
                if cfg.return_seconds > 0:
                    follower = ReferenceFollower(robot, make_tracker(self.controller), kin)
                    follower.follow(g1.default_body_pose(), cfg.return_seconds)
        except BaseException as exc:
            if robot.tripped is None:
                what = "SafetyTrip" if isinstance(exc, SafetyTripError) else type(exc).__name__
                robot.trip(TripReason.CONTROLLER_ERROR, f"{what} in phase {self.phase.value}: {exc}")
            self._damp_and_hold()
            raise
        self._damp_and_hold()
        return result

    def _check_start(self) -> None:
        s = self.robot.latest_state()
        lim = self.robot.limits
        check_start_state(
            s,
            lim.lower,
            lim.upper,
            self.cfg,
            time.monotonic(),
            self.robot.cfg.safety.stale_periods * self.robot.control_dt
            if not self.robot.cfg.lockstep
            else self.robot.cfg.lockstep_timeout,
        )
        if self.cfg.ramp_seconds == 0:
            dev = float(np.max(np.abs(s.q - g1.default_body_pose())))
            if dev > self.cfg.no_ramp_tolerance:
                raise BringUpError(
                    f"the robot is {dev:.3f} rad from the default pose; a ramp of at least 1 s is "
                    f"needed (ramp 0 only within {self.cfg.no_ramp_tolerance} rad)"
                )

    def _release(self) -> None:
        if self.cfg.motion_switcher == "skip":
            log.warning("bring-up: motion switcher not asked; the robot must be in debug mode (L2+R2 on the remote)")
            return
        from hero.deploy.motion_switcher import MotionSwitcherClient

        client = MotionSwitcherClient(self.robot.cfg.dds, timeout=self.cfg.rpc_timeout)
        for _ in range(self.cfg.release_tries):
            mode = client.check_mode()
            if mode is None:
                raise BringUpError(
                    f"the motion switcher did not answer CheckMode within {self.cfg.rpc_timeout} s. Put "
                    "the robot in debug mode (L2+R2 on the remote) and start again with "
                    "--debug-mode, or check the network interface"
                )
            if not mode["name"]:
                return
            log.warning("bring-up: releasing the built-in motion controller %r", mode["name"])
            client.release_mode()
            time.sleep(1.0 if not self.robot.cfg.lockstep else 0.1)
        raise BringUpError(
            f"the built-in motion controller is still active after {self.cfg.release_tries} "
            "ReleaseMode requests; put the robot in debug mode (L2+R2) and use --debug-mode"
        )

    def _ramp(self, follower: ReferenceFollower, seconds: float) -> None:
        if seconds == 0:
            return
        if self.cfg.ramp == "tracker":
            follower.follow(g1.default_body_pose(), seconds)
            return
        robot = self.robot
        q0 = robot.read().q
        n = max(1, round(seconds / robot.control_dt))
        for k in range(1, n + 1):
            r = k / n
            robot.send(JointCommand(q_target=(1 - r) * q0 + r * g1.default_body_pose()))

    def _damp_and_hold(self) -> None:
        self._enter(Phase.DAMP)
        try:
            self.robot.damp()
            self.robot.hold(self.robot.cfg.safety.damping_seconds)
        except HeroError as exc:  # already damping on the wire process's side; report and go on
            log.error("bring-up: while damping: %s", exc)
        self._enter(Phase.DONE)


@contextmanager
def _signals_trip(robot: RealG1):
    """SIGINT and SIGTERM trip the supervisor: the wire process damps from its next tick, and the task stops at
    its next ``send`` (the handler itself raises nothing, so no shared state is left half-written)."""

    def handler(signum, _frame):
        robot.trip(TripReason.SIGNAL, f"{signal.Signals(signum).name} received")

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
