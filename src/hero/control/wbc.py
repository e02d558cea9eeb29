"""Model-based whole-body controller (beyond the paper, which learns π_t, §3.1).

Upper body: the reference joints q_t plus an integral differential-IK correction that drives the palms onto
ee_t using the residual ΔE_t = f_EE(x_t) ⊖ ee_t (paper eq. 2) through the 6×17 palm Jacobians, with gravity
compensation as feed-forward torque. Lower body: the shared balance layer (legs for the reference pelvis pose
at height h_t, CoM balance, contact-aware gravity compensation).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hero.control.balance import BalanceConfig, BalanceLayer
from hero.control.checks import check_observation, check_tracker_input, finite_or
from hero.control.tracker import TrackerInput
from hero.errors import InvalidInputError
from hero.geometry.rotations import rotvec_from_matrix
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.interface import JointCommand, Proprioception
from hero.robot.model import RobotModel


@dataclass(frozen=True)
class WBCConfig:
    """Gains of the task-space correction; the balance layer has its own config."""

    ee_integral_gain: float = 0.025  # per 50 Hz step (≈1.25/s): kept well below the lightly damped arm modes (kd 0.9, sim2sim/plant_params.py), measured unstable at 0.08
    ee_rotation_weight: float = 0.3  # m per rad: weight of the palm rotation residual against translation
    damping: float = 0.02  # damped least squares λ
    waist_cost: float = 10.0  # relative cost of moving the waist (corrections go to the arms first)
    max_correction: float = 0.3  # rad, bound on each joint's accumulated correction
    max_residual: float = 0.10  # m (and rad after weighting), residuals beyond this are clipped per step
    # Active damping τ = −D(q̇ − q̇_ref) added to the feed-forward torque of the heavy upper-body joints: the
    # G1's own kd (0.9–2.6 N·m·s/rad, the authors' sim2sim/plant_params.py) leaves the waist and shoulders ringing for seconds after a reach.
    waist_damping: float = 3.0  # N·m·s/rad
    arm_damping: float = 0.0  # N·m·s/rad, shoulder pitch/roll/yaw and elbow; off: measured to leave joint offsets
    inertia_feedforward: bool = True  # add M(q)·q̈_ref (upper body, finite-differenced q̇_ref) to the feed-forward
    # Ours: the ΔE step leaves out the joints that sit at a limit in the direction it asks, so the others take their
    # share instead of the anti-windup clipping it away (on the twins' deep squats the waist pitch sits at its limit;
    # docs/decisions.md). False: the plain step, tracker `wbc_plain`.
    limit_aware_correction: bool = True
    balance: BalanceConfig = field(default_factory=BalanceConfig)

    def __post_init__(self) -> None:
        checks = [
            ("ee_integral_gain", 0.0, 1.0),
            ("ee_rotation_weight", 0.0, 10.0),
            ("damping", 1e-6, 1.0),
            ("waist_cost", 1e-3, 1e3),
            ("max_correction", 0.0, 1.5),
            ("max_residual", 1e-3, 1.0),
            ("waist_damping", 0.0, 20.0),
            ("arm_damping", 0.0, 10.0),
        ]
        for name, lo, hi in checks:
            v = getattr(self, name)
            if not (np.isfinite(v) and lo <= v <= hi):
                raise InvalidInputError(f"wbc {name} must lie in [{lo}, {hi}], got {v}")


def residual_twist(delta_ee: np.ndarray, ee_ref: np.ndarray) -> np.ndarray:
    """6-D palm error [Δp; Δθ] in pelvis-frame axes from ΔE = T_meas ⊖ ee (T_meas = ee · ΔE)."""
    R = ee_ref[:3, :3]
    return np.concatenate([R @ delta_ee[:3, 3], R @ rotvec_from_matrix(delta_ee[:3, :3])])


class WholeBodyController:
    """Feet planted, CoM over the support, palms on ee_t (see the module docstring)."""

    name = "wbc"

    def __init__(self, cfg: WBCConfig | None = None, robot: RobotModel | None = None, control_dt: float = 0.02):
        self.cfg = cfg or WBCConfig()
        self.balance = BalanceLayer(self.cfg.balance, robot, control_dt)
        self.stance = self.balance.stance
        self._lo = self.balance.robot.body_lower_limits
        self._hi = self.balance.robot.body_upper_limits
        self._effort = np.array([m.effort for m in g1.BODY_MOTORS])
        w = np.ones(17)
        w[:3] = self.cfg.waist_cost
        self._w_inv = 1.0 / w
        self.correction = np.zeros(17)
        self._last_q = g1.default_body_pose()
        d = np.zeros(29)
        d[12:15] = self.cfg.waist_damping
        for arm in (g1.ARM_SLICE[Hand.LEFT], g1.ARM_SLICE[Hand.RIGHT]):
            d[arm.start : arm.start + 4] = self.cfg.arm_damping
        self._damping = d
        self._dq_ref_prev: np.ndarray | None = None
        self._dt = control_dt

    def reset(self, obs: Proprioception, T_heading_pelvis: np.ndarray | None = None) -> None:
        """Plant the feet where the first observation (and the odometry estimate, if given) puts them; clear the
        ΔE integral (BalanceLayer.reset)."""
        check_observation(obs)
        self.balance.reset(obs, T_heading_pelvis)
        self.correction = np.zeros(17)
        self._last_q = np.array(obs.q, dtype=float)
        self._dq_ref_prev = None

    def _ee_correction_step(self, inp: TrackerInput) -> np.ndarray:
        """One damped, weighted least-squares step Δq (17) that reduces the palm residuals ΔE; with
        ``limit_aware_correction``, re-solved without the joints whose corrected target sits at a limit and
        that the step would push further."""
        cfg = self.cfg
        rows, errs = [], []
        for h, dE in inp.delta_ee.items():
            if h not in inp.ref.T_pelvis_palm:
                continue
            e = residual_twist(dE, inp.ref.T_pelvis_palm[h])
            e[3:] *= cfg.ee_rotation_weight
            n = float(np.linalg.norm(e))
            if n > cfg.max_residual:
                e *= cfg.max_residual / n
            J = self.stance.palm_jacobian(h)  # at the measured configuration (BalanceLayer.measure)
            J[3:] *= cfg.ee_rotation_weight
            rows.append(J)
            errs.append(e)
        if not rows:
            return np.zeros(17)
        J = np.vstack(rows)
        e = np.concatenate(errs)

        def solve(w_inv: np.ndarray) -> np.ndarray:
            JW = J * w_inv
            return -(JW.T @ np.linalg.solve(JW @ J.T + cfg.damping**2 * np.eye(J.shape[0]), e))

        dq = solve(self._w_inv)
        if not cfg.limit_aware_correction:
            return dq
        q_upper = inp.ref.q_upper + self.correction
        at_lower, at_upper = q_upper <= self._lo[12:] + 1e-6, q_upper >= self._hi[12:] - 1e-6
        free = np.ones(17, dtype=bool)
        for _ in range(2):  # each pass can only remove joints; three solves settle every case seen
            blocked = free & ((at_lower & (dq < 0)) | (at_upper & (dq > 0)))
            if not blocked.any():
                break
            free &= ~blocked
            dq = solve(self._w_inv * free)
        return dq

    def step(self, inp: TrackerInput) -> JointCommand:
        check_tracker_input(inp)
        cfg = self.cfg
        ref = inp.ref
        if inp.reference_restarted:
            self.correction = np.zeros(17)  # the new reference starts at the measured, corrected posture
        # the measured state: palm Jacobians (pelvis frame) and the mass matrix are read at it
        self.balance.measure(inp.obs, inp.T_heading_pelvis)
        dq = self._ee_correction_step(inp)
        self.correction = np.clip(self.correction + cfg.ee_integral_gain * dq, -cfg.max_correction, cfg.max_correction)
        q_upper = np.clip(ref.q_upper + self.correction, self._lo[12:], self._hi[12:])
        self.correction = q_upper - ref.q_upper  # anti-windup at the joint limits
        tau_inertia = self._inertia_feedforward(ref.dq_body)
        out = self.balance.step(inp.obs, ref, inp.T_heading_pelvis, q_upper)
        q_target = np.concatenate([out.q_legs, q_upper])
        q_target = np.clip(finite_or(q_target, self._last_q), self._lo, self._hi)
        dq_target = np.concatenate([out.dq_legs, ref.dq_body[12:]])
        tau = out.tau_gravity - self._damping * (inp.obs.dq - ref.dq_body)
        if tau_inertia is not None:
            tau += tau_inertia
        tau = np.clip(finite_or(tau, np.zeros(29)), -self._effort, self._effort)
        self._last_q = q_target
        return JointCommand(
            q_target=q_target,
            dq_target=finite_or(dq_target, np.zeros(29)),
            tau_ff=tau,
            hand_closure={h: min(max(float(inp.hand_closure.get(h, 0.0)), 0.0), 1.0) for h in Hand},
        )

    def _inertia_feedforward(self, dq_ref: np.ndarray) -> np.ndarray | None:
        """M(q)·q̈_ref on the upper body (finite-differenced q̇_ref) at the measured configuration, or None."""
        prev, self._dq_ref_prev = self._dq_ref_prev, np.array(dq_ref, dtype=float)
        if not self.cfg.inertia_feedforward or prev is None:
            return None
        qdd = np.zeros(29)
        qdd[12:] = (self._dq_ref_prev[12:] - prev[12:]) / self._dt
        return self.stance.joint_inertia_torque(qdd)
