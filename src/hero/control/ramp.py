"""A smooth whole-body joint reference from a pose to a goal posture, statically balanced over the feet: the ramp of a
bring-up, and a simple reference for trackers without the planner."""

from __future__ import annotations

import numpy as np

from hero.control.stance import StanceModel, flat_sole_poses
from hero.planning.trajectory import ReferenceTrajectory
from hero.robot import g1
from hero.robot.g1 import Hand


def interpolated_reference(
    stance: StanceModel,
    q_goal: np.ndarray,
    base_drop: float,
    hand: Hand,
    duration: float = 2.0,
    hold: float = 3.0,
    q_start: np.ndarray | None = None,
    dt: float = 0.02,
) -> ReferenceTrajectory:
    """A smooth joint-space reference from the default pose to ``q_goal`` (upper body) with the pelvis lowered
    by ``base_drop``, then held: ee_t = palm FK of the interpolated upper body, T_heading_pelvis = the
    statically balanced pelvis pose (StanceModel.balanced_pelvis_pose) over the default stance's feet."""
    q0 = g1.default_body_pose() if q_start is None else np.asarray(q_start, float)
    stance.set_configuration(np.eye(4), q0)
    qpos0 = stance.robot.standing_qpos(q0)
    T0 = np.eye(4)
    T0[:3, 3] = qpos0[:3]
    stance.set_configuration(T0, q0)
    soles = flat_sole_poses(stance)
    h0 = float(T0[2, 3])
    n_move = max(int(round(duration / dt)), 1)
    n = n_move + int(round(hold / dt)) + 1
    s = np.clip(np.arange(n) / n_move, 0.0, 1.0)
    s = s * s * (3.0 - 2.0 * s)  # smoothstep: zero velocity at both ends
    q = np.empty((n, 29))
    height = h0 - base_drop * s
    pelvis = np.empty((n, 4, 4))
    palms = {h: np.empty((n, 4, 4)) for h in Hand}
    q_prev = q0.copy()
    for k in range(n):
        q_k = q0 + s[k] * (np.asarray(q_goal, float) - q0)
        T, q_full = stance.balanced_pelvis_pose(np.concatenate([q_prev[:12], q_k[12:]]), float(height[k]), soles)
        q[k] = q_full
        q_prev = q_full
        pelvis[k] = T
        for h in Hand:
            palms[h][k] = stance.palm_pose_in_pelvis(h)
    dq = np.gradient(q, dt, axis=0)
    return ReferenceTrajectory(
        dt=dt,
        q_body=q,
        dq_body=dq,
        base_height=height,
        T_pelvis_palm=palms,
        T_heading_pelvis=pelvis,
        hand=hand,
    )
