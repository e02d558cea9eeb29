"""``hero robot check``: the read-only first contact. It listens for a few seconds and reports what the robot
publishes — mode_machine, every joint against its range, the IMU, message rates, CRC failures, the hands — and
creates no writer at all, so it cannot command anything."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from hero.deploy.cdr import received_crc_ok
from hero.deploy.dds import TOPIC_HAND_STATE, TOPIC_LOWSTATE, TOPIC_SECONDARY_IMU, DdsConfig, participant, qos_history
from hero.deploy.remote import decode_remote
from hero.errors import InvalidInputError
from hero.robot import g1
from hero.robot.g1 import Hand

NEAR_LIMIT = 0.10  # rad: a joint this close to an end of its range is flagged
MODE_MACHINES = {0: "simulation (unitree_mujoco's Python bridge)", 4: "G1 23-DoF", 5: "G1 29-DoF", 6: "G1 29-DoF"}


@dataclass
class CheckReport:
    seconds: float
    domain: int
    interface: str | None
    states: int = 0
    crc_failures: int = 0
    ticks: list[int] = field(default_factory=list)
    mode_machine: int | None = None
    mode_pr: int | None = None
    q: np.ndarray | None = None
    dq: np.ndarray | None = None
    tau: np.ndarray | None = None
    temperature: np.ndarray | None = None
    motor_mode: np.ndarray | None = None
    quat: np.ndarray | None = None
    gyro: np.ndarray | None = None
    accel: np.ndarray | None = None
    buttons: frozenset[str] = frozenset()
    secondary_imu: int = 0
    hand_states: dict[str, int] = field(default_factory=lambda: {h.value: 0 for h in Hand})
    hand_q: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def rate_hz(self) -> float:
        return self.states / self.seconds if self.seconds > 0 else 0.0

    def to_dict(self) -> dict:
        lo, hi = _limits()
        out = {
            "seconds": self.seconds,
            "domain": self.domain,
            "interface": self.interface,
            "lowstate_count": self.states,
            "lowstate_rate_hz": round(self.rate_hz, 1),
            "crc_failures": self.crc_failures,
            "mode_machine": self.mode_machine,
            "mode_pr": self.mode_pr,
            "secondary_imu_count": self.secondary_imu,
            "hand_state_counts": self.hand_states,
            "buttons": sorted(self.buttons),
        }
        if self.q is not None:
            out["joints"] = [
                {
                    "name": n,
                    "q": float(self.q[i]),
                    "lower": float(lo[i]),
                    "upper": float(hi[i]),
                    "status": _joint_status(self.q[i], lo[i], hi[i]),
                    "dq": float(self.dq[i]),
                    "tau_est": float(self.tau[i]),
                    "temperature": int(self.temperature[i]),
                    "mode": int(self.motor_mode[i]),
                }
                for i, n in enumerate(g1.BODY_JOINTS)
            ]
            out["imu"] = {
                "quaternion_wxyz": self.quat.tolist(),
                "rpy_deg": np.degrees(_rpy(self.quat)).tolist(),
                "gyro": self.gyro.tolist(),
                "accel": self.accel.tolist(),
            }
        return out


def _limits() -> tuple[np.ndarray, np.ndarray]:
    from hero.robot.model import RobotModel

    r = RobotModel.load()
    return r.body_lower_limits, r.body_upper_limits


def _joint_status(q: float, lo: float, hi: float) -> str:
    if not math.isfinite(q):
        return "NOT FINITE"
    if q < lo or q > hi:
        return "OUT OF RANGE"
    if q - lo < NEAR_LIMIT or hi - q < NEAR_LIMIT:
        return "near limit"
    return "ok"


def _rpy(quat: np.ndarray) -> np.ndarray:
    from hero.geometry import matrix_from_quat, rpy_from_matrix

    n = float(np.linalg.norm(quat))
    return rpy_from_matrix(matrix_from_quat(quat / n)) if n > 0 else np.full(3, np.nan)


def listen(dds: DdsConfig, seconds: float = 3.0) -> CheckReport:
    """Read the robot's topics for ``seconds``; no writer is created."""
    from cyclonedds.idl import IdlStruct  # noqa: F401 - fail here, clearly, when cyclonedds is missing
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from hero.deploy.messages import HandState_, IMUState_, LowState_

    if not (math.isfinite(seconds) and 0.2 <= seconds <= 600):
        raise InvalidInputError(f"listen for 0.2–600 s, got {seconds}")
    dp = participant(dds)
    low = DataReader(dp, Topic(dp, TOPIC_LOWSTATE, LowState_), qos=qos_history(64))
    imu2 = DataReader(dp, Topic(dp, TOPIC_SECONDARY_IMU, IMUState_), qos=qos_history(64))
    hands = {h: DataReader(dp, Topic(dp, TOPIC_HAND_STATE[h.value], HandState_), qos=qos_history(32)) for h in Hand}
    rep = CheckReport(seconds=seconds, domain=dds.domain, interface=dds.interface)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for s in low.take(N=64):
            if not isinstance(s, LowState_):
                continue
            if not received_crc_ok(s):
                rep.crc_failures += 1
                continue
            rep.states += 1
            rep.ticks.append(int(s.tick))
            m = s.motor_state[: g1.NUM_BODY_JOINTS]
            rep.mode_machine, rep.mode_pr = int(s.mode_machine), int(s.mode_pr)
            rep.q, rep.dq = np.array([x.q for x in m]), np.array([x.dq for x in m])
            rep.tau = np.array([x.tau_est for x in m])
            rep.temperature = np.array([max(x.temperature) for x in m])
            rep.motor_mode = np.array([x.mode for x in m])
            imu = s.imu_state
            rep.quat, rep.gyro = np.array(imu.quaternion, float), np.array(imu.gyroscope, float)
            rep.accel = np.array(imu.accelerometer, float)
            rep.buttons = rep.buttons | decode_remote(s.wireless_remote).buttons
        rep.secondary_imu += sum(isinstance(x, IMUState_) for x in imu2.take(N=64))
        for h, r in hands.items():
            for x in r.take(N=32):
                if isinstance(x, HandState_):
                    rep.hand_states[h.value] += 1
                    rep.hand_q[h.value] = np.array([m.q for m in x.motor_state])
        time.sleep(0.002)
    return rep


