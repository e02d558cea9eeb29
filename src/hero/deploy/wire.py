"""The wire process: the 500 Hz LowCmd_ publisher and the state watchdog of a :class:`~hero.deploy.real_g1.RealG1`.

It runs in a process of its own so that nothing the controller computes (an IK solve, a replan, Python's GIL) can
delay a tick: it repeats the latest command with a fresh CRC every 2 ms, echoing ``mode_machine`` from LowState_;
it reads LowState_ itself and runs the supervisor's state checks on every sample (stop button, fall, limits, NaN)
and the staleness check on every tick; when anything trips — here or in the control process — it publishes the
damping command. If the control process dies it damps on its own. SIGINT is left to the control process (a Ctrl-C
reaches both); SIGTERM sent to this process alone damps for ``damping_seconds`` and exits.

The two processes share one block of memory (:class:`SharedLink`): the command and its lock-step number, written
by the control process under a sequence lock; trips, counters and the time of every write, by this one.
"""

from __future__ import annotations

import logging
import os
import signal
import time
from dataclasses import dataclass

import numpy as np

from hero.robot import g1
from hero.robot.g1 import Hand

log = logging.getLogger("hero.deploy.wire")

N = g1.NUM_BODY_JOINTS
DETAIL_BYTES = 300
RING = 1 << 19  # write times kept: 17 min at 500 Hz
# header slots (int64)
(
    _VERSION,
    _SEQ,
    _ACTIVE,
    _TRIP_MAIN,
    _TRIP_WIRE,
    _WRITES,
    _OVERRUNS,
    _RING_POS,
    _STATES,
    _CRC_FAIL,
    _STOP,
    _KICKS,
    _REARM,
    _STATE_SEQ,
    _REARM_ACK,
    _KICK_REQ,
    _ARR_POS,
    _HEADER,
) = range(18)
# float slots
_Q, _DQ, _TAU, _KP, _KD = (slice(i * N, (i + 1) * N) for i in range(5))
_HANDS = slice(5 * N, 5 * N + 2)
_FLOATS = 5 * N + 2
ACTIVE_NONE, ACTIVE_COMMAND, ACTIVE_DAMPING = 0, 1, 2


@dataclass
class WireCommand:
    active: int
    seq: int
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    hand_closure: dict[Hand, float]


