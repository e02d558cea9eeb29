"""The simulated G1: 500 Hz physics, 50 Hz control, the real robot's PD, sensors as the real robot has them.

Honesty rule (issue 2 item 12): a controller drives the plant only through :meth:`Plant.send` (joint
targets, velocity targets, feed-forward torques, finger closure) and reads it only through
:meth:`Plant.read` (encoders and IMU). The ``true_*`` accessors exist for judging and for the
ground-truth estimator, never for a tracker.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from hero.errors import InvalidInputError
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.interface import JointCommand, Proprioception
from hero.robot.model import RobotModel
from hero.sim.scene import SceneConfig, build_scene

if TYPE_CHECKING:
    from hero.sim.twin import DigitalTwin


@dataclass(frozen=True)
class PushConfig:
    """A constant force on the pelvis (world frame, N) from ``start`` for ``duration`` seconds."""

    force: tuple[float, float, float] = (50.0, 0.0, 0.0)
    start: float = 1.0
    duration: float = 0.2

    def __post_init__(self) -> None:
        if not np.all(np.isfinite(self.force)) or self.start < 0 or self.duration < 0:
            raise InvalidInputError("push force must be finite, start and duration non-negative")


@dataclass(frozen=True)
class PlantConfig:
    scene: SceneConfig = field(default_factory=SceneConfig)
    control_decimation: int = 10  # 500 Hz physics / 50 Hz control (paper appendix, facts §1)
    control_delay_steps: int = 0  # commands reach the motors this many control steps late (0–2)
    joint_pos_noise: float = 0.0  # rad, std of encoder noise
    joint_vel_noise: float = 0.0  # rad/s
    gyro_noise: float = 0.0  # rad/s
    imu_tilt_noise: float = 0.0  # rad, std of roll/pitch noise
    push: PushConfig | None = None
    seed: int = 0
    twin: "DigitalTwin | None" = None  # hidden deviations of a 'real' robot (sim.twin); None: the nominal model

    def __post_init__(self) -> None:
        if not 0 <= self.control_delay_steps <= 2:
            raise InvalidInputError(f"control delay must be 0, 1 or 2 steps, got {self.control_delay_steps}")
        if self.control_decimation < 1:
            raise InvalidInputError("control decimation must be at least 1")
        for name in ("joint_pos_noise", "joint_vel_noise", "gyro_noise", "imu_tilt_noise"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise InvalidInputError(f"{name} must be a finite non-negative number, got {v}")


class Plant:
    """The MuJoCo G1 + Dex-3 behind the :class:`~hero.robot.interface.RobotInterface`."""

    def __init__(self, cfg: PlantConfig | None = None):
        self.cfg = cfg or PlantConfig()
        self.spec = build_scene(self.cfg.scene)
        if self.cfg.twin is not None:
            self.cfg.twin.modify_spec(self.spec)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self.robot = RobotModel(self.model)
        self.control_dt = self.model.opt.timestep * self.cfg.control_decimation
        self._kp = self.model.actuator_gainprm[:, 0].copy()
        self._kd = -self.model.actuator_biasprm[:, 2].copy()
        # actuators were added in BODY_JOINTS order, then left hand, then right hand (sim.scene)
        self._act_body = np.arange(g1.NUM_BODY_JOINTS)
        self._act_hand = {Hand.LEFT: np.arange(29, 36), Hand.RIGHT: np.arange(36, 43)}
        self._imu_site = self.model.site("imu_in_pelvis").id
        self._vel_limit = np.array([m.velocity for m in g1.BODY_MOTORS])
        self.reset()

    # ------------------------------------------------------------------ lifecycle
    def reset(self, q_body: np.ndarray | None = None) -> None:
        """Stand in the default pose (or ``q_body``), soles on the floor, feet centred on the origin."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.robot.standing_qpos(q_body)
        self.data.qpos[self.robot.hands[Hand.LEFT].qpos] = g1.hand_pose(Hand.LEFT, 0.0)
        self.data.qpos[self.robot.hands[Hand.RIGHT].qpos] = g1.hand_pose(Hand.RIGHT, 0.0)
        mujoco.mj_forward(self.model, self.data)
        self._rng = np.random.default_rng(self.cfg.seed)
        q0 = self.data.qpos[self.robot.body.qpos].copy()
        hold = JointCommand(q_target=q0)
        self._queue: deque[JointCommand] = deque([hold] * self.cfg.control_delay_steps)
        self._apply(hold)
        if self.cfg.twin is not None:  # its setpoint and encoders depend on the actuator force: settle it
            for _ in range(3):
                mujoco.mj_forward(self.model, self.data)
                self._apply(hold)
            mujoco.mj_forward(self.model, self.data)
        self.max_velocity_ratio = 0.0

    @property
    def time(self) -> float:
        return float(self.data.time)

    # ------------------------------------------------------------------ RobotInterface
    def read(self) -> Proprioception:
        """Encoders and IMU, with the configured noise."""
        d, r, c = self.data, self.robot, self.cfg
        q = d.qpos[r.body.qpos].copy()
        dq = d.qvel[r.body.dof].copy()
        quat = d.qpos[r.free_qpos + 3 : r.free_qpos + 7].copy()
        gyro = d.qvel[r.free_dof + 3 : r.free_dof + 6].copy()  # free-joint angular velocity is in the body frame
        if c.twin is not None:
            q = c.twin.encoder_reading(q, d.actuator_force[self._act_body])
        if c.joint_pos_noise:
            q += self._rng.normal(0, c.joint_pos_noise, q.shape)
        if c.joint_vel_noise:
            dq += self._rng.normal(0, c.joint_vel_noise, dq.shape)
        if c.gyro_noise:
            gyro += self._rng.normal(0, c.gyro_noise, 3)
        if c.imu_tilt_noise:
            dr, dp = self._rng.normal(0, c.imu_tilt_noise, 2)
            dq_tilt = np.array([1.0, dr / 2, dp / 2, 0.0])
            quat = _quat_mul(quat, dq_tilt / np.linalg.norm(dq_tilt))
        return Proprioception(
            time=self.time, q=q, dq=dq,
            q_hands={h: d.qpos[r.hands[h].qpos].copy() for h in Hand},
            quat_imu=quat, gyro=gyro,
        )

    def send(self, command: JointCommand) -> None:
        """Queue the command (control delay), apply the due one, and run one control period of physics."""
        self._queue.append(command)
        self._apply(self._queue.popleft())
        push = self.cfg.push
        body = self.robot.pelvis_body
        for _ in range(self.cfg.control_decimation):
            if push is not None:
                active = push.start <= self.data.time < push.start + push.duration
                self.data.xfrc_applied[body, :3] = push.force if active else 0.0
            mujoco.mj_step(self.model, self.data)
        ratio = np.max(np.abs(self.data.qvel[self.robot.body.dof]) / self._vel_limit)
        self.max_velocity_ratio = max(self.max_velocity_ratio, float(ratio))

    def _apply(self, cmd: JointCommand) -> None:
        kp, kd = self._kp, self._kd
        b = self._act_body
        self.data.ctrl[b] = cmd.q_target + (cmd.tau_ff + kd[b] * cmd.dq_target) / kp[b]
        if self.cfg.twin is not None:
            self.data.ctrl[b] = self.cfg.twin.motor_setpoint(self.data.ctrl[b], self.data.actuator_force[b])
        for h in Hand:
            self.data.ctrl[self._act_hand[h]] = g1.hand_pose(h, float(np.clip(cmd.hand_closure[h], 0.0, 1.0)))

    # ------------------------------------------------------------------ ground truth (judging only)
    def true_site_pose(self, site_id: int) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[site_id].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[site_id]
        return T

    def true_palm_pose(self, hand: Hand) -> np.ndarray:
        """T_world_palm from the simulator."""
        return self.true_site_pose(self.robot.palm_site[hand])

    def true_pelvis_pose(self) -> np.ndarray:
        """T_world_pelvis from the simulator."""
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[self.robot.pelvis_body].reshape(3, 3)
        T[:3, 3] = self.data.xpos[self.robot.pelvis_body]
        return T

    def true_qpos(self) -> np.ndarray:
        return self.data.qpos.copy()

    def fell(self) -> bool:
        """Pelvis below 0.30 m or tilted by more than ~53° (facts §7 'fall'; §5 termination |g_xy| > 0.8)."""
        z = self.data.xpos[self.robot.pelvis_body][2]
        R = self.data.xmat[self.robot.pelvis_body].reshape(3, 3)
        return bool(z < 0.30 or np.hypot(R[2, 0], R[2, 1]) > 0.8)


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])
