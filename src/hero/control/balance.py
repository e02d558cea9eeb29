"""The lower-body balance layer shared by the whole-body controller and the PD baseline.

Each 50 Hz step it
1. estimates the floating-base state with both feet planted (:meth:`BalanceLayer.measure`): pelvis tilt from
   the IMU, heading from the odometry estimate, pelvis position and velocity from leg kinematics to the soles
   fixed at reset, hence the MEASURED whole-body centre of mass and its velocity;
2. picks the CoM goal: the CoM of the reference configuration (reference pelvis and legs, desired upper body)
   clipped to a box around the support centre, so a reference that is not statically balanced (a planner's
   transient, an arm that does not follow its target) never asks for a CoM near the heel or toe;
3. solves the legs (6 joints each) for the reference pelvis pose at height h_t = ref.base_height, shifted
   horizontally so the desired configuration's CoM sits on the goal; the horizontal target leads the measured
   pelvis by at most a few cm (the weak ankles cannot hold a pelvis position: the CoP does, step 4), so the
   hips and knees keep the posture instead of tilting the whole robot; a slow integral of the measured CoM
   error moves the desired CoM against unmodelled loads (sagging arms, a hand pressing on a table);
4. runs a PD on the measured CoM towards the goal, turns the desired CoM acceleration into a desired net
   wrench, distributes it over the two feet (ContactWrenchSolver: CoP inside each foot) and returns the
   contact-aware gravity compensation τ = g(q) − J_cᵀ f at the measured configuration as feed-forward torque.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hero.control.contact import ContactConfig, ContactWrenchSolver
from hero.control.stance import StanceModel, flat_sole_poses
from hero.errors import InvalidInputError
from hero.geometry.rotations import matrix_from_quat, quat_from_matrix, yaw_of, yaw_rotation
from hero.planning.trajectory import ReferencePoint
from hero.robot import g1
from hero.robot.g1 import Side
from hero.robot.interface import Proprioception
from hero.robot.model import RobotModel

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
    support_margin: float = 0.03  # m, the CoM goal is kept this far inside the support rectangle
    com_box_x: float = 0.012  # m, the CoM goal stays within ± this of the support centre along the feet
    com_box_y: float = 0.04  # m, and across them (the IK's goal poses are centred within 1 cm)
    rebalance_gain: float = 1.0  # per step, share of the desired CoM's miss moved into the pelvis target
    max_pelvis_shift: float = 0.10  # m, bound on the horizontal pelvis shift away from the reference
    # The ankles' PD is weak (28.5 N·m/rad): where the pelvis sits horizontally is decided by the ankle torque
    # (the CoP the contact QP asks for), not by the ankle targets. Leg targets for a pelvis far from the measured
    # one make the strong hips and knees tilt the whole body instead, so the horizontal pelvis target leads the
    # measured pelvis by at most this towards the balanced reference.
    max_pelvis_lead: float = 0.02  # m
    # A measured CoM that stays behind (ahead of) its goal with the CoP at the heel (toe) means an unmodelled
    # load (an arm that sags, a hand that presses on a table): its integral moves the desired CoM the other way.
    com_integral_gain: float = 1.0  # 1/s
    max_com_integral: float = 0.04  # m
    max_leg_velocity: float = 2.0  # rad/s, clip of the leg velocity targets (finite differences)
    contact: ContactConfig = field(default_factory=ContactConfig)

    def __post_init__(self) -> None:
        checks = [
            ("com_kp", 0.0, 400.0),
            ("com_kd", 0.0, 100.0),
            ("com_kp_z", 0.0, 400.0),
            ("com_kd_z", 0.0, 100.0),
            ("max_com_accel", 0.0, 20.0),
            ("angular_kd", 0.0, 100.0),
            ("support_margin", 0.0, 0.08),
            ("com_box_x", 0.0, 0.2),
            ("com_box_y", 0.0, 0.3),
            ("rebalance_gain", 0.0, 1.5),
            ("max_pelvis_shift", 0.0, 0.3),
            ("max_pelvis_lead", 0.0, 0.3),
            ("com_integral_gain", 0.0, 50.0),
            ("max_com_integral", 0.0, 0.2),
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
    com: np.ndarray  # (3,) measured centre of mass, heading frame
    com_velocity: np.ndarray  # (3,)
    com_target: np.ndarray  # (3,) the CoM goal
    T_heading_pelvis_estimate: np.ndarray  # (4, 4) planted-feet estimate of the pelvis pose
    foot_wrenches: dict[Side, np.ndarray]  # [f; m] per foot, heading-frame axes
    pelvis_shift: np.ndarray  # (2,) horizontal shift of the pelvis target away from the reference


@dataclass(frozen=True)
class MeasuredState:
    """The floating-base state of one observation, with the quantities the step needs at it."""

    T_heading_pelvis: np.ndarray  # (4, 4)
    qvel: np.ndarray  # (nv,)
    com: np.ndarray  # (3,)
    com_velocity: np.ndarray  # (3,)
    gravity: np.ndarray  # (nv,) generalised gravity forces
    sole_jacobians: dict[Side, np.ndarray]  # 6×nv each


class BalanceLayer:
    """Planted-feet balance: leg targets that keep the CoM over the support plus feed-forward torques."""

    def __init__(self, cfg: BalanceConfig | None = None, robot: RobotModel | None = None, control_dt: float = 0.02):
        self.cfg = cfg or BalanceConfig()
        if not 1e-4 <= control_dt <= 0.1:
            raise InvalidInputError(f"control_dt must lie in [1e-4, 0.1] s, got {control_dt}")
        self.dt = control_dt
        self.stance = StanceModel(robot)
        self.robot = self.stance.robot
        self.contacts = ContactWrenchSolver(self.cfg.contact)
        self._effort = np.array([m.effort for m in g1.BODY_MOTORS])
        r = self.robot
        self._body_dof = r.body.dof
        self._free = r.free_dof
        self._sole_sites = {h: r.sole_site[h] for h in Side}
        self.soles: dict[Side, np.ndarray] | None = None
        self._box: tuple[np.ndarray, np.ndarray] | None = None
        self._q_desired = g1.default_body_pose()
        self._q_legs_prev: np.ndarray | None = None
        self._shift = np.zeros(2)
        self._com_integral = np.zeros(2)
        self._soles_await_estimate = False
        self._measured: tuple[Proprioception, MeasuredState] | None = None

    # ------------------------------------------------------------------ lifecycle
    def reset(self, obs: Proprioception, T_heading_pelvis: np.ndarray | None = None) -> None:
        """Fix the sole poses (flat on the floor) from the first observation and the odometry estimate.

        Without an estimate the pelvis gets the IMU tilt (heading 0) and the position that puts the heading
        origin midway between the ankles with the lower sole on the floor; the soles are then fixed again from the
        odometry estimate of the first step (a reset in the middle of a run, after the feet have moved)."""
        self._fix_soles(obs, T_heading_pelvis)
        self._soles_await_estimate = T_heading_pelvis is None
        self._q_desired = np.array(obs.q, dtype=float)
        self._q_legs_prev = None
        self._shift = np.zeros(2)
        self._com_integral = np.zeros(2)
        self._measured = None

    def _fix_soles(self, obs: Proprioception, T_heading_pelvis: np.ndarray | None) -> None:
        st = self.stance
        if T_heading_pelvis is None:
            T = self._pelvis_pose_guess(obs, np.eye(4))
            st.set_configuration(T, obs.q, obs.q_hands)
            ankles = np.array([st.data.xpos[b] for b in self.robot.foot_body.values()])
            soles = np.array([st.data.site_xpos[s] for s in self._sole_sites.values()])
            T[:2, 3] = -ankles[:, :2].mean(axis=0)  # the heading origin: midway between the ankles, on the floor
            T[2, 3] = -soles[:, 2].min()
        else:
            T = self._pelvis_pose_guess(obs, np.asarray(T_heading_pelvis, dtype=float))
        st.set_configuration(T, obs.q, obs.q_hands)
        self.soles = flat_sole_poses(st)
        self._box = self._com_box()

    def support_center(self) -> np.ndarray:
        self._require_reset()
        return np.mean([self.soles[h][:3, 3] for h in Side], axis=0)

    def _require_reset(self) -> None:
        if self.soles is None:
            raise InvalidInputError("the balance layer must be reset with a first observation before stepping")

    # ------------------------------------------------------------------ estimation
    @staticmethod
    def _pelvis_pose_guess(obs: Proprioception, T_heading_pelvis: np.ndarray) -> np.ndarray:
        """IMU tilt with the odometry's heading (IMU yaw drifts on hardware, paper §3.1) at the odometry's
        position."""
        R_imu = matrix_from_quat(obs.quat_imu)
        T = np.eye(4)
        T[:3, :3] = yaw_rotation(yaw_of(T_heading_pelvis[:3, :3]) - yaw_of(R_imu)) @ R_imu
        T[:3, 3] = T_heading_pelvis[:3, 3]
        return T

    def measure(self, obs: Proprioception, T_heading_pelvis: np.ndarray) -> MeasuredState:
        """Place the model at the measured state and compute what the step needs there (cached per observation).

        Pelvis position and linear velocity come from the legs, with both soles fixed at their reset poses. The
        model is placed once with the pelvis at the origin: Jacobians and gravity torques do not depend on the
        base position, the centre of mass is shifted by it. Leaves the model at that configuration (trackers
        read palm Jacobians and the mass matrix from it before :meth:`step`)."""
        self._require_reset()
        if self._soles_await_estimate:
            self._fix_soles(obs, T_heading_pelvis)
            self._soles_await_estimate = False
        st, d = self.stance, self.stance.data
        T = self._pelvis_pose_guess(obs, T_heading_pelvis)
        st.set_configuration_quat(np.zeros(3), quat_from_matrix(T[:3, :3]), obs.q, obs.q_hands)
        offset = np.zeros(3)
        for h, s in self._sole_sites.items():
            offset += self.soles[h][:3, 3] - d.site_xpos[s]
        offset *= 0.5
        T[:3, 3] = offset
        qvel = np.zeros(st.model.nv)
        f = self._free
        qvel[f + 3 : f + 6] = obs.gyro
        qvel[self._body_dof] = obs.dq
        J = {h: st.site_jacobian(s) for h, s in self._sole_sites.items()}
        # sole velocity = v_base + J_rest·qvel_rest = 0 for both feet (free-joint translation columns are I)
        qvel[f : f + 3] = -0.5 * ((J[Side.LEFT][:3] + J[Side.RIGHT][:3]) @ qvel)
        m = MeasuredState(
            T_heading_pelvis=T,
            qvel=qvel,
            com=st.com() + offset,
            com_velocity=st.com_jacobian() @ qvel,
            gravity=st.gravity(),
            sole_jacobians=J,
        )
        self._measured = (obs, m)
        return m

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
        cfg, st = self.cfg, self.stance
        cached = self._measured
        m = cached[1] if cached is not None and cached[0] is obs else self.measure(obs, T_heading_pelvis)
        self._measured = None
        # 1. the CoM goal: the reference configuration's CoM, kept near the support centre
        T_ref = self.desired_pelvis_pose(ref)
        q_ref = np.empty(29)
        q_ref[:12] = ref.q_body[:12]
        q_ref[12:] = q_upper_desired
        st.place_kinematics_only(T_ref, q_ref)
        lo, hi = self._box
        goal = st.com()
        goal[:2] = np.clip(goal[:2], lo, hi)
        # 2. legs for the shifted reference pelvis (the shift moves the desired CoM onto the goal), its horizontal
        #    position led from the measured pelvis
        T_des = T_ref.copy()
        p_meas = m.T_heading_pelvis[:2, 3]
        T_des[:2, 3] = p_meas + _clip_norm(T_ref[:2, 3] + self._shift - p_meas, cfg.max_pelvis_lead)
        q_des = self._q_desired.copy()
        q_des[12:] = q_upper_desired
        q_des, _ = st.solve_legs(T_des, self.soles, q_des)
        self._q_desired = q_des
        com_des = st.com()
        goal[2] = com_des[2]
        # the balanced pelvis: where the desired configuration's CoM would sit on the goal
        miss = goal[:2] + self._com_integral - (com_des[:2] + T_ref[:2, 3] + self._shift - T_des[:2, 3])
        self._shift = _clip_norm(self._shift + cfg.rebalance_gain * miss, cfg.max_pelvis_shift)
        self._com_integral = _clip_norm(
            self._com_integral + cfg.com_integral_gain * self.dt * (goal[:2] - m.com[:2]), cfg.max_com_integral
        )
        q_legs = q_des[:12].copy()
        if self._q_legs_prev is None:
            dq_legs = np.zeros(12)
        else:
            v = cfg.max_leg_velocity
            dq_legs = np.clip((q_legs - self._q_legs_prev) / self.dt, -v, v)
        self._q_legs_prev = q_legs
        # 3. measured-CoM PD → desired net wrench about the CoM → foot wrenches
        wrenches = self.contacts.solve(self._desired_wrench(m, goal, obs.gyro), m.com, self.soles)
        # 4. contact-aware gravity compensation at the measured configuration
        tau = m.gravity - m.sole_jacobians[Side.LEFT].T @ wrenches[Side.LEFT]
        tau -= m.sole_jacobians[Side.RIGHT].T @ wrenches[Side.RIGHT]
        tau_body = np.clip(tau[self._body_dof], -self._effort, self._effort)
        return BalanceOutput(
            q_legs=q_legs,
            dq_legs=dq_legs,
            tau_gravity=tau_body,
            com=m.com,
            com_velocity=m.com_velocity,
            com_target=goal,
            T_heading_pelvis_estimate=m.T_heading_pelvis,
            foot_wrenches=wrenches,
            pelvis_shift=self._shift.copy(),
        )

    def _desired_wrench(self, m: MeasuredState, goal: np.ndarray, gyro: np.ndarray) -> np.ndarray:
        """[F; M] about the measured CoM: mass × (PD acceleration + g), damping of the pelvis rotation."""
        cfg = self.cfg
        com, vel = m.com, m.com_velocity
        ax = -cfg.com_kp * (com[0] - goal[0]) - cfg.com_kd * vel[0]
        ay = -cfg.com_kp * (com[1] - goal[1]) - cfg.com_kd * vel[1]
        n = math.hypot(ax, ay)
        if n > cfg.max_com_accel:
            ax, ay = ax * cfg.max_com_accel / n, ay * cfg.max_com_accel / n
        az = -cfg.com_kp_z * (com[2] - goal[2]) - cfg.com_kd_z * vel[2]
        out = np.empty(6)
        out[:3] = self.stance.mass * np.array([ax, ay, az + GRAVITY])
        out[3:] = -cfg.angular_kd * (m.T_heading_pelvis[:3, :3] @ gyro)
        return out

    def _com_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds (heading frame) of the CoM goal: the support rectangle spanned by the two feet shrunk by the
        margin (exact for feet facing +x, conservative otherwise), intersected with the box around its centre."""
        c = self.cfg.contact
        corners = []
        for h in Side:
            T = self.soles[h]
            for sx in (-1, 1):
                for sy in (-1, 1):
                    corners.append(T[:2, 3] + T[:2, :2] @ np.array([sx * c.half_length, sy * c.half_width]))
        corners = np.array(corners)
        m = self.cfg.support_margin
        centre = np.mean([self.soles[h][:2, 3] for h in Side], axis=0)
        half = np.array([self.cfg.com_box_x, self.cfg.com_box_y])
        lo = np.maximum(corners.min(axis=0) + m, centre - half)
        hi = np.minimum(corners.max(axis=0) - m, centre + half)
        return np.minimum(lo, centre), np.maximum(hi, centre)


def _clip_norm(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v * (limit / n) if n > limit else v
