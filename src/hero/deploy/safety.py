"""The safety supervisor between every controller and the wire.

Every command a controller hands to :class:`~hero.deploy.real_g1.RealG1` passes :meth:`SafetySupervisor.filter`;
every received state passes :meth:`SafetySupervisor.check_state`; the 500 Hz publisher asks
:meth:`SafetySupervisor.check_age` at every tick. Two kinds of intervention:

* clipping, counted and logged once per kind: position targets into the joint limits less a margin, their rate of
  change, velocity targets into the velocity limits, feed-forward torques into the effort limits, kp/kd down to the
  configured gains;
* a trip, which is final: a stale state (no LowState for more than three control periods), a non-finite state, a
  malformed or non-finite command, a limit violation (a commanded target or a measured joint beyond its limit by
  more than a tolerance, a measured speed above the joint's velocity limit), a fall (tilt from the IMU, pelvis
  height from leg kinematics with the feet on the floor), the remote's stop button, SIGINT or SIGTERM. After a
  trip only the damping command goes out.

The checks are arithmetic on the latest sample: a fault present in a state or command trips at that state or
command, so the damping command is on the wire at the publisher's next tick (2 ms), within one control period.
"""

from __future__ import annotations

import logging
import math
import threading
from dataclasses import dataclass
from enum import Enum

import numpy as np

from hero.errors import InvalidInputError
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.interface import JointCommand

log = logging.getLogger("hero.deploy.safety")


class TripReason(str, Enum):
    STALE_STATE = "stale_state"
    NONFINITE_STATE = "nonfinite_state"
    MALFORMED_COMMAND = "malformed_command"
    NONFINITE_COMMAND = "nonfinite_command"
    LIMIT_VIOLATION = "limit_violation"
    FALL = "fall"
    STOP_BUTTON = "stop_button"
    SIGNAL = "signal"
    CONTROLLER_ERROR = "controller_error"


@dataclass(frozen=True)
class Trip:
    reason: TripReason
    detail: str
    monotonic: float  # time.monotonic() when it tripped

    def __str__(self) -> str:
        return f"{self.reason.value}: {self.detail}"


@dataclass(frozen=True)
class SafetyConfig:
    """Safety limits (docs/real-robot.md lists each with where it applies)."""

    position_margin: float = 0.02  # rad: position targets are kept this far inside the model's joint range
    limit_tolerance: float = 0.10  # rad: a target or a measured joint this far beyond its range trips
    velocity_factor: float = 1.0  # a measured |q̇| above this × the joint's velocity limit (robot.g1) trips
    max_target_rate: float = 10.0  # rad/s: position targets move at most this fast (0.2 rad per 50 Hz period)
    stale_periods: int = 3  # no LowState for more than this many control periods trips
    max_tilt: float = 0.6  # rad (34°) between the pelvis z axis and the vertical, from the IMU
    min_pelvis_height: float = 0.40  # m above the lower sole, from leg kinematics (standing: 0.75 m)
    stop_button: str = "select"  # the wireless remote's button that stops (unitree_rl_gym deploy_real: select)
    damping_kd_scale: float = 1.0  # damping: kp = 0, kd = this × the configured kd (≤ 1: never above the gains)
    damping_seconds: float = 1.0  # how long the damping command is published before the program exits

    def __post_init__(self) -> None:
        from hero.deploy.remote import check_button

        def positive(name: str, hi: float = math.inf) -> None:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 < v <= hi):
                raise InvalidInputError(f"safety {name} must lie in (0, {hi}], got {v!r}")

        if not (math.isfinite(self.position_margin) and 0 <= self.position_margin <= 0.2):
            raise InvalidInputError(f"safety position_margin must lie in [0, 0.2] rad, got {self.position_margin}")
        positive("limit_tolerance", 0.5)
        positive("velocity_factor", 1.5)
        positive("max_target_rate", 40.0)
        positive("max_tilt", 1.2)
        positive("min_pelvis_height", 0.8)
        positive("damping_kd_scale", 1.0)
        positive("damping_seconds", 60.0)
        if not (isinstance(self.stale_periods, int) and 1 <= self.stale_periods <= 50):
            raise InvalidInputError(f"safety stale_periods must be an integer in [1, 50], got {self.stale_periods!r}")
        check_button(self.stop_button)


