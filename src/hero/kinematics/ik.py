"""Whole-body reach IK: a palm target in the heading frame → base height h and upper-body joints q* (§3).

The paper converts the EE target into (h, q* ∈ R¹⁷) with IK (§3). A G1 that leans or squats must move its
pelvis to keep its centre of mass over its planted feet, and that moves the palm, so the solve is
whole-body: the unknowns are the pelvis pose in the heading frame (6) and all 29 joints. Each iteration is
one QP (daqp) on MuJoCo Jacobians of the nominal model:

- hard: both soles stay where they start (equalities), the CoM ground projection stays within a margin
  of the point midway between the soles, pelvis roll / yaw / pitch and height inside their ranges,
  joint limits shrunk to 98 % (bounds, never clipping), per-iteration step bounds;
- soft (weighted least squares): palm pose, CoM centring, pelvis near its start, posture near the start.

A second phase drops the posture pull once the weighted problem has settled, so a reachable palm target is
met to tolerance instead of being traded against posture.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import daqp
import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hero.errors import InvalidInputError, UnreachableTargetError
from hero.geometry.rotations import matrix_from_rpy, rotvec_from_matrix
from hero.kinematics.fk import Kinematics, _check_pose, _check_q_body
from hero.robot import g1
from hero.robot.g1 import Hand

_EQ = 5  # daqp sense flag: equality constraint
_EZ = np.array([0.0, 0.0, 1.0])


def neutral_palm_rotation(hand: Hand) -> NDArray[np.float64]:
    """R_heading_palm for "fingers along +x, palm facing the midline" (the authors' data_tools/reach_specs.py, yaw 0 of a target).

    The palm site frame is the wrist_yaw frame: fingers along its +x. The Dex-3 fingers curl (and the
    thumb sits) towards local −y on the left hand and +y on the right, so the palm normal is −y (left) and
    +y (right). Fingers forward with the left palm facing −y (the midline, seen from the left hand) and
    the right palm facing +y is therefore the identity for both hands; tests check this on the model.
    """
    Hand(hand)
    return np.eye(3)


def target_rotation(hand: Hand, roll: float, pitch: float, yaw: float) -> NDArray[np.float64]:
    """Target palm rotation Rz(yaw)·Ry(−pitch)·Rx(roll) applied to the neutral palm (the authors' data_tools/reach_specs.py).

    Negative pitch = fingers down; yaw 0 = fingers along +x with the palm facing the midline.
    """
    for name, v in (("roll", roll), ("pitch", pitch), ("yaw", yaw)):
        if not np.isfinite(v):
            raise InvalidInputError(f"target {name} must be finite, got {v}")
    return matrix_from_rpy(roll, -pitch, yaw) @ neutral_palm_rotation(hand)


def target_pose(hand: Hand, position: ArrayLike, roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0):
    """T_heading_palm target from a position (3,) and the authors' roll / pitch / yaw convention (reach_specs.py)."""
    p = np.asarray(position, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InvalidInputError(f"target position must be 3 finite values, got shape {p.shape}")
    T = np.eye(4)
    T[:3, :3] = target_rotation(hand, roll, pitch, yaw)
    T[:3, 3] = p
    return T


def mirrored_arm_pose(hand: Hand, left_arm_pose) -> NDArray[np.float64]:
    """An arm pose given for the left arm, mirrored about the sagittal plane for the right arm
    (roll and yaw joints change sign)."""
    q = np.asarray(left_arm_pose, dtype=float)
    if q.shape != (7,):
        raise InvalidInputError(f"an arm pose has 7 joints, got {q.shape}")
    if Hand(hand) is Hand.RIGHT:
        q = q * np.array([1.0, -1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    return q


@dataclass(frozen=True)
class BaseTarget:
    """A base posture a solve is pulled towards: pelvis height above the floor, pelvis pitch and waist pitch (forward
    lean positive), as the authors' reach generator pulls its solve towards a target's sampled base
    (``data_tools/hero_reach_generator.py``: pelvis height task, pelvis orientation task, waist posture)."""

    pelvis_height: float  # m
    pelvis_pitch: float = 0.0  # rad
    waist_pitch: float = 0.0  # rad

    def __post_init__(self) -> None:
        if not (np.isfinite(self.pelvis_height) and 0.2 <= self.pelvis_height <= 1.0):
            raise InvalidInputError(f"base target pelvis height must lie in [0.2, 1.0] m, got {self.pelvis_height}")
        for name in ("pelvis_pitch", "waist_pitch"):
            v = getattr(self, name)
            if not (np.isfinite(v) and abs(v) < np.pi / 2):
                raise InvalidInputError(f"base target {name} must lie in (-π/2, π/2) rad, got {v}")


@dataclass(frozen=True)
class IkConfig:
    """Tolerances, limits and task weights of :class:`ReachIK`."""

    translation_tolerance: float = 0.003  # m, success threshold on the palm position residual
    rotation_tolerance: float = float(np.deg2rad(2.0))  # rad, success threshold on the palm rotation
    stop_fraction: float = 0.5  # iterate until residuals ≤ this fraction of the tolerances (margin)
    max_iterations: int = 60
    joint_limit_fraction: float = 0.98  # the authors' data_tools/hero_reach_generator.py: joint limits at 98 %
    base_height_range: tuple[float, float] = (0.45, 0.80)  # m, pelvis z above the floor
    # rad, knees at least this bent (our choice): a straight knee is the legs' singularity, where the
    # balance layer's leg IK cannot move the pelvis; 0.2 rad costs the pelvis ~3 mm of height
    min_knee_flexion: float = 0.2
    com_margin: float = 0.008  # m, |CoM_xy − sole midpoint| bound per axis, enforced in each QP
    com_tolerance: float = 0.01  # m, the same bound accepted at the end ("within a cm")
    # rad, forward lean positive; the authors' data_tools/reach_specs.py: lean ≤ 55°, 40 % of it in the pelvis ≈ 22° ≈ 0.38 rad
    pelvis_pitch_range: tuple[float, float] = (-0.15, 0.40)
    pelvis_roll_max: float = 0.05  # rad, |pelvis roll| bound ("roll ≈ 0")
    pelvis_yaw_max: float = 0.10  # rad, |pelvis yaw − start yaw| bound ("yaw ≈ start")
    sole_tolerance: float = 5e-4  # m (and rad) sole drift accepted at the end
    # Task weights: the authors' data_tools/hero_reach_generator.py (mink tasks): palm 20 / 8, CoM xy 20, pelvis
    # orientation 6, posture legs 0.5, waist 0.8, active arm 0.3, idle arm 3. Their pelvis position weight
    # (0.5, 0.5, 20) tracks a sampled height reference; here the height is an output, so z is light.
    palm_position_weight: float = 20.0
    palm_orientation_weight: float = 8.0
    com_weight: float = 20.0
    pelvis_position_weight: tuple[float, float, float] = (0.5, 0.5, 0.5)
    pelvis_orientation_weight: float = 6.0
    pelvis_pitch_weight: float = 0.5  # lean is allowed: a light pull to upright (to a BaseTarget's pitch when given)
    # With a BaseTarget, until the posture pull is dropped: the pelvis height and pitch pulls (the authors' generator,
    # data_tools/hero_reach_generator.py SolverConfig: pelvis position cost z 20, orientation cost 6)
    base_height_weight: float = 20.0
    base_pitch_weight: float = 6.0
    posture_weight_legs: float = 0.5
    posture_weight_waist: float = 0.8
    posture_weight_active_arm: float = 0.3
    posture_weight_idle_arm: float = 3.0
    damping: float = 1e-3  # Levenberg–Marquardt damping on the step
    # The idle arm is moved to this pose (left-arm values, mirrored for the right) so that leaning and
    # twisting never sweep its hand into the hip; None keeps it where it starts.
    idle_arm_pose: tuple[float, ...] | None = (0.2, 0.5, 0.0, 0.9, 0.0, 0.0, 0.0)
    # rad: each shoulder's roll kept at least this far outwards (left positive, right negative); None = the
    # joint's own limit. The solver does not model self-collision, and a roll near 0 puts the upper arm within
    # 1 cm of the torso (ours: the grasp task uses a bound; the reach benchmark none)
    min_shoulder_abduction: float | None = None
    polish_after: int = 6  # iterations of the weighted problem before the posture pull is dropped
    max_joint_step: float = 0.25  # rad per iteration
    max_base_step: float = 0.05  # m (and rad) per iteration for the pelvis
    stall_iterations: int = 5  # stop after this many polishing steps without relative improvement ...
    stall_improvement: float = 1e-3  # ... of at least this fraction of the best palm error so far
    max_palm_position_error: float = 0.15  # m, palm error clamp per iteration
    max_palm_rotation_error: float = 0.6  # rad, palm rotation error clamp per iteration

    def __post_init__(self) -> None:
        def positive(name: str) -> None:
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise InvalidInputError(f"IkConfig.{name} must be a finite number > 0, got {v}")

        for name in (
            "translation_tolerance",
            "rotation_tolerance",
            "com_margin",
            "pelvis_roll_max",
            "pelvis_yaw_max",
            "sole_tolerance",
            "palm_position_weight",
            "palm_orientation_weight",
            "max_joint_step",
            "max_base_step",
            "damping",
            "max_palm_position_error",
            "max_palm_rotation_error",
        ):
            positive(name)
        for name in (
            "com_weight",
            "pelvis_orientation_weight",
            "pelvis_pitch_weight",
            "base_height_weight",
            "base_pitch_weight",
            "posture_weight_legs",
            "posture_weight_waist",
            "posture_weight_active_arm",
            "posture_weight_idle_arm",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise InvalidInputError(f"IkConfig.{name} must be a finite number ≥ 0, got {v}")
        if not (np.isfinite(self.com_tolerance) and self.com_tolerance >= self.com_margin):
            raise InvalidInputError(
                f"IkConfig.com_tolerance must be finite and ≥ com_margin ({self.com_margin}), got {self.com_tolerance}"
            )
        if self.min_shoulder_abduction is not None and not (
            np.isfinite(self.min_shoulder_abduction) and -0.5 <= self.min_shoulder_abduction <= 0.5
        ):
            raise InvalidInputError(
                f"IkConfig.min_shoulder_abduction must lie in [-0.5, 0.5] rad or be None, got {self.min_shoulder_abduction}"
            )
        if not 0 < self.stop_fraction <= 1:
            raise InvalidInputError(f"IkConfig.stop_fraction must lie in (0, 1], got {self.stop_fraction}")
        if not (np.isfinite(self.min_knee_flexion) and 0.0 <= self.min_knee_flexion <= 1.0):
            raise InvalidInputError(f"IkConfig.min_knee_flexion must lie in [0, 1] rad, got {self.min_knee_flexion}")
        if not 0.5 <= self.joint_limit_fraction <= 1.0:
            raise InvalidInputError(
                f"IkConfig.joint_limit_fraction must lie in [0.5, 1], got {self.joint_limit_fraction}"
            )
        if int(self.max_iterations) != self.max_iterations or self.max_iterations < 1:
            raise InvalidInputError(f"IkConfig.max_iterations must be an integer ≥ 1, got {self.max_iterations}")
        if int(self.stall_iterations) != self.stall_iterations or self.stall_iterations < 1:
            raise InvalidInputError(f"IkConfig.stall_iterations must be an integer ≥ 1, got {self.stall_iterations}")
        if not 0 <= self.stall_improvement < 1:
            raise InvalidInputError(f"IkConfig.stall_improvement must lie in [0, 1), got {self.stall_improvement}")
        if int(self.polish_after) != self.polish_after or self.polish_after < 0:
            raise InvalidInputError(f"IkConfig.polish_after must be an integer ≥ 0, got {self.polish_after}")
        lo, hi = self.base_height_range
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
            raise InvalidInputError(f"IkConfig.base_height_range must satisfy 0 < low < high, got {(lo, hi)}")
        plo, phi = self.pelvis_pitch_range
        if not (-np.pi / 2 < plo < phi < np.pi / 2):
            raise InvalidInputError(
                f"IkConfig.pelvis_pitch_range must satisfy -π/2 < low < high < π/2, got {(plo, phi)}"
            )
        if len(self.pelvis_position_weight) != 3 or not all(
            np.isfinite(w) and w >= 0 for w in self.pelvis_position_weight
        ):
            raise InvalidInputError(
                f"IkConfig.pelvis_position_weight must be 3 finite numbers ≥ 0, got {self.pelvis_position_weight}"
            )


@dataclass(frozen=True)
class IkSolution:
    """Result of one reach solve, all poses in the heading frame."""

    success: bool
    q_body: NDArray[np.float64]  # (29,) BODY_JOINTS order
    T_heading_pelvis: NDArray[np.float64]  # (4, 4)
    base_height: float  # m, pelvis z above the floor (the paper's h)
    translation_residual: float  # m, palm position error
    rotation_residual: float  # rad, palm rotation error
    iterations: int
    T_heading_palm: NDArray[np.float64] = field(repr=False, default_factory=lambda: np.eye(4))
    com_offset: float = 0.0  # m, |CoM_xy − sole midpoint|
    sole_residual: float = 0.0  # m, largest sole displacement from its start

    @property
    def q_upper(self) -> NDArray[np.float64]:
        """(17,) waist + both arms, the paper's q*."""
        return self.q_body[g1.UPPER_BODY_SLICE].copy()


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """3-vector cross product (np.cross's generality costs ~20 µs a call here)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class ReachIK:
    """Whole-body palm reach IK with planted feet, a balanced CoM and hard joint limits.

    One instance owns one working ``MjData``: use one instance per thread.
    """

    def __init__(self, kinematics: Kinematics | None = None, config: IkConfig | None = None):
        self.kin = kinematics if kinematics is not None else Kinematics()
        self.cfg = config or IkConfig()
        r = self.kin.robot
        self.robot = r
        self.model = r.model
        self._data = mujoco.MjData(self.model)
        lo, hi = r.body_lower_limits, r.body_upper_limits
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * self.cfg.joint_limit_fraction
        self.q_min, self.q_max = mid - half, mid + half
        for h in Hand:
            k = g1.BODY_JOINTS.index(f"{h.value}_knee_joint")
            self.q_min[k] = max(self.q_min[k], self.cfg.min_knee_flexion)
            if self.cfg.min_shoulder_abduction is not None:
                k = g1.BODY_JOINTS.index(f"{h.value}_shoulder_roll_joint")
                if h is Hand.LEFT:
                    self.q_min[k] = max(self.q_min[k], self.cfg.min_shoulder_abduction)
                else:
                    self.q_max[k] = min(self.q_max[k], -self.cfg.min_shoulder_abduction)
        self._dq_full = np.zeros(self.model.nv)
        self._q_default = g1.default_body_pose()

    # ------------------------------------------------------------------ public
    def solve(
        self,
        T_heading_palm_target: ArrayLike,
        hand: Hand,
        q_body_start: ArrayLike | None = None,
        T_heading_pelvis_start: ArrayLike | None = None,
        waist: bool = True,
        accept: Callable[[IkSolution], bool] | None = None,
        base: BaseTarget | None = None,
    ) -> IkSolution:
        """Solve for the whole body; the start is the default standing pose when omitted.

        ``accept`` (e.g. "collision-free", which this solver does not model) can reject a solution that meets
        the tolerance; the second start is then tried as well. ``base`` pulls the pelvis height and pitch and the
        waist pitch towards a given posture (otherwise the solve chooses the base itself)."""
        hand = Hand(hand)
        T_t = _check_pose(T_heading_palm_target, "T_heading_palm_target")
        R_t = T_t[:3, :3]
        if np.abs(R_t.T @ R_t - np.eye(3)).max() > 1e-6 or np.linalg.det(R_t) < 0:
            raise InvalidInputError("T_heading_palm_target's rotation must be orthonormal with det +1")
        q0 = self._q_default if q_body_start is None else _check_q_body(q_body_start)
        T_p0 = (
            self.kin.standing_pelvis_pose(q0)
            if T_heading_pelvis_start is None
            else _check_pose(T_heading_pelvis_start, "T_heading_pelvis_start")
        )
        sol = _Solve(self, T_t, hand, q0, T_p0, waist, base).run()
        if sol.success and (accept is None or accept(sol)):
            return sol
        # A second start from the default upper-body posture (feet and pelvis where they are): a bent or
        # twisted start is often a poor local minimum for the next goal.
        q_alt = q0.copy()
        upper = slice(g1.WAIST_SLICE.stop if not waist else g1.UPPER_BODY_SLICE.start, g1.NUM_BODY_JOINTS)
        q_alt[upper] = self._q_default[upper]
        if np.abs(q_alt - q0).max() < 1e-6:
            return sol
        alt = _Solve(self, T_t, hand, q_alt, T_p0, waist, base).run()
        if sol.success:
            return alt if alt.success and (accept is None or accept(alt)) else sol
        return alt if alt.success or alt.translation_residual < sol.translation_residual else sol

    def solve_or_raise(
        self,
        T_heading_palm_target: ArrayLike,
        hand: Hand,
        q_body_start: ArrayLike | None = None,
        T_heading_pelvis_start: ArrayLike | None = None,
        waist: bool = True,
        accept: Callable[[IkSolution], bool] | None = None,
        base: BaseTarget | None = None,
    ) -> IkSolution:
        """As :meth:`solve`, raising :class:`UnreachableTargetError` when the tolerance is not met."""
        sol = self.solve(T_heading_palm_target, hand, q_body_start, T_heading_pelvis_start, waist, accept, base)
        if not sol.success:
            raise UnreachableTargetError(
                f"no IK solution for the {Hand(hand).value} palm within {self.cfg.translation_tolerance * 1e3:.1f} mm"
                f" / {np.rad2deg(self.cfg.rotation_tolerance):.1f}°: best residual "
                f"{sol.translation_residual * 1e3:.1f} mm, {np.rad2deg(sol.rotation_residual):.1f}° "
                f"after {sol.iterations} iterations (CoM offset {sol.com_offset * 1e3:.1f} mm)",
                sol.translation_residual,
                sol.rotation_residual,
            )
        return sol


class _Solve:
    """State of one solve: the working MjData, fixed targets, and the per-iteration QP."""

    def __init__(
        self,
        ik: ReachIK,
        T_t: NDArray,
        hand: Hand,
        q0: NDArray,
        T_p0: NDArray,
        waist: bool,
        base: BaseTarget | None = None,
    ):
        self.ik, self.cfg, self.m, self.d, self.r = ik, ik.cfg, ik.model, ik._data, ik.robot
        r, m, d = self.r, self.m, self.d
        self.hand, self.p_t, self.R_t = hand, T_t[:3, 3].copy(), T_t[:3, :3].copy()
        self.q0 = q0
        d.qpos[:] = 0.0
        d.qpos[r.free_qpos : r.free_qpos + 3] = T_p0[:3, 3]
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T_p0[:3, :3]).ravel())
        d.qpos[r.free_qpos + 3 : r.free_qpos + 7] = quat
        d.qpos[r.body.qpos] = q0
        mujoco.mj_kinematics(m, d)
        self.sole_p0 = {h: d.site_xpos[r.sole_site[h]].copy() for h in Hand}
        self.sole_R0 = {h: d.site_xmat[r.sole_site[h]].reshape(3, 3).copy() for h in Hand}
        self.com_target = 0.5 * (self.sole_p0[Hand.LEFT][:2] + self.sole_p0[Hand.RIGHT][:2])
        self.pelvis_p0 = T_p0[:3, 3].copy()
        yaw0 = np.arctan2(T_p0[1, 0], T_p0[0, 0])
        self.x0 = np.array([np.cos(yaw0), np.sin(yaw0), 0.0])
        # decision variables: 6 free-joint dofs, then the active body joints
        joints = np.arange(g1.NUM_BODY_JOINTS)
        if not waist:
            joints = joints[(joints < g1.WAIST_SLICE.start) | (joints >= g1.WAIST_SLICE.stop)]
        self.joints = joints
        self.cols = np.concatenate([np.arange(r.free_dof, r.free_dof + 6), r.body.dof[joints]])
        self.n = len(self.cols)
        w = np.empty(g1.NUM_BODY_JOINTS)
        c = self.cfg
        w[g1.LOWER_BODY_SLICE] = c.posture_weight_legs
        w[g1.WAIST_SLICE] = c.posture_weight_waist
        w[g1.ARM_SLICE[hand]] = c.posture_weight_active_arm
        w[g1.ARM_SLICE[hand.other]] = c.posture_weight_idle_arm
        self.w_posture = w[joints] ** 2
        self.w_pelvis = np.asarray(c.pelvis_position_weight, float) ** 2
        self.q_lo, self.q_hi = ik.q_min[joints], ik.q_max[joints]
        self.w_reg = np.concatenate([self.w_pelvis, np.zeros(3), self.w_posture]) + c.damping
        self._diag = np.diag_indices(self.n)
        self._qadr = r.body.qpos[joints]
        if c.idle_arm_pose is not None:
            idle = hand.other
            q_idle = mirrored_arm_pose(idle, c.idle_arm_pose)
            q0 = q0.copy()
            q0[g1.ARM_SLICE[idle]] = q_idle
            d.qpos[r.body.qpos] = q0
            self.q0 = q0
        self.q0_active = q0[joints].copy()
        self._z_lo, self._z_hi = c.base_height_range
        # a base target: the pitch row measures the lean from the target's, the waist pitch posture is the target's,
        # and until polishing the pelvis height is pulled to the target's
        self.base = base
        self._pitch0 = 0.0 if base is None else float(np.sin(base.pelvis_pitch))
        waist_pitch = g1.BODY_JOINTS.index("waist_pitch_joint")
        if base is not None and waist_pitch in joints:
            self.q0_active[int(np.flatnonzero(joints == waist_pitch)[0])] = base.waist_pitch
        w_o, w_p = c.pelvis_orientation_weight**2, c.pelvis_pitch_weight**2
        self.w_task = np.concatenate(
            [
                np.full(3, c.palm_position_weight**2),
                np.full(3, c.palm_orientation_weight**2),
                np.zeros(12),
                np.full(2, c.com_weight**2),
                [w_o, w_o, w_p],
            ]
        )
        self.w_task_weighted = self.w_task.copy()
        if base is not None:
            self.w_task_weighted[22] = c.base_pitch_weight**2
        sr, sy = np.sin(c.pelvis_roll_max), np.sin(c.pelvis_yaw_max)
        sp_lo, sp_hi = np.sin(c.pelvis_pitch_range)
        self._box_hi = np.array([c.com_margin, c.com_margin, sr, sy, sp_hi - self._pitch0])
        self._box_lo = np.array([-c.com_margin, -c.com_margin, -sr, -sy, sp_lo - self._pitch0])
        self._J = np.zeros((23, m.nv))
        self._jcom = np.zeros((3, m.nv))
        self._free_ang = np.arange(r.free_dof + 3, r.free_dof + 6)
        self.trust = 1.0  # scale of the step bounds, adapted while polishing
        self._b_hi = np.empty(self.n + 17)
        self._b_lo = np.empty(self.n + 17)
        self.sense = np.zeros(self.n + 17, dtype=np.int32)
        self.sense[self.n : self.n + 12] = _EQ

    # ------------------------------------------------------------------ evaluation
    # Rows of the stacked Jacobian / error: palm position 0:3, palm rotation 3:6, soles 6:18 (left
    # position, rotation, right position, rotation), CoM xy 18:20, pelvis roll / yaw / sin(pitch) 20:23.

    def _evaluate(self) -> NDArray[np.float64]:
        """Run the kinematics at the current qpos and return the 23 stacked errors."""
        m, d, r = self.m, self.d, self.r
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        e = np.empty(23)
        ps = r.palm_site[self.hand]
        e[0:3] = d.site_xpos[ps] - self.p_t
        e[3:6] = rotvec_from_matrix(d.site_xmat[ps].reshape(3, 3) @ self.R_t.T)
        for i, h in enumerate(Hand):
            s = r.sole_site[h]
            e[6 + 6 * i : 9 + 6 * i] = d.site_xpos[s] - self.sole_p0[h]
            e[9 + 6 * i : 12 + 6 * i] = rotvec_from_matrix(d.site_xmat[s].reshape(3, 3) @ self.sole_R0[h].T)
        e[18:20] = d.subtree_com[r.pelvis_body][:2] - self.com_target
        R_p = d.xmat[r.pelvis_body].reshape(3, 3)
        e[20] = R_p[2, 1]  # roll: the pelvis y-axis' height component → 0
        e[21] = R_p[0, 1] * self.x0[0] + R_p[1, 1] * self.x0[1]  # yaw: y-axis ⟂ the start heading
        e[22] = -R_p[2, 0] - self._pitch0  # sin(pitch) − sin(target pitch), forward lean positive
        return e

    def _residuals(self, e: NDArray[np.float64]) -> tuple[float, float, float, float]:
        """(palm translation, palm rotation, worst sole component, worst CoM xy component)."""
        return (
            float(np.linalg.norm(e[0:3])),
            float(np.linalg.norm(e[3:6])),
            float(np.abs(e[6:18]).max()),
            float(np.abs(e[18:20]).max()),
        )

    def _converged(self, e: NDArray[np.float64], fraction: float) -> bool:
        c = self.cfg
        t, rot, sole, com = self._residuals(e)
        return (
            t <= fraction * c.translation_tolerance
            and rot <= fraction * c.rotation_tolerance
            and sole <= c.sole_tolerance
            and com <= c.com_tolerance
        )

    # ------------------------------------------------------------------ one QP step
    def _step(self, e: NDArray[np.float64], polish: bool) -> NDArray[np.float64] | None:
        """One damped Gauss–Newton step as a QP: weighted tasks, sole equalities, balance and limit bounds."""
        m, d, r, c, n = self.m, self.d, self.r, self.cfg, self.n
        J = self._J
        mujoco.mj_jacSite(m, d, J[0:3], J[3:6], r.palm_site[self.hand])
        for i, h in enumerate(Hand):
            mujoco.mj_jacSite(m, d, J[6 + 6 * i : 9 + 6 * i], J[9 + 6 * i : 12 + 6 * i], r.sole_site[h])
        mujoco.mj_jacSubtreeCom(m, d, self._jcom, r.pelvis_body)
        J[18:20] = self._jcom[:2]
        # pelvis orientation rows: d(e) = a · ω_local on the free joint's angular dofs
        R_p = d.xmat[r.pelvis_body].reshape(3, 3)
        x_ax, y_ax = R_p[:, 0], R_p[:, 1]
        a = self._free_ang
        J[20, a] = R_p.T @ _cross(y_ax, _EZ)
        J[21, a] = R_p.T @ _cross(y_ax, self.x0)
        J[22, a] = -(R_p.T @ _cross(x_ax, _EZ))
        M = J[:, self.cols]
        MW = M.T * (self.w_task if polish else self.w_task_weighted)
        H = MW @ M
        # a far palm target is approached along a clamped error, so large steps do not drag the feet
        e_task = e.copy()
        for sl, cap in ((slice(0, 3), c.max_palm_position_error), (slice(3, 6), c.max_palm_rotation_error)):
            norm = np.linalg.norm(e_task[sl])
            if norm > cap:
                e_task[sl] *= cap / norm
        f = MW @ e_task
        # pelvis position near its start and posture near the start; while polishing the same weights
        # penalise the step instead (a Levenberg–Marquardt metric), so the palm error can reach zero
        H[self._diag] += self.w_reg
        if not polish:
            f[:3] += self.w_reg[:3] * (d.qpos[r.free_qpos : r.free_qpos + 3] - self.pelvis_p0)
            f[6:] += self.w_reg[6:] * (d.qpos[self._qadr] - self.q0_active)
            if self.base is not None:
                w_z = c.base_height_weight**2
                H[2, 2] += w_z
                f[2] += w_z * (d.qpos[r.free_qpos + 2] - self.base.pelvis_height)

        # simple bounds: joint limits ∩ step; pelvis height ∩ step
        q = d.qpos[self._qadr]
        b_hi, b_lo = self._b_hi, self._b_lo
        base_step, joint_step = self.trust * c.max_base_step, self.trust * c.max_joint_step
        b_lo[:6], b_hi[:6] = -base_step, base_step
        z = d.qpos[r.free_qpos + 2]
        b_lo[2], b_hi[2] = max(-base_step, self._z_lo - z), min(base_step, self._z_hi - z)
        np.maximum(self.q_lo - q, -joint_step, out=b_lo[6:n])
        np.minimum(self.q_hi - q, joint_step, out=b_hi[6:n])
        np.minimum(b_lo[:n], b_hi[:n], out=b_lo[:n])
        # general rows: sole equalities, then CoM / pelvis-orientation boxes; a bound already violated is
        # pulled back by at most half a base step per iteration, so the QP stays feasible
        g = n
        b_lo[g : g + 12] = b_hi[g : g + 12] = -e[6:18]
        np.maximum(self._box_hi - e[18:23], -0.5 * c.max_base_step, out=b_hi[g + 12 :])
        np.minimum(self._box_lo - e[18:23], 0.5 * c.max_base_step, out=b_lo[g + 12 :])
        A = M[6:]
        x, _, flag, _ = daqp.solve(H, f, A, b_hi, b_lo, self.sense)
        if flag < 1:  # infeasible with the balance rows: keep feet and limits, relax the rest
            k = n + 12
            x, _, flag, _ = daqp.solve(H, f, A[:12], b_hi[:k], b_lo[:k], self.sense[:k])
            if flag < 1:
                return None
        return np.asarray(x)

    # ------------------------------------------------------------------ loop
    def run(self) -> IkSolution:
        c, d = self.cfg, self.d
        iterations, stall, best, previous = 0, 0, np.inf, np.inf
        e = self._evaluate()
        dq = self.ik._dq_full
        while iterations < c.max_iterations and not self._converged(e, c.stop_fraction):
            polish = iterations >= c.polish_after
            x = self._step(e, polish)
            if x is None:
                break
            dq[:] = 0.0
            dq[self.cols] = x
            mujoco.mj_integratePos(self.m, d.qpos, dq, 1.0)
            iterations += 1
            e = self._evaluate()
            t, rot, sole, com = self._residuals(e)
            err = t + 0.1 * rot + sole + max(com - c.com_tolerance, 0.0)
            if polish:
                # trust region: shrink the step bounds after a step that made things worse
                self.trust = max(0.1, 0.5 * self.trust) if err > previous else min(1.0, 2.0 * self.trust)
                # stop when nothing improves any more (an unreachable target), once the feet are settled
                if sole <= c.sole_tolerance and com <= c.com_tolerance:
                    stall = stall + 1 if err > best * (1.0 - c.stall_improvement) else 0
                    if stall >= c.stall_iterations:
                        break
            previous = err
            best = min(best, err)
        return self._solution(e, iterations)

    def _solution(self, e: NDArray[np.float64], iterations: int) -> IkSolution:
        d, r = self.d, self.r
        T_p = np.eye(4)
        T_p[:3, :3] = d.xmat[r.pelvis_body].reshape(3, 3)
        T_p[:3, 3] = d.xpos[r.pelvis_body]
        ps = r.palm_site[self.hand]
        T_palm = np.eye(4)
        T_palm[:3, :3] = d.site_xmat[ps].reshape(3, 3)
        T_palm[:3, 3] = d.site_xpos[ps]
        t_res, r_res, _, _ = self._residuals(e)
        sole = e[6:18].reshape(4, 3)
        return IkSolution(
            success=self._converged(e, 1.0),
            q_body=d.qpos[r.body.qpos].copy(),
            T_heading_pelvis=T_p,
            base_height=float(T_p[2, 3]),
            translation_residual=t_res,
            rotation_residual=r_res,
            iterations=iterations,
            T_heading_palm=T_palm,
            com_offset=float(np.linalg.norm(e[18:20])),
            sole_residual=float(max(np.linalg.norm(sole[0]), np.linalg.norm(sole[2]))),
        )
