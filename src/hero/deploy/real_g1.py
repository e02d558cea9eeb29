"""``RealG1``: the robot interface over Unitree's DDS low-level topics, for the real G1 and the simulator server.

It implements :class:`hero.robot.interface.RobotInterface` as the simulated plant does: ``read()`` gives the
encoders, the pelvis IMU and the Dex-3 finger encoders; ``send()`` takes a :class:`JointCommand` (q*, q̇*, τ_ff for
29 joints, a closure per hand), passes it through the :class:`~hero.deploy.safety.SafetySupervisor` and returns
after one control period. kp and kd are the robot's configured gains (``robot.g1.BODY_MOTORS``), the same the
simulated plant applies; the motors then apply τ = kp(q* − q) + kd(q̇* − q̇) + τ_ff.

A reader thread takes LowState_ (CRC checked, bad frames dropped and counted) and the hand states for ``read()``.
The wire process (:mod:`hero.deploy.wire`) publishes: every 2 ms it repeats the latest command with a fresh CRC,
echoing ``mode_machine`` from LowState_, motor mode 1 (enable), ``mode_pr`` 0; it watches every state and damps on
a trip. Commands reach it through shared memory after the supervisor's command checks here.

Lock-step (the simulator server only): ``send()`` numbers its command in ``reserve[0]`` and returns when a LowState_
acknowledges that number, i.e. the server has simulated exactly one control period. ``reserve[1]`` counts every
published LowCmd_ so a receiver can count losses.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from hero.deploy.cdr import received_crc_ok
from hero.deploy.dds import ROBOT_DOMAIN, TOPIC_HAND_STATE, TOPIC_LOWSTATE, DdsConfig, participant, qos_history
from hero.deploy.messages import NUM_HAND_MOTORS, HandState_, LowState_
from hero.deploy.remote import RemoteState, decode_remote
from hero.deploy.safety import MotorLimits, SafeCommand, SafetyConfig, SafetySupervisor, Trip, TripReason
from hero.deploy.wire import ACTIVE_COMMAND, ACTIVE_DAMPING, ACTIVE_NONE
from hero.errors import InvalidInputError, RobotConnectionError, SafetyTripError
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.interface import JointCommand, Proprioception

log = logging.getLogger("hero.deploy.real_g1")

MOTOR_ENABLE = 1  # motor_cmd[i].mode: 1 enable, 0 disable (unitree_sdk2_python example/g1/low_level/)
MODE_PR = 0  # pitch/roll control of ankles and waist, the joint order of robot.g1
# Dex-3 joints on the wire (unitree_mujoco g1_joint_index_dds.md) vs robot.g1.HAND_JOINTS:
# wire thumb_0 thumb_1 thumb_2 index_0 index_1 middle_0 middle_1; ours thumb_0..2, middle_0, middle_1, index_0, index_1
HAND_WIRE_FROM_OURS = np.array([0, 1, 2, 5, 6, 3, 4])  # wire[k] = ours[HAND_WIRE_FROM_OURS[k]]
HAND_OURS_FROM_WIRE = np.argsort(HAND_WIRE_FROM_OURS)
HAND_MODE_STATUS = 0x01  # Dex-3 MotorCmd_.mode: motor id in bits 0-3, status 0x01 in bits 4-6 (g1_dex3_example.cpp)


@dataclass(frozen=True)
class RealG1Config:
    dds: DdsConfig = field(default_factory=lambda: DdsConfig(domain=ROBOT_DOMAIN, interface=None))
    control_dt: float = 0.02  # 50 Hz control (paper appendix; the plant's control period)
    publish_dt: float = 0.002  # 500 Hz LowCmd_ (unitree_sdk2 g1 low-level example: 2 ms)
    hand_publish_every: int = 5  # hand commands every 5th publisher tick: 100 Hz
    lockstep: bool = False  # the simulator server's lock-step mode (never on a robot)
    lockstep_timeout: float = 10.0  # s of wall time a lock-step command may wait for its state
    verify_crc: bool = True  # drop LowState_ frames whose CRC does not match (Unitree's C++ examples do)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    model_file: str | None = None
    rt_priority: int | None = None  # SCHED_FIFO priority of the wire process (needs CAP_SYS_NICE); None: normal

    def __post_init__(self) -> None:
        if not 0.004 <= self.control_dt <= 0.1:
            raise InvalidInputError(f"control_dt must lie in [0.004, 0.1] s, got {self.control_dt}")
        if not 0.0005 <= self.publish_dt <= self.control_dt:
            raise InvalidInputError(f"publish_dt must lie in [0.0005, control_dt] s, got {self.publish_dt}")
        if not 1 <= self.hand_publish_every <= 100:
            raise InvalidInputError(f"hand_publish_every must lie in [1, 100], got {self.hand_publish_every}")
        if self.rt_priority is not None and not (isinstance(self.rt_priority, int) and 1 <= self.rt_priority <= 99):
            raise InvalidInputError(f"rt_priority must be an integer in [1, 99], got {self.rt_priority!r}")
        if not 0.1 <= self.lockstep_timeout <= 120:
            raise InvalidInputError(f"lockstep_timeout must lie in [0.1, 120] s, got {self.lockstep_timeout}")


@dataclass
class LowStateSample:
    """One LowState_ as arrays (BODY_JOINTS order), with the local arrival time."""

    monotonic: float
    tick: int
    mode_machine: int
    mode_pr: int
    q: np.ndarray
    dq: np.ndarray
    tau_est: np.ndarray
    motor_mode: np.ndarray
    motor_temperature: np.ndarray
    quat: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    remote: RemoteState
    reserve: tuple[int, int, int, int]


def parse_low_state(msg: LowState_, now: float) -> LowStateSample:
    m = msg.motor_state[: g1.NUM_BODY_JOINTS]
    imu = msg.imu_state
    return LowStateSample(
        monotonic=now,
        tick=int(msg.tick),
        mode_machine=int(msg.mode_machine),
        mode_pr=int(msg.mode_pr),
        q=np.array([s.q for s in m]),
        dq=np.array([s.dq for s in m]),
        tau_est=np.array([s.tau_est for s in m]),
        motor_mode=np.array([s.mode for s in m]),
        motor_temperature=np.array([max(s.temperature) for s in m]),
        quat=np.array(imu.quaternion, float),
        gyro=np.array(imu.gyroscope, float),
        accel=np.array(imu.accelerometer, float),
        remote=decode_remote(msg.wireless_remote),
        reserve=tuple(int(r) for r in msg.reserve),
    )


@dataclass
class LinkStats:
    """Counters of one RealG1 session."""

    states: int = 0
    crc_failures: int = 0
    hand_states: dict[str, int] = field(default_factory=lambda: {h.value: 0 for h in Hand})
    control_overruns: int = 0  # send() calls that arrived more than a control period after their deadline


class RealG1:
    """The G1 over DDS (module docstring). Use as a context manager or call :meth:`close`."""

    def __init__(self, cfg: RealG1Config | None = None, camera=None, limits: MotorLimits | None = None):
        import multiprocessing as mp
        import os

        from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        from hero.deploy.wire import SharedLink, run_wire

        self.cfg = cfg or RealG1Config()
        self.control_dt = self.cfg.control_dt
        self.head_camera = camera
        self.limits = limits or MotorLimits.from_model(self.cfg.model_file)
        self.supervisor = SafetySupervisor(self.cfg.safety, self.limits, self.control_dt)  # command checks
        self.stats = LinkStats()
        self._reasons = list(TripReason)
        dp = participant(self.cfg.dds)
        self._reader = DataReader(dp, Topic(dp, TOPIC_LOWSTATE, LowState_), qos=qos_history(16))
        self._hand_readers = {
            h: DataReader(dp, Topic(dp, TOPIC_HAND_STATE[h.value], HandState_), qos=qos_history(4)) for h in Hand
        }
        mask = SampleState.Any | ViewState.Any | InstanceState.Any
        self._waitset = WaitSet(dp)
        self._conditions = []
        for r in (self._reader, *self._hand_readers.values()):
            cond = ReadCondition(r, mask)
            self._waitset.attach(cond)
            self._conditions.append(cond)

        self._lock = threading.Lock()
        self._state_cv = threading.Condition(self._lock)
        self._state: LowStateSample | None = None
        self._hands: dict[Hand, np.ndarray | None] = {h: None for h in Hand}
        self._closure = {h: 0.0 for h in Hand}
        self._seq = 0
        self._deadline: float | None = None
        self._stop = threading.Event()
        self._closed = False

        ctx = mp.get_context("spawn")
        self.link = SharedLink(ctx)
        self._wire = ctx.Process(
            target=run_wire, args=(self.link, self.cfg, os.getpid()), name="hero-wire", daemon=True
        )
        self._wire.start()
        self._reader_thread = threading.Thread(target=self._read_loop, name="g1-reader", daemon=True)
        self._reader_thread.start()
        if not self.link.ready.wait(60.0) or not self._wire.is_alive():
            self.close()
            raise RobotConnectionError("the wire process (the LowCmd publisher) did not start")

    # ------------------------------------------------------------------ RobotInterface
    def read(self) -> Proprioception:
        with self._lock:
            s = self._state
            hands = dict(self._hands)
        if s is None:
            raise RobotConnectionError(self._no_state_message())
        q_hands = {h: (hands[h] if hands[h] is not None else g1.hand_pose(h, self._closure[h])) for h in Hand}
        return Proprioception(
            time=s.tick * 1e-3,
            q=s.q.copy(),
            dq=s.dq.copy(),
            q_hands=q_hands,
            quat_imu=s.quat.copy(),
            gyro=s.gyro.copy(),
            accel=s.accel.copy(),
        )

    def send(self, command: JointCommand) -> None:
        """Supervise, hand to the wire process, and return one control period later (lock-step: once the server
        has stepped)."""
        self._check_tripped()
        state = self.latest_state()
        if state is None:
            raise RobotConnectionError(self._no_state_message())
        if self.cfg.lockstep and state.reserve[2] != 1:
            raise RobotConnectionError(
                "the DDS peer is not a lock-step simulator server (LowState reserve[2] != 1): "
                "start `hero sim-server --lockstep` or run without lock-step"
            )
        now = time.monotonic()
        safe = self.supervisor.filter(command, state.q, now)
        if safe is None:
            self._report_main_trip()
            self._raise_trip()
        self._closure = dict(safe.hand_closure)
        self._put(ACTIVE_COMMAND, safe)
        if not self.cfg.lockstep:
            self._pace()
        self._check_tripped()

    # ------------------------------------------------------------------ more than the interface
    @property
    def time(self) -> float:
        """The robot's time (s) of the latest LowState_ (its tick)."""
        s = self.latest_state()
        if s is None:
            raise RobotConnectionError(self._no_state_message())
        return s.tick * 1e-3

    def latest_state(self) -> LowStateSample | None:
        with self._lock:
            return self._state

    def wait_for_state(self, timeout: float) -> LowStateSample:
        """The first LowState_ that arrives after this call (RobotConnectionError after ``timeout`` s)."""
        with self._state_cv:
            before = self.stats.states
            if not self._state_cv.wait_for(lambda: self.stats.states > before, timeout):
                raise RobotConnectionError(self._no_state_message(timeout))
            return self._state

    @property
    def last_seq(self) -> int:
        """The number of the last command handed to the wire process (the lock-step number)."""
        return self._seq

    @property
    def hands_seen(self) -> dict[Hand, bool]:
        with self._lock:
            return {h: v is not None for h, v in self._hands.items()}

    @property
    def tripped(self) -> Trip | None:
        """The standing trip, from the command checks here or the wire process's state checks."""
        if self.supervisor.tripped is not None:
            return self.supervisor.tripped
        wire = self.link.get_trip(True)
        if wire is None:
            return None
        code, detail = wire
        return Trip(self._reasons[code - 1], detail, time.monotonic())

    def trip(self, reason: TripReason, detail: str) -> Trip:
        """Trip from outside (a signal, a controller exception): the wire process damps from its next tick."""
        t = self.supervisor.trip(reason, detail, time.monotonic())
        self._report_main_trip()
        return t

    def rearm(self, timeout: float = 5.0) -> None:
        """Clear a trip in both processes — for fault-injection runs against the simulator server only; on a robot a
        trip ends the session. Nothing is published again until the next ``send``."""
        with self._lock:
            self._seq += 1
            self.link.put_command(ACTIVE_NONE, self._seq)  # first: no command out, no watchdog to re-trip
        self.supervisor.clear()
        self.link.set_trip(False, 0, "")
        self.link.request_rearm()
        target = self.link.rearms
        end = time.monotonic() + timeout
        while self.link.rearms_done < target and time.monotonic() < end:
            time.sleep(0.001)
        self._deadline = None
        if self.link.rearms_done < target or self.link.get_trip(True) is not None:
            raise RobotConnectionError("the wire process did not clear its trip")

    def damp(self) -> None:
        """Switch to damping without a fault (the end of a run)."""
        self._put(ACTIVE_DAMPING, self.supervisor.damping())

    def hold(self, seconds: float) -> None:
        """Keep the current command for ``seconds`` (lock-step: step the server that long)."""
        if self.cfg.lockstep:
            active = self.link.active
            for _ in range(round(seconds / self.control_dt)):
                if not self._step_lockstep(active):
                    break  # no acknowledgement: the server is gone or paused; the command stays on the wire
        else:
            time.sleep(max(0.0, seconds))

    def close(self) -> None:
        """Stop the wire process and the reader. The robot keeps the last command it received: damping after a
        trip or a completed bring-up."""
        if self._closed:
            return
        self._closed = True
        self.link.request_stop()
        self._wire.join(timeout=5.0)
        if self._wire.is_alive():  # pragma: no cover - a wedged child
            self._wire.terminate()
            self._wire.join(timeout=2.0)
        self._stop.set()
        if self._reader_thread is not threading.current_thread():
            self._reader_thread.join(timeout=2.0)
        for cond in self._conditions:
            self._waitset.detach(cond)
        self._conditions.clear()
        if self.head_camera is not None:
            self.head_camera.close()

    def __enter__(self) -> RealG1:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ internals
    def _put(self, active: int, safe: SafeCommand) -> None:
        with self._lock:
            self._seq += 1
            seq = self._seq
        self.link.put_command(active, seq, safe.q, safe.dq, safe.tau, safe.kp, safe.kd, safe.hand_closure)
        if self.cfg.lockstep:
            self.link.request_kick()
            self._await_ack(seq)

    def _step_lockstep(self, active: int) -> bool:
        with self._lock:
            self._seq += 1
            seq = self._seq
        self.link.put_command(active, seq)
        self.link.request_kick()
        return self._await_ack(seq, stop_on_trip=False)

    def _await_ack(self, seq: int, stop_on_trip: bool = True) -> bool:
        """Wait until a LowState_ acknowledges lock-step command ``seq`` and the wire process has checked it (so a
        trip it causes is seen before the next command). False on a timeout (a stale trip unless tripped)."""
        end = time.monotonic() + self.cfg.lockstep_timeout
        with self._state_cv:
            ok = self._state_cv.wait_for(
                lambda: (
                    (self._state is not None and self._state.reserve[0] >= seq)
                    or (stop_on_trip and self.tripped is not None)
                ),
                self.cfg.lockstep_timeout,
            )
        while ok and self.link.state_seq < seq and not (stop_on_trip and self.tripped is not None):
            if time.monotonic() > end:
                ok = False
                break
            time.sleep(0.0001)
        if not ok and self.tripped is None:
            self.trip(
                TripReason.STALE_STATE,
                f"no LowState acknowledged lock-step command {seq} within {self.cfg.lockstep_timeout:.1f} s",
            )
        return ok

    def _report_main_trip(self) -> None:
        t = self.supervisor.tripped
        if t is not None and self.link.get_trip(False) is None:
            self.link.set_trip(False, self._reasons.index(t.reason) + 1, t.detail)
            self.link.request_kick()  # the damping command goes out now, not at the next tick

    def _check_tripped(self) -> None:
        if self.tripped is not None:
            self._raise_trip()

    def _raise_trip(self) -> None:
        t = self.tripped
        raise SafetyTripError(f"safety trip ({t}); the robot is in damping mode", t)

    def _no_state_message(self, waited: float | None = None) -> str:
        d = self.cfg.dds
        where = f"domain {d.domain}, interface {d.interface or 'default'}"
        after = f" within {waited:.1f} s" if waited is not None else " yet"
        return (
            f"no LowState on {TOPIC_LOWSTATE}{after} ({where}); is the robot (or `hero sim-server`) running "
            "on that domain and interface?"
        )

    def _pace(self) -> None:
        now = time.monotonic()
        if self._deadline is None or now > self._deadline + self.control_dt:
            if self._deadline is not None:
                self.stats.control_overruns += 1
            self._deadline = now + self.control_dt
        else:
            self._deadline += self.control_dt
        delay = self._deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)

    def _read_loop(self) -> None:
        from cyclonedds.util import duration

        while not self._stop.is_set():
            if self._waitset.wait(duration(milliseconds=20)) == 0:
                continue
            for msg in self._reader.take(N=16):
                if not isinstance(msg, LowState_):
                    continue
                now = time.monotonic()
                if self.cfg.verify_crc and not received_crc_ok(msg):
                    self.stats.crc_failures += 1
                    continue
                sample = parse_low_state(msg, now)
                with self._state_cv:
                    self._state = sample
                    self.stats.states += 1
                    self._state_cv.notify_all()
            for h, r in self._hand_readers.items():
                for msg in r.take(N=4):
                    if isinstance(msg, HandState_) and len(msg.motor_state) == NUM_HAND_MOTORS:
                        q_wire = np.array([m.q for m in msg.motor_state])
                        with self._lock:
                            self._hands[h] = q_wire[HAND_OURS_FROM_WIRE]
                            self.stats.hand_states[h.value] += 1
            if self.cfg.lockstep and self.tripped is not None:
                with self._state_cv:
                    self._state_cv.notify_all()
