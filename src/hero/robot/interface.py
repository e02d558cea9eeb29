"""The robot interface: what a controller may read and send, identical for the simulator and a real G1."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from hero.robot.g1 import NUM_BODY_JOINTS, Hand


@dataclass
class Proprioception:
    """What the real G1 reports at 50 Hz: encoders and the pelvis IMU (paper §3.1 lists these inputs)."""

    time: float
    q: np.ndarray  # (29,) joint positions, BODY_JOINTS order
    dq: np.ndarray  # (29,) joint velocities
    q_hands: dict[Hand, np.ndarray]  # (7,) finger positions per hand
    quat_imu: np.ndarray  # (4,) pelvis orientation w, x, y, z (yaw drifts on hardware; use roll/pitch)
    gyro: np.ndarray  # (3,) pelvis angular velocity in the pelvis frame
    accel: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) specific force in the pelvis frame, m/s²

    @property
    def projected_gravity(self) -> np.ndarray:
        """Unit gravity direction in the pelvis frame."""
        w, x, y, z = self.quat_imu / np.linalg.norm(self.quat_imu)
        # third row of R(q) is the world z-axis in body coordinates (R^T e_z), negated for gravity.
        return -np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])

    @property
    def roll_pitch(self) -> np.ndarray:
        w, x, y, z = self.quat_imu / np.linalg.norm(self.quat_imu)
        roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
        return np.array([roll, pitch])


@dataclass
class JointCommand:
    """One 50 Hz command, as the G1's low-level interface takes it: per-joint position target, velocity
    target and feed-forward torque; τ = kp(q* − q) + kd(q̇* − q̇) + τ_ff, clipped to the effort limit."""

    q_target: np.ndarray  # (29,)
    dq_target: np.ndarray = field(default_factory=lambda: np.zeros(NUM_BODY_JOINTS))
    tau_ff: np.ndarray = field(default_factory=lambda: np.zeros(NUM_BODY_JOINTS))
    hand_closure: dict[Hand, float] = field(default_factory=lambda: {Hand.LEFT: 0.0, Hand.RIGHT: 0.0})

    def __post_init__(self) -> None:
        for name in ("q_target", "dq_target", "tau_ff"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (NUM_BODY_JOINTS,):
                raise ValueError(f"{name} must have shape ({NUM_BODY_JOINTS},), got {v.shape}")
            if not np.all(np.isfinite(v)):
                raise ValueError(f"{name} contains NaN or infinite values")
            setattr(self, name, v)


class RobotInterface(Protocol):
    """Read state, send joint targets. The tracker and the HERO loop never know which robot this is.

    A robot with a head camera also has ``head_camera`` (a :class:`hero.robot.camera.Camera`)."""

    control_dt: float

    def read(self) -> Proprioception: ...

    def send(self, command: JointCommand) -> None:
        """Apply the command and advance one control period."""
        ...
