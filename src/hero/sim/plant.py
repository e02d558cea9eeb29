"""The simulated G1: 500 Hz physics, 50 Hz control, the real robot's PD, sensors as the real robot has them.

A controller drives the plant only through :meth:`Plant.send` (joint targets, velocity targets, feed-forward
torques, finger closure) and reads it only through :meth:`Plant.read` (encoders and IMU) and its head camera
(:attr:`Plant.head_camera`, colour and depth). Everything else the simulator knows — poses, the model, contacts,
segmentation — is behind :attr:`Plant.privileged` (``hero.sim.privileged``), for judges, teachers and named
oracles only.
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
from hero.sim.imu import ImuConfig, ImuModel
from hero.sim.privileged import PrivilegedState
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
    control_decimation: int = 10  # 500 Hz physics / 50 Hz control (paper appendix "Policy Training")
    control_delay_steps: int = 0  # commands reach the motors this many control steps late (0–2)
    joint_pos_noise: float = 0.0  # rad, std of encoder noise
    joint_vel_noise: float = 0.0  # rad/s
    # the pelvis IMU's errors (sim.imu); None: ideal on the nominal robot, the realistic model on a twin
    imu: ImuConfig | None = None
    push: PushConfig | None = None
    seed: int = 0
    twin: DigitalTwin | None = None  # hidden deviations of a 'real' robot (sim.twin); None: the nominal model

    def __post_init__(self) -> None:
        if not 0 <= self.control_delay_steps <= 2:
            raise InvalidInputError(f"control delay must be 0, 1 or 2 steps, got {self.control_delay_steps}")
        if self.control_decimation < 1:
            raise InvalidInputError("control decimation must be at least 1")
        for name in ("joint_pos_noise", "joint_vel_noise"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise InvalidInputError(f"{name} must be a finite non-negative number, got {v}")


class Plant:
    """The MuJoCo G1 + Dex-3 behind the :class:`~hero.robot.interface.RobotInterface`."""

    def __init__(self, cfg: PlantConfig | None = None):
        self.cfg = cfg or PlantConfig()
        spec = build_scene(self.cfg.scene)
        if self.cfg.twin is not None:
            self.cfg.twin.modify_spec(spec)
        self._model = spec.compile()
        self._data = mujoco.MjData(self._model)
        self._robot = RobotModel(self._model)
        self.privileged = PrivilegedState(self)
        self.control_dt = self._model.opt.timestep * self.cfg.control_decimation
        self._kp = self._model.actuator_gainprm[:, 0].copy()
        self._kd = -self._model.actuator_biasprm[:, 2].copy()
        # actuators were added in BODY_JOINTS order, then left hand, then right hand (sim.scene)
        self._act_body = np.arange(g1.NUM_BODY_JOINTS)
        self._act_hand = {Hand.LEFT: np.arange(29, 36), Hand.RIGHT: np.arange(36, 43)}
        m = self._model
        # the pelvis IMU's gyro and accelerometer (the model file's sensors on site imu_in_pelvis)
        self._gyro_adr = m.sensor_adr[m.sensor("imu-pelvis-angular-velocity").id]
        self._accel_adr = m.sensor_adr[m.sensor("imu-pelvis-linear-acceleration").id]
        self._vel_limit = np.array([mot.velocity for mot in g1.BODY_MOTORS])
        imu = (
            self.cfg.imu
            if self.cfg.imu is not None
            else (ImuConfig() if self.cfg.twin is not None else ImuConfig.ideal())
        )
        self._imu_cfg = imu
        self._camera = None
        self.reset()

    # ------------------------------------------------------------------ lifecycle
    def reset(self, q_body: np.ndarray | None = None) -> None:
        """Stand in the default pose (or ``q_body``), soles flat on the floor, the ankles centred on the origin."""
        m, d = self._model, self._data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self._robot.standing_qpos(q_body)
        d.qpos[self._robot.hands[Hand.LEFT].qpos] = g1.hand_pose(Hand.LEFT, 0.0)
        d.qpos[self._robot.hands[Hand.RIGHT].qpos] = g1.hand_pose(Hand.RIGHT, 0.0)
        mujoco.mj_forward(m, d)
        self._rng = np.random.default_rng(self.cfg.seed)
        self._imu = ImuModel(self._imu_cfg, np.random.default_rng([self.cfg.seed, 1]))
        q0 = d.qpos[self._robot.body.qpos].copy()
        hold = JointCommand(q_target=q0)
        self._queue: deque[JointCommand] = deque([hold] * self.cfg.control_delay_steps)
        self._apply(hold)
        if self.cfg.twin is not None:  # its setpoint and encoders depend on the actuator force: settle it
            for _ in range(3):
                mujoco.mj_forward(m, d)
                self._apply(hold)
            mujoco.mj_forward(m, d)
        self._max_velocity_ratio = 0.0

    @property
    def time(self) -> float:
        return float(self._data.time)

    @property
    def head_camera(self):
        """The head RGB-D camera (``hero.sim.camera.HeadCamera``; the scene needs a ``HeadCameraMount``)."""
        if self._camera is None:
            from hero.sim.camera import HeadCamera, HeadCameraConfig, HeadCameraMount

            mount = next((b for b in self.cfg.scene.builders if isinstance(b, HeadCameraMount)), None)
            cfg = mount.cfg if mount is not None else HeadCameraConfig()
            self._camera = HeadCamera(self._model, self._data, cfg)
        return self._camera

    def close(self) -> None:
        """Free the camera's GL context (also done at garbage collection, where EGL may already be gone)."""
        if self._camera is not None:
            self._camera.close()
            self._camera = None

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ RobotInterface
    def read(self) -> Proprioception:
        """Encoders and IMU, with the configured noise."""
        d, r, c = self._data, self._robot, self.cfg
        q = d.qpos[r.body.qpos].copy()
        dq = d.qvel[r.body.dof].copy()
        quat = d.qpos[r.free_qpos + 3 : r.free_qpos + 7].copy()
        gyro = d.sensordata[self._gyro_adr : self._gyro_adr + 3].copy()
        accel = d.sensordata[self._accel_adr : self._accel_adr + 3].copy()
        quat, gyro, accel = self._imu.measure(float(d.time), quat, gyro, accel)
        if c.twin is not None:
            q = c.twin.encoder_reading(q, d.actuator_force[self._act_body])
        if c.joint_pos_noise:
            q += self._rng.normal(0, c.joint_pos_noise, q.shape)
        if c.joint_vel_noise:
            dq += self._rng.normal(0, c.joint_vel_noise, dq.shape)
        return Proprioception(
            time=self.time,
            q=q,
            dq=dq,
            q_hands={h: d.qpos[r.hands[h].qpos].copy() for h in Hand},
            quat_imu=quat,
            gyro=gyro,
            accel=accel,
        )

    def send(self, command: JointCommand) -> None:
        """Queue the command (control delay), apply the due one, and run one control period of physics."""
        self._queue.append(command)
        self._apply(self._queue.popleft())
        push = self.cfg.push
        body = self._robot.pelvis_body
        m, d = self._model, self._data
        for _ in range(self.cfg.control_decimation):
            if push is not None:
                active = push.start <= d.time < push.start + push.duration
                d.xfrc_applied[body, :3] = push.force if active else 0.0
            mujoco.mj_step(m, d)
        ratio = np.max(np.abs(d.qvel[self._robot.body.dof]) / self._vel_limit)
        self._max_velocity_ratio = max(self._max_velocity_ratio, float(ratio))

    def _apply(self, cmd: JointCommand) -> None:
        kp, kd, d = self._kp, self._kd, self._data
        b = self._act_body
        d.ctrl[b] = cmd.q_target + (cmd.tau_ff + kd[b] * cmd.dq_target) / kp[b]
        if self.cfg.twin is not None:
            d.ctrl[b] = self.cfg.twin.motor_setpoint(d.ctrl[b], d.actuator_force[b])
        for h in Hand:
            d.ctrl[self._act_hand[h]] = g1.hand_pose(h, float(np.clip(cmd.hand_closure[h], 0.0, 1.0)))
