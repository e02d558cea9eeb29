"""The lower-body balance layer shared by the whole-body controller and the PD baseline.

Each 50 Hz step it
1. estimates the floating-base state with both feet planted: pelvis tilt from the IMU, heading from the
   odometry estimate, pelvis position and velocity from leg kinematics to the soles fixed at reset;
2. solves the legs (6 joints each) so the pelvis sits at the reference pose ref.T_heading_pelvis with the
   pelvis height replaced by h_t = ref.base_height;
3. runs a PD on the centre of mass (towards the centre of mass of the desired whole-body configuration,
   kept inside the support polygon) and turns the desired CoM acceleration into a desired net wrench;
4. distributes that wrench over the two feet (ContactWrenchSolver) and returns the contact-aware gravity
   compensation τ = g(q) − J_cᵀ f at the measured configuration as feed-forward torque.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hero.errors import InvalidInputError
from hero.geometry.rotations import matrix_from_quat
from hero.planning.trajectory import ReferencePoint
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.interface import Proprioception
from hero.robot.model import RobotModel
from hero.control.contact import ContactConfig, ContactWrenchSolver
from hero.control.stance import StanceModel, flat_sole_poses, yaw_of, yaw_rotation

GRAVITY = 9.81


@dataclass(frozen=True)
class BalanceConfig:
    """Gains of the centre-of-mass controller and limits of the leg targets."""

    com_kp: float = 30.0  # 1/s², horizontal CoM stiffness per unit mass (closed-loop ω ≈ 5.5 rad/s)
    com_kd: float = 9.0  # 1/s, horizontal CoM damping per unit mass
    com_kp_z: float = 20.0  # 1/s², vertical
    com_kd_z: float = 6.0  # 1/s, vertical
    max_com_accel: float = 4.0  # m/s², horizontal clip of the commanded CoM acceleration
    angular_kd: float = 4.0  # N·m·s/rad, damping of the pelvis angular velocity in the net moment
    support_margin: float = 0.03  # m, the CoM target is kept this far inside the support rectangle
    max_leg_velocity: float = 2.0  # rad/s, clip of the leg velocity targets (finite differences)
    contact: ContactConfig = field(default_factory=ContactConfig)

    def __post_init__(self) -> None:
        checks = [
            ("com_kp", 0.0, 400.0), ("com_kd", 0.0, 100.0), ("com_kp_z", 0.0, 400.0), ("com_kd_z", 0.0, 100.0),
            ("max_com_accel", 0.0, 20.0), ("angular_kd", 0.0, 100.0), ("support_margin", 0.0, 0.08),
            ("max_leg_velocity", 0.0, 20.0),
        ]
        for name, lo, hi in checks:
            v = getattr(self, name)
            if not (np.isfinite(v) and lo <= v <= hi):
                raise InvalidInputError(f"balance {name} must lie in [{lo}, {hi}], got {v}")


@dataclass(frozen=True)
class BalanceOutput:
    """What the balance layer hands to a tracker for one step."""

    q_legs: np.ndarray  # (12,) leg joint targets
    dq_legs: np.ndarray  # (12,) leg joint velocity targets
    tau_gravity: np.ndarray  # (29,) contact-aware gravity compensation + active balance at the measured state
    com: np.ndarray  # (3,) estimated centre of mass, heading frame
    com_velocity: np.ndarray  # (3,)
    com_target: np.ndarray  # (3,)
    T_heading_pelvis_estimate: np.ndarray  # (4, 4) planted-feet estimate of the pelvis pose
    foot_wrenches: dict[Hand, np.ndarray]  # [f; m] per foot, heading-frame axes


class BalanceLayer:
    """Planted-feet balance: leg targets for the reference pelvis pose plus feed-forward torques."""

    def __init__(self, cfg: BalanceConfig | None = None, robot: RobotModel | None = None, control_dt: float = 0.02):
        self.cfg = cfg or BalanceConfig()
        if not 1e-4 <= control_dt <= 0.1:
            raise InvalidInputError(f"control_dt must lie in [1e-4, 0.1] s, got {control_dt}")
        self.dt = control_dt
        self.stance = StanceModel(robot)
        self.robot = self.stance.robot
        self.contacts = ContactWrenchSolver(self.cfg.contact)
        self._effort = np.array([m.effort for m in g1.BODY_MOTORS])
        self.soles: dict[Hand, np.ndarray] | None = None
        self._q_desired = g1.default_body_pose()
        self._q_legs_prev: np.ndarray | None = None

    # ------------------------------------------------------------------ lifecycle
    def reset(self, obs: Proprioception, T_heading_pelvis: np.ndarray | None = None) -> None:
        """Fix the sole poses (flat on the floor) from the first observation and the odometry estimate.

        Without an estimate the pelvis is placed as the nominal standing model puts it for the measured joints
        (soles centred on the heading origin: world == heading at t = 0)."""
        if T_heading_pelvis is None:
            T_heading_pelvis = np.eye(4)
            T_heading_pelvis[:3, 3] = self.robot.standing_qpos(obs.q)[self.robot.free_qpos : self.robot.free_qpos + 3]
        T_heading_pelvis = np.asarray(T_heading_pelvis, dtype=float)
        self.stance.set_configuration(self._pelvis_pose_guess(obs, T_heading_pelvis), obs.q, obs.q_hands)
        self.soles = flat_sole_poses(self.stance)
        self._q_desired = np.array(obs.q, dtype=float)
        self._q_legs_prev = None

    def support_center(self) -> np.ndarray:
        self._require_reset()
        return np.mean([self.soles[h][:3, 3] for h in Hand], axis=0)

    def _require_reset(self) -> None:
        if self.soles is None:
            raise InvalidInputError("the balance layer must be reset with a first observation before stepping")

    # ------------------------------------------------------------------ estimation
    @staticmethod
    def _pelvis_pose_guess(obs: Proprioception, T_heading_pelvis: np.ndarray) -> np.ndarray:
        """IMU tilt with the odometry's heading (IMU yaw drifts on hardware, paper §3.1) at the odometry's
        position."""
        R_imu = matrix_from_quat(obs.quat_imu)
        R = yaw_rotation(yaw_of(T_heading_pelvis[:3, :3]) - yaw_of(R_imu)) @ R_imu
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = T_heading_pelvis[:3, 3]
        return T

    def _estimate_state(self, obs: Proprioception, T_heading_pelvis: np.ndarray) -> np.ndarray:
        """Place the model at the measured state; return qvel (nv). Pelvis position and linear velocity
        come from the legs, with both soles fixed at their reset poses."""
        st, r = self.stance, self.robot
        T = self._pelvis_pose_guess(obs, T_heading_pelvis)
        T[:3, 3] = 0.0
        st.set_configuration(T, obs.q, obs.q_hands)
        T[:3, 3] = np.mean([self.soles[h][:3, 3] - st.data.site_xpos[r.sole_site[h]] for h in Hand], axis=0)
        st.set_configuration(T, obs.q, obs.q_hands)
        qvel = np.zeros(st.model.nv)
        qvel[r.free_dof + 3 : r.free_dof + 6] = obs.gyro
        qvel[r.body.dof] = obs.dq
        # sole velocity = v_base + J_rest·qvel_rest = 0 for both feet (free-joint translation columns are I)
        v = [-(st.site_jacobian(r.sole_site[h])[:3] @ qvel) for h in Hand]
        qvel[r.free_dof : r.free_dof + 3] = np.mean(v, axis=0)
        return qvel

    # ------------------------------------------------------------------ step
    def desired_pelvis_pose(self, ref: ReferencePoint) -> np.ndarray:
        """The reference pelvis pose with its height set to h_t (height above the floor z = 0)."""
        T = np.array(ref.T_heading_pelvis, dtype=float)
        T[2, 3] = ref.base_height
        return T

    def step(
        self, obs: Proprioception, ref: ReferencePoint, T_heading_pelvis: np.ndarray, q_upper_desired: np.ndarray
    ) -> BalanceOutput:
        """Leg targets and feed-forward torques for one control step (see the module docstring)."""
        self._require_reset()
        cfg, st, r = self.cfg, self.stance, self.robot
        # 1. desired whole-body configuration and its centre of mass
        q_des = self._q_desired.copy()
        q_des[12:] = q_upper_desired
        q_des, _ = st.solve_legs(self.desired_pelvis_pose(ref), self.soles, q_des)
        self._q_desired = q_des
        com_target = st.com()
        lo, hi = self._support_box()
        com_target[:2] = np.clip(com_target[:2], lo, hi)
        q_legs = q_des[:12].copy()
        if self._q_legs_prev is None:
            dq_legs = np.zeros(12)
        else:
            v = cfg.max_leg_velocity
            dq_legs = np.clip((q_legs - self._q_legs_prev) / self.dt, -v, v)
        self._q_legs_prev = q_legs
        # 2. measured state
        qvel = self._estimate_state(obs, T_heading_pelvis)
        com = st.com()
        com_vel = st.com_jacobian() @ qvel
        # 3. centre-of-mass PD → desired net wrench about the CoM
        acc = np.empty(3)
        acc[:2] = -cfg.com_kp * (com[:2] - com_target[:2]) - cfg.com_kd * com_vel[:2]
        acc_norm = float(np.linalg.norm(acc[:2]))
        if acc_norm > cfg.max_com_accel:
            acc[:2] *= cfg.max_com_accel / acc_norm
        acc[2] = -cfg.com_kp_z * (com[2] - com_target[2]) - cfg.com_kd_z * com_vel[2]
        omega_world = st.T_heading_pelvis[:3, :3] @ obs.gyro
        desired = np.concatenate([st.mass * (acc + [0.0, 0.0, GRAVITY]), -cfg.angular_kd * omega_world])
        wrenches = self.contacts.solve(desired, com, self.soles)
        # 4. contact-aware gravity compensation at the measured configuration
        tau = st.gravity()
        for h in Hand:
            J = st.site_jacobian(r.sole_site[h])
            tau -= J.T @ wrenches[h]
        tau_body = np.clip(tau[r.body.dof], -self._effort, self._effort)
        return BalanceOutput(
            q_legs=q_legs, dq_legs=dq_legs, tau_gravity=tau_body, com=com, com_velocity=com_vel,
            com_target=com_target, T_heading_pelvis_estimate=st.T_heading_pelvis, foot_wrenches=wrenches,
        )

    def _support_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds (heading frame) of the support rectangle spanned by the two feet, shrunk by the
        margin; exact for feet facing +x, conservative otherwise."""
        c = self.cfg.contact
        corners = []
        for h in Hand:
            T = self.soles[h]
            for sx in (-1, 1):
                for sy in (-1, 1):
                    corners.append(T[:2, 3] + T[:2, :2] @ np.array([sx * c.half_length, sy * c.half_width]))
        corners = np.array(corners)
        m = self.cfg.support_margin
        return corners.min(axis=0) + m, corners.max(axis=0) - m
