"""The nominal G1 model standing on two planted feet: kinematics, statics and leg IK for the controllers.

A controller owns one :class:`StanceModel`: its own MjData of the nominal robot (never the plant's), so it can
compute from measured joints + IMU + odometry what the real robot's firmware could compute. The data's qvel
is kept at zero, so ``mj_rne`` without accelerations returns the pure gravity torques.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hero.errors import InvalidInputError
from hero.geometry.rotations import floor_pose, matrix_from_quat, quat_from_matrix, rotvec_from_matrix
from hero.geometry.se3 import make_pose
from hero.robot import g1
from hero.robot.g1 import Hand, Side
from hero.robot.model import RobotModel


@dataclass(frozen=True)
class LegIKConfig:
    """Gauss–Newton leg IK (6 joints per leg, sole pose fixed, pelvis pose given)."""

    max_iterations: int = 20
    tolerance: float = 1e-7  # stop when the squared 6-D sole error (m², rad²) falls below this
    damping: float = 1e-6  # Levenberg damping λ² on JᵀJ
    # rad: largest joint change per iteration; near a straight knee (singular) an undamped step jumps
    # whole radians to a far branch
    max_step: float = 0.4
    # rad: the warm start's knees are bent at least this much. At a straight (or hyperextended) knee the
    # pelvis cannot be lowered to first order, and Gauss–Newton swings the hips instead.
    knee_seed_min: float = 0.1

    def __post_init__(self) -> None:
        if not 1 <= self.max_iterations <= 1000:
            raise InvalidInputError(f"leg IK max_iterations must lie in [1, 1000], got {self.max_iterations}")
        if not (0 < self.tolerance < 1):
            raise InvalidInputError(f"leg IK tolerance must lie in (0, 1), got {self.tolerance}")
        if not (0 <= self.damping < 1):
            raise InvalidInputError(f"leg IK damping must lie in [0, 1), got {self.damping}")
        if not (0 < self.max_step <= 1):
            raise InvalidInputError(f"leg IK max_step must lie in (0, 1] rad, got {self.max_step}")
        if not (0 <= self.knee_seed_min <= 1):
            raise InvalidInputError(f"leg IK knee_seed_min must lie in [0, 1] rad, got {self.knee_seed_min}")


class StanceModel:
    """Kinematics and statics of the nominal G1 with both feet on the floor, in the heading frame."""

    def __init__(self, robot: RobotModel | None = None, leg_ik: LegIKConfig | None = None):
        self.robot = robot or RobotModel.load()
        self.model = self.robot.model
        self.data = mujoco.MjData(self.model)
        self.leg_ik_cfg = leg_ik or LegIKConfig()
        self.mass = float(self.model.body_subtreemass[self.robot.pelvis_body])
        r = self.robot
        self._leg_dof = {h: r.legs[h].dof for h in Side}
        self._leg_qpos = {h: r.legs[h].qpos for h in Side}
        self._leg_cols = {h: np.arange(6) + (0 if h is Side.LEFT else 6) for h in Side}  # within BODY_JOINTS
        self._body_qpos = r.body.qpos
        self._hand_qpos = {h: r.hands[h].qpos for h in Hand}
        self._jacp = np.zeros((3, self.model.nv))
        self._jacr = np.zeros((3, self.model.nv))
        self._jac = np.zeros((6, self.model.nv))
        self._qfrc = np.zeros(self.model.nv)
        self._qacc = np.zeros(self.model.nv)
        self._damping6 = self.leg_ik_cfg.damping * np.eye(6)
        root = self.model.body_rootid[r.pelvis_body]
        in_robot = self.model.body_rootid == root
        self._mass_share = np.where(in_robot, self.model.body_mass, 0.0) / self.mass
        self.lower = self.robot.body_lower_limits
        self._knees = [g1.BODY_JOINTS.index(f"{h.value}_knee_joint") for h in Side]
        self.upper = self.robot.body_upper_limits
        self.set_configuration(np.eye(4), g1.default_body_pose())

    # ------------------------------------------------------------------ configuration
    def set_configuration(
        self, T_heading_pelvis: np.ndarray, q_body: np.ndarray, q_hands: dict[Hand, np.ndarray] | None = None
    ) -> None:
        """Place the model: pelvis pose (heading frame), 29 body joints, optional finger joints."""
        self.set_configuration_quat(
            T_heading_pelvis[:3, 3], quat_from_matrix(T_heading_pelvis[:3, :3]), q_body, q_hands
        )

    def set_configuration_quat(
        self, position: np.ndarray, quat: np.ndarray, q_body: np.ndarray, q_hands: dict[Hand, np.ndarray] | None = None
    ) -> None:
        """Place the model from a pelvis position and unit quaternion (w, x, y, z), see set_configuration."""
        qpos = self.data.qpos
        a = self.robot.free_qpos
        qpos[a : a + 3] = position
        qpos[a + 3 : a + 7] = quat
        qpos[self._body_qpos] = q_body
        if q_hands is not None:
            for h in Hand:
                qpos[self._hand_qpos[h]] = q_hands[h]
        self._update()

    def _update(self) -> None:
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)

    def place_kinematics_only(self, T_heading_pelvis: np.ndarray, q_body: np.ndarray) -> None:
        """Place the model for poses and the centre of mass only (no mj_comPos: no Jacobians, gravity or
        mass matrix at this configuration until the next set_configuration)."""
        qpos = self.data.qpos
        a = self.robot.free_qpos
        qpos[a : a + 3] = T_heading_pelvis[:3, 3]
        qpos[a + 3 : a + 7] = quat_from_matrix(T_heading_pelvis[:3, :3])
        qpos[self._body_qpos] = q_body
        mujoco.mj_kinematics(self.model, self.data)

    @property
    def q_body(self) -> np.ndarray:
        return self.data.qpos[self.robot.body.qpos].copy()

    @property
    def T_heading_pelvis(self) -> np.ndarray:
        a = self.robot.free_qpos
        return make_pose(matrix_from_quat(self.data.qpos[a + 3 : a + 7]), self.data.qpos[a : a + 3])

    # ------------------------------------------------------------------ queries at the current configuration
    def site_pose(self, site_id: int) -> np.ndarray:
        return make_pose(self.data.site_xmat[site_id].reshape(3, 3), self.data.site_xpos[site_id])

    def sole_pose(self, hand: Side) -> np.ndarray:
        """T_heading_sole of the foot on ``hand``'s side."""
        return self.site_pose(self.robot.sole_site[hand])

    def palm_pose_in_pelvis(self, hand: Hand) -> np.ndarray:
        """T_pelvis_palm: nominal palm FK of the current joints (independent of the pelvis pose)."""
        b = self.robot.pelvis_body
        R_wp = self.data.xmat[b].reshape(3, 3)
        p_wp = self.data.xpos[b]
        s = self.robot.palm_site[hand]
        return make_pose(R_wp.T @ self.data.site_xmat[s].reshape(3, 3), R_wp.T @ (self.data.site_xpos[s] - p_wp))

    def com(self) -> np.ndarray:
        """Whole-robot centre of mass in the heading frame."""
        return self._mass_share @ self.data.xipos

    def com_jacobian(self) -> np.ndarray:
        """3×nv Jacobian of the whole-robot centre of mass (MuJoCo's free-joint velocity convention)."""
        J = np.empty((3, self.model.nv))
        mujoco.mj_jacSubtreeCom(self.model, self.data, J, self.robot.pelvis_body)
        return J

    def site_jacobian(self, site_id: int) -> np.ndarray:
        """6×nv Jacobian [linear; angular] of a site, heading-frame axes."""
        J = np.empty((6, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, J[:3], J[3:], site_id)
        return J

    def palm_jacobian(self, hand: Hand) -> np.ndarray:
        """6×17 palm Jacobian w.r.t. the upper-body joints, pelvis-frame axes (pelvis held still)."""
        J = self.site_jacobian(self.robot.palm_site[hand])[:, self.robot.upper.dof]
        R = self.data.xmat[self.robot.pelvis_body].reshape(3, 3)
        return (R.T @ J.reshape(2, 3, -1)).reshape(6, -1)

    def gravity(self) -> np.ndarray:
        """Generalised gravity forces (nv) at the current configuration: the torques that hold it still
        against gravity if the floating base were fixed."""
        self.data.qvel[:] = 0.0
        mujoco.mj_rne(self.model, self.data, 0, self._qfrc)
        return self._qfrc.copy()

    def joint_inertia_torque(self, qdd_body: np.ndarray) -> np.ndarray:
        """M(q)·q̈ on the 29 body joints for body-joint accelerations ``qdd_body`` (base and fingers still)."""
        mujoco.mj_crb(self.model, self.data)
        qacc = self._qacc
        qacc[:] = 0.0
        qacc[self.robot.body.dof] = qdd_body
        out = np.empty(self.model.nv)
        mujoco.mj_mulM(self.model, self.data, out, qacc)
        return out[self.robot.body.dof]

    # ------------------------------------------------------------------ leg IK
    def solve_legs(
        self, T_heading_pelvis: np.ndarray, soles: dict[Side, np.ndarray], q_body: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """Leg joints that put the pelvis at ``T_heading_pelvis`` with each sole at ``soles[h]``.

        Gauss–Newton on MuJoCo's site Jacobians, warm-started from ``q_body`` (its upper body is kept).
        Leaves the model at the solution; returns (q_body with solved legs, worst squared sole error).
        """
        q = np.array(q_body, dtype=float)
        cfg = self.leg_ik_cfg
        legs = slice(0, 12)
        q[legs] = np.clip(q[legs], self.lower[legs], self.upper[legs])  # a measured start may lie just outside
        q[self._knees] = np.maximum(q[self._knees], cfg.knee_seed_min)
        self.set_configuration_quat(T_heading_pelvis[:3, 3], quat_from_matrix(T_heading_pelvis[:3, :3]), q)
        d, J = self.data, self._jac
        worst = np.inf
        for _ in range(cfg.max_iterations):
            worst = 0.0
            for h in Hand:
                s = self.robot.sole_site[h]
                T_target = soles[h]
                e = np.empty(6)
                e[:3] = T_target[:3, 3] - d.site_xpos[s]
                e[3:] = rotvec_from_matrix(T_target[:3, :3] @ d.site_xmat[s].reshape(3, 3).T)
                err = float(e @ e)
                worst = max(worst, err)
                if err < cfg.tolerance:
                    continue
                mujoco.mj_jacSite(self.model, d, J[:3], J[3:], s)
                Jl = J[:, self._leg_dof[h]]
                dq = np.linalg.solve(Jl.T @ Jl + self._damping6, Jl.T @ e)
                dq *= min(1.0, cfg.max_step / max(float(np.abs(dq).max()), 1e-12))
                cols = self._leg_cols[h]
                q[cols] = np.clip(q[cols] + dq, self.lower[cols], self.upper[cols])
                d.qpos[self._leg_qpos[h]] = q[cols]
            if worst < cfg.tolerance:
                break
            self._update()  # MuJoCo's Jacobians need mj_comPos (cdof)
        return q, worst

    def balanced_pelvis_pose(
        self,
        q_body: np.ndarray,
        base_height: float,
        soles: dict[Side, np.ndarray],
        R_heading_pelvis: np.ndarray | None = None,
        com_target_xy: np.ndarray | None = None,
        iterations: int = 30,
        tolerance: float = 1e-5,
    ) -> tuple[np.ndarray, np.ndarray]:
        """A statically balanced whole-body pose for the upper body of ``q_body`` at ``base_height``.

        Shifts the pelvis horizontally (orientation ``R_heading_pelvis``, upright by default) and solves the
        legs until the centre of mass lies over ``com_target_xy`` (default: the centre between the soles).
        Returns (T_heading_pelvis, q_body with solved legs).
        """
        R = np.eye(3) if R_heading_pelvis is None else np.asarray(R_heading_pelvis, float)
        target = (
            np.mean([soles[h][:2, 3] for h in Side], axis=0) if com_target_xy is None else np.asarray(com_target_xy)
        )
        xy = target.astype(float).copy()
        q = np.array(q_body, dtype=float)
        for _ in range(iterations):
            T = make_pose(R, [xy[0], xy[1], base_height])
            q, _ = self.solve_legs(T, soles, q)
            miss = target - self.com()[:2]
            if float(np.linalg.norm(miss)) < tolerance:
                break
            xy = xy + miss
        return make_pose(R, [xy[0], xy[1], base_height]), q


def flat_sole_poses(stance: StanceModel) -> dict[Side, np.ndarray]:
    """The current soles projected flat onto the floor z = 0 (yaw and xy kept): the planted-feet model."""
    return {h: floor_pose(stance.sole_pose(h)) for h in Side}