@dataclass(frozen=True)
class MotorLimits:
    """Per-joint limits in BODY_JOINTS order: range from the model, velocity, effort and gains from robot.g1."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    kp: np.ndarray
    kd: np.ndarray

    @classmethod
    def from_model(cls, model_file: str | None = None) -> MotorLimits:
        from hero.robot.model import RobotModel

        robot = RobotModel.load(model_file)
        m = g1.BODY_MOTORS
        return cls(
            robot.body_lower_limits,
            robot.body_upper_limits,
            np.array([x.velocity for x in m]),
            np.array([x.effort for x in m]),
            np.array([x.kp for x in m]),
            np.array([x.kd for x in m]),
        )


@dataclass
class SafeCommand:
    """What goes on the wire for the body (29 joints) and the hands, after the supervisor."""

    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    hand_closure: dict[Hand, float]
    damping: bool = False


@dataclass
class StateCheck:
    """The numbers the last state check computed (for logs and `hero robot check`)."""

    tilt: float = 0.0
    pelvis_height: float = float("nan")


class SafetySupervisor:
    """Clips commands, trips on faults (module docstring). Thread-safe: states arrive on a reader thread."""

    def __init__(self, cfg: SafetyConfig, limits: MotorLimits, control_dt: float, kinematics=None):
        self.cfg, self.limits, self.control_dt = cfg, limits, control_dt
        self.kinematics = kinematics  # hero.kinematics.fk.Kinematics for the pelvis height; None: tilt only
        self._lock = threading.RLock()  # a signal handler may trip while the main thread holds it
        self._trip: Trip | None = None
        self._last_q_target: np.ndarray | None = None
        self.clip_counts: dict[str, int] = {}
        self.last_check = StateCheck()
        lo, hi = limits.lower + cfg.position_margin, limits.upper - cfg.position_margin
        self._target_lo, self._target_hi = np.minimum(lo, hi), np.maximum(lo, hi)

    # ------------------------------------------------------------------ trips
    @property
    def tripped(self) -> Trip | None:
        return self._trip

    def trip(self, reason: TripReason, detail: str, now: float) -> Trip:
        """Record a trip (the first one stands; later ones are logged only) and return the standing trip."""
        with self._lock:
            if self._trip is None:
                self._trip = Trip(reason, detail, now)
                log.error("safety trip: %s: %s -> damping", reason.value, detail)
            else:
                log.debug("safety: %s: %s (already tripped: %s)", reason.value, detail, self._trip.reason.value)
            return self._trip

    def check_age(self, age: float, now: float) -> Trip | None:
        """``age``: seconds since the last LowState arrived."""
        limit = self.cfg.stale_periods * self.control_dt
        if age > limit:
            return self.trip(
                TripReason.STALE_STATE, f"no LowState for {age * 1e3:.0f} ms (limit {limit * 1e3:.0f} ms)", now
            )
        return None

    def check_state(
        self, q: np.ndarray, dq: np.ndarray, quat_wxyz: np.ndarray, buttons: frozenset[str], now: float
    ) -> Trip | None:
        """One received state: finite, inside the joint limits, below the velocity limits, upright, pelvis high
        enough, stop button not pressed."""
        c, lim = self.cfg, self.limits
        if not (
            np.all(np.isfinite(q))
            and np.all(np.isfinite(dq))
            and np.all(np.isfinite(quat_wxyz))
            and np.linalg.norm(quat_wxyz) > 0.5
        ):
            return self.trip(TripReason.NONFINITE_STATE, "the state has NaN/Inf joints or no valid IMU quaternion", now)
        if c.stop_button in buttons:
            return self.trip(TripReason.STOP_BUTTON, f"the remote's {c.stop_button} button is pressed", now)
        beyond = np.maximum(lim.lower - q, q - lim.upper)
        j = int(np.argmax(beyond))
        if beyond[j] > c.limit_tolerance:
            return self.trip(
                TripReason.LIMIT_VIOLATION,
                f"{g1.BODY_JOINTS[j]} measured at {q[j]:+.3f} rad, outside "
                f"[{lim.lower[j]:+.3f}, {lim.upper[j]:+.3f}] by more than {c.limit_tolerance} rad",
                now,
            )
        ratio = np.abs(dq) / lim.velocity
        j = int(np.argmax(ratio))
        if ratio[j] > c.velocity_factor:
            return self.trip(
                TripReason.LIMIT_VIOLATION,
                f"{g1.BODY_JOINTS[j]} moves at {dq[j]:+.2f} rad/s, above "
                f"{c.velocity_factor * lim.velocity[j]:.1f} rad/s",
                now,
            )
        R = _rotation(quat_wxyz)
        tilt = float(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))
        self.last_check.tilt = tilt
        if tilt > c.max_tilt:
            return self.trip(
                TripReason.FALL,
                f"pelvis tilted {np.degrees(tilt):.0f}° (limit {np.degrees(c.max_tilt):.0f}°, IMU)",
                now,
            )
        if self.kinematics is not None:
            height = pelvis_height(self.kinematics, q, R)
            self.last_check.pelvis_height = height
            if height < c.min_pelvis_height:
                return self.trip(
                    TripReason.FALL,
                    f"pelvis {height:.2f} m above the lower sole (limit {c.min_pelvis_height} m, leg kinematics)",
                    now,
                )
        return None

    # ------------------------------------------------------------------ commands
    def filter(self, cmd: JointCommand, q_measured: np.ndarray, now: float) -> SafeCommand | None:
        """The command made safe, or None when the supervisor has tripped (now or before)."""
        if self._trip is not None:
            return None
        c, lim = self.cfg, self.limits
        try:
            q, dq, tau = (np.asarray(getattr(cmd, n), dtype=float) for n in ("q_target", "dq_target", "tau_ff"))
            closure = {h: float(cmd.hand_closure[h]) for h in Hand}
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            self.trip(TripReason.MALFORMED_COMMAND, f"not a JointCommand with 29 joints and both hands ({exc})", now)
            return None
        if any(a.shape != (g1.NUM_BODY_JOINTS,) for a in (q, dq, tau)):
            self.trip(
                TripReason.MALFORMED_COMMAND,
                f"command arrays must have shape ({g1.NUM_BODY_JOINTS},), got {q.shape}, {dq.shape}, {tau.shape}",
                now,
            )
            return None
        bad = [n for n, a in (("q_target", q), ("dq_target", dq), ("tau_ff", tau)) if not np.all(np.isfinite(a))]
        bad += [f"hand_closure[{h.value}]" for h, v in closure.items() if not math.isfinite(v)]
        if bad:
            self.trip(TripReason.NONFINITE_COMMAND, f"NaN/Inf in {', '.join(bad)}", now)
            return None
        beyond = np.maximum(lim.lower - q, q - lim.upper)
        j = int(np.argmax(beyond))
        if beyond[j] > c.limit_tolerance:
            self.trip(
                TripReason.LIMIT_VIOLATION,
                f"{g1.BODY_JOINTS[j]} target {q[j]:+.3f} rad is outside "
                f"[{lim.lower[j]:+.3f}, {lim.upper[j]:+.3f}] by more than {c.limit_tolerance} rad",
                now,
            )
            return None
        q_safe = self._clip("position target", q, self._target_lo, self._target_hi)
        previous = self._last_q_target if self._last_q_target is not None else np.asarray(q_measured, float)
        step = c.max_target_rate * self.control_dt
        q_safe = self._clip("position target rate", q_safe, previous - step, previous + step)
        self._last_q_target = q_safe
        dq_safe = self._clip("velocity target", dq, -lim.velocity, lim.velocity)
        tau_safe = self._clip("feed-forward torque", tau, -lim.effort, lim.effort)
        hands = {h: min(max(v, 0.0), 1.0) for h, v in closure.items()}
        return SafeCommand(q_safe, dq_safe, tau_safe, lim.kp.copy(), lim.kd.copy(), hands)

    def damping(self) -> SafeCommand:
        """Damping mode: kp 0, kd = damping_kd_scale × the configured kd, no torque; fingers relaxed likewise."""
        n = g1.NUM_BODY_JOINTS
        return SafeCommand(
            np.zeros(n),
            np.zeros(n),
            np.zeros(n),
            np.zeros(n),
            self.cfg.damping_kd_scale * self.limits.kd,
            {h: 0.0 for h in Hand},
            damping=True,
        )

    def clear(self) -> None:
        """Forget the trip, the rate limit's memory and the clip counts (fault benchmarks re-arm between faults)."""
        with self._lock:
            self._trip = None
        self._last_q_target = None
        self.clip_counts = {}

    def reset_rate_limit(self) -> None:
        """The next command's rate limit starts from the measured joints (after a pause in commanding)."""
        self._last_q_target = None

    def _clip(self, what: str, v: np.ndarray, lo, hi) -> np.ndarray:
        out = np.clip(v, lo, hi)
        if np.any(out != v):
            n = self.clip_counts.get(what, 0)
            if n == 0:
                log.warning(
                    "safety: %s clipped (%s); further clips of this kind are only counted",
                    what,
                    ", ".join(g1.BODY_JOINTS[i] for i in np.flatnonzero(out != v)[:4]),
                )
            self.clip_counts[what] = n + 1
        return out


def _rotation(quat_wxyz: np.ndarray) -> np.ndarray:
    from hero.geometry import matrix_from_quat

    q = np.asarray(quat_wxyz, float)
    return matrix_from_quat(q / np.linalg.norm(q))


def pelvis_height(kinematics, q: np.ndarray, R_world_pelvis: np.ndarray) -> float:
    """Pelvis height above the lower sole, the feet taken to be on the floor: leg FK turned upright by the IMU's
    tilt (its yaw does not matter for a height)."""
    z = [float((R_world_pelvis @ kinematics.T_pelvis_sole(h, q)[:3, 3])[2]) for h in Hand]
    return -min(z)
