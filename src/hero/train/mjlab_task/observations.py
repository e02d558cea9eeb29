"""Observation terms of the tracking task.

Actor terms (layout.ACTOR_TERMS) use only what the robot measures or is commanded: encoders, the pelvis IMU
(angular velocity, orientation → gravity, roll, pitch), the previous action, the commands and the reference,
and the palm residual ΔE_t = f_EE(x_t) ⊖ ee_t (paper §3), where f_EE is forward kinematics of the joints, i.e.
the palm pose in the pelvis frame. Critic-only terms (``critic_*``) are privileged simulator state: base
linear velocity, base orientation, tracked-body poses in the pelvis frame (the authors'
``hero_isaacsim/config_values/observation.py``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from mjlab.utils.lab_api.math import (
    euler_xyz_from_quat,
    matrix_from_quat,
    quat_apply_inverse,
    quat_inv,
    quat_mul,
    wrap_to_pi,
)

from hero.robot import g1
from hero.robot.g1 import Hand

if TYPE_CHECKING:
    from mjlab.entity import Entity
    from mjlab.envs import ManagerBasedRlEnv

    from hero.train.mjlab_task.commands import HeroCommand

COMMAND_NAME = "hero"
PALM_SITES = (g1.PALM_SITE[Hand.LEFT], g1.PALM_SITE[Hand.RIGHT])
# The 14 tracked bodies of the privileged critic (config_values/observation.py: 14 body positions, 6D orientations).
TRACKED_BODIES = tuple(
    f"{side}_{link}_link"
    for side in ("left", "right")
    for link in ("hip_roll", "knee", "ankle_roll", "shoulder_roll", "elbow", "wrist_yaw")
) + ("waist_yaw_link", "torso_link")

_IDS: dict[tuple[int, str, tuple[str, ...]], list[int]] = {}


def _robot(env: ManagerBasedRlEnv) -> Entity:
    return env.scene["robot"]


def ids(env: ManagerBasedRlEnv, kind: str, names: tuple[str, ...]) -> list[int]:
    """Entity-local ids of exactly these sites / bodies / joints, in this order (cached per env)."""
    key = (id(env), kind, names)
    if key not in _IDS:
        robot = _robot(env)
        find = {"site": robot.find_sites, "body": robot.find_bodies, "joint": robot.find_joints}[kind]
        found, _ = find(tuple(f"^{n}$" for n in names), preserve_order=True)
        _IDS[key] = list(found)
    return _IDS[key]


def command(env: ManagerBasedRlEnv) -> HeroCommand:
    return env.command_manager.get_term(COMMAND_NAME)


def rot6d(R: torch.Tensor) -> torch.Tensor:
    """First two columns of R flattened row by row, [R00, R01, R10, R11, R20, R21] (the authors' h08,
    ``hero_isaacsim/utils/ee_residual.py``)."""
    return R[..., :, :2].reshape(*R.shape[:-2], 6)


def palm_pose_in_pelvis(env: ManagerBasedRlEnv) -> tuple[torch.Tensor, torch.Tensor]:
    """(N, 2, 3) positions and (N, 2, 4) quaternions of the left and right palm in the pelvis frame."""
    data = _robot(env).data
    s = ids(env, "site", PALM_SITES)
    q_root = data.root_link_quat_w[:, None, :].expand(-1, 2, -1)
    pos = quat_apply_inverse(q_root, data.site_pos_w[:, s] - data.root_link_pos_w[:, None, :])
    quat = quat_mul(quat_inv(q_root), data.site_quat_w[:, s])
    return pos, quat


def palm_residual(env: ManagerBasedRlEnv) -> tuple[torch.Tensor, torch.Tensor]:
    """ΔE_t per palm: Δp = p_cur − p_ref (N, 2, 3) and R_diff = R_curᵀ R_ref (N, 2, 3, 3), pelvis frame."""
    pos, quat = palm_pose_in_pelvis(env)
    cmd = command(env)
    dq = quat_mul(quat_inv(quat), cmd.ref_palm_quat)
    return pos - cmd.ref_palm_pos, matrix_from_quat(dq)


# ---------------------------------------------------------------------- actor terms (h00–h13)
def actions(env: ManagerBasedRlEnv) -> torch.Tensor:
    return env.action_manager.action


def base_ang_vel(env: ManagerBasedRlEnv) -> torch.Tensor:
    return _robot(env).data.root_link_ang_vel_b


def command_ang_vel(env: ManagerBasedRlEnv) -> torch.Tensor:
    return command(env).ang_vel[:, None]


def command_base_height(env: ManagerBasedRlEnv) -> torch.Tensor:
    return command(env).height[:, None]


def command_lin_vel(env: ManagerBasedRlEnv) -> torch.Tensor:
    return command(env).lin_vel


def command_stand(env: ManagerBasedRlEnv) -> torch.Tensor:
    return command(env).walk[:, None]


def command_waist_dofs(env: ManagerBasedRlEnv) -> torch.Tensor:
    return command(env).ref_waist


def dif_local_rigid_body_pos_ee(env: ManagerBasedRlEnv) -> torch.Tensor:
    dp, _ = palm_residual(env)
    return dp.reshape(env.num_envs, 6)


def dif_local_rigid_body_rot_ee(env: ManagerBasedRlEnv) -> torch.Tensor:
    _, R = palm_residual(env)
    return rot6d(R).reshape(env.num_envs, 12)


def dof_pos(env: ManagerBasedRlEnv) -> torch.Tensor:
    data = _robot(env).data
    return data.joint_pos_biased - data.default_joint_pos  # encoders carry their calibration bias


def dof_vel(env: ManagerBasedRlEnv) -> torch.Tensor:
    return _robot(env).data.joint_vel


def projected_gravity(env: ManagerBasedRlEnv) -> torch.Tensor:
    return _robot(env).data.projected_gravity_b


def ref_upper_dof_pos(env: ManagerBasedRlEnv) -> torch.Tensor:
    return command(env).ref_arms


def roll_and_pitch(env: ManagerBasedRlEnv) -> torch.Tensor:
    roll, pitch, _ = euler_xyz_from_quat(_robot(env).data.root_link_quat_w)
    return torch.stack([wrap_to_pi(roll), wrap_to_pi(pitch)], dim=-1)


# ---------------------------------------------------------------------- privileged critic terms
def critic_base_lin_vel(env: ManagerBasedRlEnv) -> torch.Tensor:
    return _robot(env).data.root_link_lin_vel_b


def critic_base_quat(env: ManagerBasedRlEnv) -> torch.Tensor:
    return _robot(env).data.root_link_quat_w


def _tracked_bodies(env: ManagerBasedRlEnv) -> tuple[torch.Tensor, torch.Tensor]:
    data = _robot(env).data
    b = ids(env, "body", TRACKED_BODIES)
    nb = len(b)
    q_root = data.root_link_quat_w[:, None, :].expand(-1, nb, -1)
    pos = quat_apply_inverse(q_root, data.body_link_pos_w[:, b] - data.root_link_pos_w[:, None, :])
    quat = quat_mul(quat_inv(q_root), data.body_link_quat_w[:, b])
    return pos, quat


def critic_body_pos(env: ManagerBasedRlEnv) -> torch.Tensor:
    pos, _ = _tracked_bodies(env)
    return pos.reshape(env.num_envs, -1)


def critic_body_rot6d(env: ManagerBasedRlEnv) -> torch.Tensor:
    _, quat = _tracked_bodies(env)
    return rot6d(matrix_from_quat(quat)).reshape(env.num_envs, -1)