class SharedLink:
    """Memory shared by the control process and the wire process (module docstring)."""

    def __init__(self, ctx):
        self._h = ctx.RawArray("q", _HEADER)
        self._f = ctx.RawArray("d", _FLOATS)
        self._detail = ctx.RawArray("c", 2 * DETAIL_BYTES)
        self._ring = ctx.RawArray("d", RING)
        self._arr_t = ctx.RawArray("d", RING)  # arrival time of each LowState_ at the wire process
        self._arr_c = ctx.RawArray("q", RING)  # its reserve[1]: the last LowCmd_ counter its sender had received
        self.ready = ctx.Event()
        self._views()

    def _views(self) -> None:
        self.h = np.frombuffer(self._h, dtype=np.int64)
        self.f = np.frombuffer(self._f, dtype=np.float64)
        self.ring = np.frombuffer(self._ring, dtype=np.float64)
        self.arr_t = np.frombuffer(self._arr_t, dtype=np.float64)
        self.arr_c = np.frombuffer(self._arr_c, dtype=np.int64)

    def __getstate__(self):
        return {k: v for k, v in self.__dict__.items() if k not in ("h", "f", "ring", "arr_t", "arr_c")}

    def request_kick(self) -> None:
        """Publish the current command now, not at the next tick (lock-step steps, trips)."""
        self.h[_KICK_REQ] += 1

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._views()

    # ------------------------------------------------------------------ command (control process writes)
    def put_command(
        self,
        active: int,
        seq: int,
        q=None,
        dq=None,
        tau=None,
        kp=None,
        kd=None,
        hand_closure: dict[Hand, float] | None = None,
    ) -> None:
        h, f = self.h, self.f
        h[_VERSION] += 1  # odd: being written
        if active == ACTIVE_COMMAND:
            f[_Q], f[_DQ], f[_TAU], f[_KP], f[_KD] = q, dq, tau, kp, kd
        if hand_closure is not None:
            f[_HANDS] = [hand_closure[Hand.LEFT], hand_closure[Hand.RIGHT]]
        h[_SEQ], h[_ACTIVE] = seq, active
        h[_VERSION] += 1

    def get_command(self) -> WireCommand:
        """The command as last written; damping if a write never completes (its writer died mid-write)."""
        h, f = self.h, self.f
        give_up = time.monotonic() + 0.005
        while True:
            v = int(h[_VERSION])
            if v % 2 == 0:
                out = WireCommand(
                    int(h[_ACTIVE]),
                    int(h[_SEQ]),
                    f[_Q].copy(),
                    f[_DQ].copy(),
                    f[_TAU].copy(),
                    f[_KP].copy(),
                    f[_KD].copy(),
                    {Hand.LEFT: float(f[_HANDS][0]), Hand.RIGHT: float(f[_HANDS][1])},
                )
                if int(h[_VERSION]) == v:
                    return out
            if time.monotonic() > give_up:
                return WireCommand(
                    ACTIVE_DAMPING, int(h[_SEQ]), *(np.zeros(N) for _ in range(5)), {Hand.LEFT: 0.0, Hand.RIGHT: 0.0}
                )
            time.sleep(0)

    # ------------------------------------------------------------------ trips (each process its own slot)
    def set_trip(self, wire: bool, code: int, detail: str) -> None:
        slot = 1 if wire else 0
        raw = detail.encode("utf-8", "replace")[: DETAIL_BYTES - 1]
        self._detail[slot * DETAIL_BYTES : (slot + 1) * DETAIL_BYTES] = raw.ljust(DETAIL_BYTES, b"\0")
        self.h[_TRIP_WIRE if wire else _TRIP_MAIN] = code

    def get_trip(self, wire: bool) -> tuple[int, str] | None:
        code = int(self.h[_TRIP_WIRE if wire else _TRIP_MAIN])
        if code == 0:
            return None
        slot = 1 if wire else 0
        return code, bytes(self._detail[slot * DETAIL_BYTES : (slot + 1) * DETAIL_BYTES]).split(b"\0")[0].decode()

    # ------------------------------------------------------------------ counters
    @property
    def active(self) -> int:
        return int(self.h[_ACTIVE])

    @property
    def writes(self) -> int:
        return int(self.h[_WRITES])

    @property
    def overruns(self) -> int:
        return int(self.h[_OVERRUNS])

    @property
    def states_seen(self) -> int:
        return int(self.h[_STATES])

    @property
    def crc_failures(self) -> int:
        return int(self.h[_CRC_FAIL])

    def write_times(self) -> np.ndarray:
        """Monotonic times of the LowCmd_ writes, oldest first (the last RING of them)."""
        return _unroll(self.ring, int(self.h[_RING_POS]))

    def arrivals(self) -> tuple[np.ndarray, np.ndarray]:
        """(arrival time, reserve[1]) of every LowState_ the wire process took, oldest first (the last RING)."""
        n = int(self.h[_ARR_POS])
        return _unroll(self.arr_t, n), _unroll(self.arr_c, n)

    def request_stop(self) -> None:
        self.h[_STOP] = 1

    def request_rearm(self) -> None:
        self.h[_REARM] += 1

    @property
    def state_seq(self) -> int:
        """reserve[0] of the last LowState_ the watchdog has checked (lock-step: the last acknowledged step)."""
        return int(self.h[_STATE_SEQ])

    @property
    def rearms(self) -> int:
        return int(self.h[_REARM])

    @property
    def rearms_done(self) -> int:
        return int(self.h[_REARM_ACK])


def _unroll(ring: np.ndarray, n: int) -> np.ndarray:
    if n <= RING:
        return ring[:n].copy()
    k = n % RING
    return np.concatenate([ring[k:], ring[:k]])


