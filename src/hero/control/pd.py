"""The paper's PD-controller baseline (§5.2): reference joints straight to the joint PD.

The upper body gets the IK/planner reference q_t as position targets with no gravity compensation and no ΔE
feedback (its feed-forward torque is zero), so the arms sag under gravity as in the paper's Table 3. The lower
body uses the same balance layer as the whole-body controller (legs for the reference pelvis pose at h_t,
contact-aware feed-forward on the legs only), so a comparison isolates upper-body tracking.
"""

from __future__ import annotations

import numpy as np

from hero.control.balance import BalanceConfig, BalanceLayer
from hero.control.checks import check_observation, check_tracker_input, finite_or
from hero.control.tracker import TrackerInput
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.interface import JointCommand, Proprioception
from hero.robot.model import RobotModel


class PDTracker:
    """Joint-space PD on the reference with a balancing lower body (see the module docstring)."""

    name = "pd"

    def __init__(self, cfg: BalanceConfig | None = None, robot: RobotModel | None = None, control_dt: float = 0.02):
        self.balance = BalanceLayer(cfg, robot, control_dt)
        self._lo = self.balance.robot.body_lower_limits
        self._hi = self.balance.robot.body_upper_limits
        self._effort = np.array([m.effort for m in g1.BODY_MOTORS])
        self._last_q = g1.default_body_pose()

    def reset(self, obs: Proprioception, T_heading_pelvis: np.ndarray | None = None) -> None:
        """Plant the feet where the first observation puts them (see WholeBodyController.reset)."""
        check_observation(obs)
        self.balance.reset(obs, T_heading_pelvis)
        self._last_q = np.array(obs.q, dtype=float)

    def step(self, inp: TrackerInput) -> JointCommand:
        check_tracker_input(inp)
        ref = inp.ref
        q_upper = np.clip(ref.q_upper, self._lo[12:], self._hi[12:])
        out = self.balance.step(inp.obs, ref, inp.T_heading_pelvis, q_upper)
        q_target = np.clip(finite_or(np.concatenate([out.q_legs, q_upper]), self._last_q), self._lo, self._hi)
        tau = np.zeros(29)
        tau[:12] = np.clip(finite_or(out.tau_gravity[:12], np.zeros(12)), -self._effort[:12], self._effort[:12])
        dq_target = np.zeros(29)
        dq_target[:12] = finite_or(out.dq_legs, np.zeros(12))
        self._last_q = q_target
        return JointCommand(
            q_target=q_target,
            dq_target=dq_target,
            tau_ff=tau,
            hand_closure={h: float(np.clip(inp.hand_closure.get(h, 0.0), 0.0, 1.0)) for h in Hand},
        )
