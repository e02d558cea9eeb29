"""The fault suite: inject each fault the supervisor must catch into a run against the simulator server and time how
long the robot takes to reach damping.

Faults and their onset (all times on the host's monotonic clock, shared by the processes):

* ``stale_state`` — the server stops publishing LowState_; onset = its last state + 3 control periods (the
  staleness limit), the earliest a supervisor may call the state stale;
* ``nan_command`` — the controller hands over a command with a NaN target; onset = the ``send`` call;
* ``limit_violation`` — a target 0.5 rad beyond a knee's range; onset = the ``send`` call;
* ``stop_button`` — the remote's stop button pressed; onset = the first LowState_ that carries it;
* ``fall`` — the IMU reports the pelvis tilted 60°; onset = the first LowState_ that carries it.

Before each injection the server is reset and the robot stands balanced by the ``wbc`` tracker for a few control
periods. The end of each is the moment the server receives the first damping LowCmd_ (its ``damping`` event). A
fault is caught when the supervisor tripped for the expected reason and the damping came within one control period of the
onset.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from hero.deploy.dds import TOPIC_SIM_CONTROL, TOPIC_SIM_EVENT, DdsConfig, participant, qos_reliable
from hero.deploy.safety import TripReason
from hero.errors import InvalidInputError, RobotConnectionError, SafetyTripError
from hero.robot import g1
from hero.robot.interface import JointCommand

FAULTS = ("stale_state", "nan_command", "limit_violation", "stop_button", "fall")
EXPECTED = {
    "stale_state": TripReason.STALE_STATE,
    "nan_command": TripReason.NONFINITE_COMMAND,
    "limit_violation": TripReason.LIMIT_VIOLATION,
    "stop_button": TripReason.STOP_BUTTON,
    "fall": TripReason.FALL,
}
FALL_TILT = math.radians(60.0)
KNEE = g1.BODY_JOINTS.index("left_knee_joint")


@dataclass
class FaultResult:
    fault: str
    reason: str | None  # the trip's reason (None: no trip)
    latency: float | None  # s from onset to the first damping LowCmd_ at the server (meaningful in real time)
    control_dt: float
    injected_seq: int = 0  # the robot's last command number when the fault came (lock-step: the step before it)

    @property
    def caught(self) -> bool:
        return (
            self.reason == EXPECTED[self.fault].value and self.latency is not None and self.latency <= self.control_dt
        )


class SimControl:
    """The simulator server's control and event topics (fault injection; never a robot's)."""

    def __init__(self, dds: DdsConfig):
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        from hero.deploy.messages import SimControl_, SimEvent_

        dp = participant(dds)
        self._writer = DataWriter(dp, Topic(dp, TOPIC_SIM_CONTROL, SimControl_), qos=qos_reliable(16))
        self._reader = DataReader(dp, Topic(dp, TOPIC_SIM_EVENT, SimEvent_), qos=qos_reliable(64))
        self._Control = SimControl_
        self._seq = 0
        self.events: list = []

    def send(self, command: str, value: float = 0.0) -> None:
        self._seq += 1
        self._writer.write(self._Control(seq=self._seq, command=command, value=value))

    def poll(self) -> None:
        self.events.extend(e for e in self._reader.take(N=64) if hasattr(e, "name"))

    def wait(self, name: str, after: float, timeout: float = 5.0):
        """The first event called ``name`` at or after monotonic time ``after``."""
        end = time.monotonic() + timeout
        while True:
            self.poll()
            for e in self.events:
                if e.name == name and e.monotonic >= after:
                    return e
            if time.monotonic() > end:
                raise RobotConnectionError(f"the simulator server sent no {name!r} event within {timeout} s")
            time.sleep(0.002)

    def wait_matched(self, timeout: float = 10.0) -> None:
        end = time.monotonic() + timeout
        while not self._writer.get_matched_subscriptions():
            if time.monotonic() > end:
                raise RobotConnectionError("no simulator server reads hero/sim/control")
            time.sleep(0.01)


class FaultInjector:
    """Runs the injections on one robot: after a server reset the robot stands balanced by the ``wbc`` tracker
    (as in the bring-up's hold) for ``lead_steps`` control periods, then the fault comes."""

    def __init__(self, robot, control: SimControl, lead_steps: int = 10, controller: str = "wbc"):
        from hero.control.registry import make_tracker
        from hero.kinematics.fk import Kinematics

        self.robot, self.control, self.lead_steps = robot, control, lead_steps
        self.tracker = make_tracker(controller)
        self.kinematics = Kinematics()

    def _fresh_start(self) -> float:
        """Re-arm the robot, reset the server, and wait for the reset state (simulated time stands at 0 until the
        first command). A damping command still in flight from before the re-arm would start the server again:
        the reset is repeated then."""
        robot, control = self.robot, self.control
        robot.rearm()  # the wire process stops publishing (damping after the last fault) before the reset
        time.sleep(0.1)
        for _ in range(5):
            t_reset = time.monotonic()
            control.send("reset")
            control.wait("reset", t_reset)
            end = time.monotonic() + 3.0
            while time.monotonic() < end:
                if robot.wait_for_state(5.0).tick == 0:  # states from before the reset may still be in flight
                    return time.monotonic()
        raise RobotConnectionError("the simulator server did not come back to its reset state")

    def _running(self, since: float) -> bool:
        """Whether the server has taken a command since ``since`` (its time runs again after the reset)."""
        self.control.poll()
        return any(e.name == "running" and e.monotonic >= since for e in self.control.events)

    def inject(self, fault: str) -> FaultResult:
        """Reset the server, stand, inject ``fault``, wait for damping."""
        from hero.deploy.bringup import ReferenceFollower

        if fault not in FAULTS:
            raise InvalidInputError(f"unknown fault {fault!r}; valid: {', '.join(FAULTS)}")
        robot, control = self.robot, self.control
        dt = robot.control_dt
        t_start = self._fresh_start()
        onset: dict[str, float] = {}

        def on_step(k: int, cmd: JointCommand) -> JointCommand:
            if "injected" in onset or k < self.lead_steps or not self._running(t_start):
                return cmd
            onset["injected"] = time.monotonic()
            onset["seq"] = robot.last_seq
            if fault in ("nan_command", "limit_violation"):
                bad = JointCommand(q_target=cmd.q_target.copy(), dq_target=cmd.dq_target, tau_ff=cmd.tau_ff)
                if fault == "nan_command":
                    bad.q_target[3] = float("nan")  # a controller bug: the array changed after it was checked
                else:
                    bad.q_target[KNEE] = robot.limits.upper[KNEE] + 0.5
                onset["t"] = time.monotonic()
                return bad
            pause = robot.cfg.lockstep_timeout + 1.0 if robot.cfg.lockstep else 0.5  # longer than the staleness limit
            control.send(
                *{
                    "stale_state": ("pause_state", pause),
                    "stop_button": ("stop_button", 1.0),
                    "fall": ("imu_tilt", FALL_TILT),
                }[fault]
            )
            return cmd

        try:
            ReferenceFollower(robot, self.tracker, self.kinematics).follow(
                g1.default_body_pose(), dt, hold_seconds=(self.lead_steps + 100) * dt, on_step=on_step
            )
        except SafetyTripError:
            pass
        robot.hold(5 * dt)  # lock-step: the server steps on, with the damping command the wire process now sends
        trip = robot.tripped
        latency = None
        try:
            if fault == "stale_state":
                onset["t"] = control.wait("pause_state", t_start).value + robot.cfg.safety.stale_periods * dt
            elif fault in ("stop_button", "fall"):
                onset["t"] = control.wait(
                    "fault:" + ("stop_button" if fault == "stop_button" else "imu_tilt"), t_start
                ).monotonic
            if trip is not None and "t" in onset:
                latency = control.wait("damping", t_start, timeout=2.0).monotonic - onset["t"]
        except RobotConnectionError:
            latency = None
        for command in ("stop_button", "imu_tilt"):
            control.send(command, 0.0)
        return FaultResult(fault, None if trip is None else trip.reason.value, latency, dt, int(onset.get("seq", 0)))


def run_suite(robot, control: SimControl, repeats: int, progress=None) -> list[FaultResult]:
    """Every fault ``repeats`` times, interleaved."""
    injector = FaultInjector(robot, control)
    out = []
    total = repeats * len(FAULTS)
    for k in range(total):
        out.append(injector.inject(FAULTS[k % len(FAULTS)]))
        if progress is not None:
            progress(k + 1, total)
    return out


def summarise(results: list[FaultResult]) -> dict:
    by = {}
    for f in FAULTS:
        rs = [r for r in results if r.fault == f]
        lat = [r.latency for r in rs if r.latency is not None]
        by[f] = {
            "injections": len(rs),
            "caught": sum(r.caught for r in rs),
            "reasons": sorted({r.reason or "none" for r in rs}),
            "latency_ms_median": float(np.median(lat) * 1e3) if lat else None,
            "latency_ms_max": float(np.max(lat) * 1e3) if lat else None,
        }
    n = len(results)
    caught = sum(r.caught for r in results)
    return {"injections": n, "caught": caught, "caught_fraction": caught / n if n else 0.0, "by_fault": by}