def run_wire(link: SharedLink, cfg, parent_pid: int) -> None:
    """The wire process's main (spawned by RealG1). ``cfg``: the RealG1Config."""
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from hero.deploy.cdr import encode_signed, received_crc_ok
    from hero.deploy.dds import TOPIC_HAND_CMD, TOPIC_LOWCMD, TOPIC_LOWSTATE, participant, qos_history, write_bytes
    from hero.deploy.messages import NUM_HAND_MOTORS, HandCmd_, LowCmd_, LowState_, MotorCmd_
    from hero.deploy.remote import decode_remote
    from hero.deploy.safety import MotorLimits, SafetySupervisor, TripReason
    from hero.kinematics.fk import Kinematics

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    terminated = {"at": None}
    signal.signal(signal.SIGTERM, lambda *_: terminated.__setitem__("at", terminated["at"] or time.monotonic()))
    logging.basicConfig(level=logging.WARNING, format="hero wire: %(message)s")
    set_realtime_priority(cfg.rt_priority)

    limits = MotorLimits.from_model(cfg.model_file)
    sup = SafetySupervisor(cfg.safety, limits, cfg.control_dt, Kinematics())
    reasons = list(TripReason)
    dp = participant(cfg.dds)
    reader = DataReader(dp, Topic(dp, TOPIC_LOWSTATE, LowState_), qos=qos_history(16))
    writer = DataWriter(dp, Topic(dp, TOPIC_LOWCMD, LowCmd_))
    hand_writers = {h: DataWriter(dp, Topic(dp, TOPIC_HAND_CMD[h.value], HandCmd_)) for h in Hand}
    msg = LowCmd_()
    hand_msgs = {h: HandCmd_(motor_cmd=[MotorCmd_() for _ in range(NUM_HAND_MOTORS)]) for h in Hand}
    h = link.h
    link.ready.set()

    from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet

    waitset = WaitSet(dp)
    waitset.attach(ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any))
    st = {"mode_machine": None, "last": None}
    damping = sup.damping()
    period = cfg.publish_dt
    nxt = time.monotonic()
    tick = 0
    counter = 0
    reported = False
    composed_version = -1
    rearmed = link.rearms
    kicks_seen = int(h[_KICK_REQ])

    def take_states() -> None:
        """Every LowState_ as it arrives: CRC, the watchdog (while a command is out: not when damping, the robot
        is meant to sink then; not before the first command, the bring-up checks the start), its arrival."""
        nonlocal reported
        watch = link.active == ACTIVE_COMMAND
        for s in reader.take(N=16):
            if not isinstance(s, LowState_):
                continue
            t = time.monotonic()
            if cfg.verify_crc and not received_crc_ok(s):
                h[_CRC_FAIL] += 1
                continue
            k = int(h[_ARR_POS])
            link.arr_t[k % RING], link.arr_c[k % RING] = t, int(s.reserve[1])
            h[_ARR_POS] = k + 1
            if watch:
                m = s.motor_state[:N]
                sup.check_state(
                    np.array([x.q for x in m]),
                    np.array([x.dq for x in m]),
                    np.array(s.imu_state.quaternion, float),
                    decode_remote(s.wireless_remote).buttons,
                    t,
                )
            st["mode_machine"], st["last"] = int(s.mode_machine), t
            h[_STATES] += 1
            if sup.tripped is not None and not reported:
                link.set_trip(True, reasons.index(sup.tripped.reason) + 1, sup.tripped.detail)
                reported = True
            h[_STATE_SEQ] = int(s.reserve[0])  # after the trip is visible: lock-step sends wait for this

    while True:
        # ---- until the next tick: states as they arrive; a kick (lock-step step, trip) publishes at once
        nxt += period
        kicked = False
        while True:
            was_tripped = sup.tripped is not None
            take_states()
            if int(h[_KICK_REQ]) != kicks_seen or (sup.tripped is not None and not was_tripped):
                kicks_seen = int(h[_KICK_REQ])
                kicked = True
                h[_KICKS] += 1
                break
            remaining = nxt - time.monotonic()
            if remaining <= 0:
                break
            waitset.wait(int(min(remaining, 0.0005) * 1e9))
        now = time.monotonic()
        if kicked:
            nxt -= period  # an extra write; the schedule stays
        elif now - nxt > period:
            h[_OVERRUNS] += 1
            nxt = now
        if h[_STOP]:
            return
        if link.rearms != rearmed:  # simulator fault benchmarks only (RealG1.rearm)
            rearmed = link.rearms
            sup.clear()
            link.set_trip(True, 0, "")
            reported = False
            composed_version = -1
            h[_REARM_ACK] = rearmed
        mode_machine, last_state = st["mode_machine"], st["last"]
        cmd = link.get_command()
        if last_state is not None and cmd.active != ACTIVE_NONE and not cfg.lockstep:
            sup.check_age(now - last_state, now)
        if os.getppid() != parent_pid:
            sup.trip(TripReason.SIGNAL, "the control process ended", now)
        if terminated["at"] is not None:
            sup.trip(TripReason.SIGNAL, "SIGTERM to the wire process", now)
        if sup.tripped is not None and not reported:
            link.set_trip(True, reasons.index(sup.tripped.reason) + 1, sup.tripped.detail)
            reported = True
        main_trip = link.get_trip(False)
        if mode_machine is None or cmd.active == ACTIVE_NONE and sup.tripped is None and main_trip is None:
            continue  # nothing to publish before a state and a first command
        damp = cmd.active == ACTIVE_DAMPING or sup.tripped is not None or main_trip is not None
        # ---- compose (only when the command changed) and write
        version = -2 if damp else int(h[_VERSION])
        if version != composed_version:
            src = damping if damp else cmd
            _compose(
                msg,
                hand_msgs,
                src.q,
                src.dq,
                src.tau,
                src.kp,
                src.kd,
                damping.hand_closure if damp else cmd.hand_closure,
                damp,
            )
            composed_version = version
        tick += 1
        if kicked or tick % cfg.hand_publish_every == 0:
            for hand in Hand:
                hand_msgs[hand].reserve[0] = cmd.seq
                hand_writers[hand].write(hand_msgs[hand])
        counter = (counter + 1) & 0xFFFFFFFF
        msg.mode_machine = mode_machine
        msg.reserve[0], msg.reserve[1] = cmd.seq, counter
        write_bytes(writer, encode_signed(msg))
        pos = int(h[_RING_POS])
        link.ring[pos % RING] = time.monotonic()
        h[_RING_POS] = pos + 1
        h[_WRITES] += 1
        if terminated["at"] is not None and now - terminated["at"] > cfg.safety.damping_seconds:
            return