def format_report(rep: CheckReport) -> str:
    where = f"domain {rep.domain}, interface {rep.interface or 'default'}"
    lines = [f"listened {rep.seconds:.1f} s on {where}; nothing was commanded"]
    lines.append(
        f"rt/lowstate: {rep.states} messages ({rep.rate_hz:.0f} Hz), {rep.crc_failures} CRC failures (dropped)"
    )
    if rep.states == 0:
        lines.append(
            "NO STATE: is the robot on, the cable in, and the interface right (robot subnet 192.168.123.0/24)?"
        )
        return "\n".join(lines)
    if len(rep.ticks) > 1:
        span = (rep.ticks[-1] - rep.ticks[0]) / 1000.0
        lines.append(f"tick: {rep.ticks[-1]} ms, advanced {span:.2f} s in {rep.seconds:.2f} s")
    lines.append(
        f"mode_machine {rep.mode_machine} ({MODE_MACHINES.get(rep.mode_machine, 'unknown')}), "
        f"mode_pr {rep.mode_pr} ({'PR' if rep.mode_pr == 0 else 'AB'})"
    )
    d = rep.to_dict()
    lines.append(f"{'joint':<28}{'q':>9}{'range':>20}  {'status':<13}{'dq':>8}{'tau':>8}{'temp':>6}{'mode':>5}")
    for j in d["joints"]:
        rng = f"[{j['lower']:+.2f}, {j['upper']:+.2f}]"
        lines.append(
            f"{j['name']:<28}{j['q']:>+9.3f}{rng:>20}  {j['status']:<13}{j['dq']:>+8.2f}{j['tau_est']:>+8.1f}"
            f"{j['temperature']:>6d}{j['mode']:>5d}"
        )
    imu = d["imu"]
    lines.append(
        "IMU: rpy "
        + " ".join(f"{v:+.1f}°" for v in imu["rpy_deg"])
        + ", gyro "
        + " ".join(f"{v:+.3f}" for v in imu["gyro"])
        + " rad/s, |accel| "
        + f"{np.linalg.norm(imu['accel']):.2f} m/s², |q| {np.linalg.norm(imu['quaternion_wxyz']):.4f}"
    )
    lines.append(f"rt/secondary_imu: {rep.secondary_imu} messages ({rep.secondary_imu / rep.seconds:.0f} Hz)")
    for h in Hand:
        n = rep.hand_states[h.value]
        q = rep.hand_q.get(h.value)
        tail = "" if q is None else " q " + " ".join(f"{v:+.2f}" for v in q)
        lines.append(f"{TOPIC_HAND_STATE[h.value]}: {n} messages ({n / rep.seconds:.0f} Hz){tail}")
    lines.append("remote buttons pressed: " + (", ".join(sorted(rep.buttons)) or "none"))
    bad = [j["name"] for j in d["joints"] if j["status"] in ("OUT OF RANGE", "NOT FINITE")]
    if bad:
        lines.append(
            "WARNING: " + ", ".join(bad) + " outside the model's range: check the calibration before any command"
        )
    return "\n".join(lines)