def set_realtime_priority(priority: int | None) -> bool:
    """Run this process under SCHED_FIFO at ``priority`` (a real-time control PC's setting); False, with a warning,
    where the system does not allow it."""
    if priority is None:
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, PermissionError, OSError) as exc:
        log.warning("real-time priority %d refused (%s); running at normal priority", priority, exc)
        return False
    return True


def _compose(msg, hand_msgs, q, dq, tau, kp, kd, closure: dict[Hand, float], damping: bool) -> None:
    from hero.deploy.real_g1 import HAND_MODE_STATUS, HAND_WIRE_FROM_OURS, MODE_PR, MOTOR_ENABLE

    q, dq, tau, kp, kd = (np.asarray(a, float).tolist() for a in (q, dq, tau, kp, kd))
    for i in range(N):
        m = msg.motor_cmd[i]
        m.mode, m.q, m.dq, m.tau, m.kp, m.kd = MOTOR_ENABLE, q[i], dq[i], tau[i], kp[i], kd[i]
    msg.mode_pr = MODE_PR
    for hand in Hand:
        target = g1.hand_pose(hand, min(max(closure[hand], 0.0), 1.0))[HAND_WIRE_FROM_OURS]
        for k, m in enumerate(hand_msgs[hand].motor_cmd):
            m.mode = (k & 0x0F) | (HAND_MODE_STATUS << 4)
            m.q, m.dq, m.tau, m.kp, m.kd = float(target[k]), 0.0, 0.0, (0.0 if damping else g1.HAND_KP), g1.HAND_KD
