"""Reward terms of the tracking task (paper appendix, reward table; σ and splits from the authors'
``hero_isaacsim/config_values/reward.py`` and ``managers/reward/hero.py``).

Every term returns an (N,) tensor; its weight lives in ``env_cfg``. Terms are grouped into an upper-body group
(arms: tracking, palm residual, arm regularisation) and a lower-body group (legs + waist: locomotion, height,
balance), one critic per group (``dual_ppo``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from mjlab.managers.manager_base import ManagerTermBase
from mjlab.utils.lab_api.math import quat_apply_inverse, quat_error_magnitude, yaw_quat

from hero.robot import g1
from hero.robot.g1 import Hand
from hero.train.mjlab_task import layout
from hero.train.mjlab_task.observations import PALM_SITES, command, ids, palm_pose_in_pelvis
from hero.train.mjlab_task.robot_cfg import velocity_limits

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv
    from mjlab.sensor import ContactSensor

FEET_SENSOR = "feet_ground_contact"
FOOT_BODIES = (g1.FOOT_BODY[Hand.LEFT], g1.FOOT_BODY[Hand.RIGHT])
UPPER = layout.UPPER_SLICE  # arm joints 15–28
LOWER = layout.LOWER_SLICE  # legs + waist 0–14
WAIST = g1.WAIST_SLICE
_KNEES = [g1.BODY_JOINTS.index(f"{h.value}_knee_joint") for h in Hand]
_ANKLE_ROLL = [g1.BODY_JOINTS.index(f"{h.value}_ankle_roll_joint") for h in Hand]
_HIP_ROLL_YAW = [g1.BODY_JOINTS.index(f"{h.value}_hip_{j}_joint") for h in Hand for j in ("roll", "yaw")]
# Stance symmetry (paper table): sagittal leg joints compare left − right, the others left + right.
_SAGITTAL = ("hip_pitch", "knee", "ankle_pitch")
_ANTI_SAGITTAL = ("hip_roll", "hip_yaw", "ankle_roll")


def _data(env: ManagerBasedRlEnv):
    return env.scene["robot"].data


def _stance(env: ManagerBasedRlEnv) -> torch.Tensor:
    return (~command(env).walking).float()


def _walk(env: ManagerBasedRlEnv) -> torch.Tensor:
    return command(env).walking.float()


# ---------------------------------------------------------------------- upper group: tracking
def tracking_upper_body_dofs(env: ManagerBasedRlEnv, sigma: float) -> torch.Tensor:
    """exp(−Σ₁₄ (q_ref − q)² / σ) over the arm joints."""
    err = command(env).ref_arms - _data(env).joint_pos[:, UPPER]
    return torch.exp(-err.square().sum(-1) / sigma)


def tracking_ee_pos(env: ManagerBasedRlEnv, sigma: float) -> torch.Tensor:
    """exp(−Σ₆ Δp² / σ) of both palms in the pelvis frame, in stance only."""
    pos, _ = palm_pose_in_pelvis(env)
    err = (pos - command(env).ref_palm_pos).square().sum(dim=(-1, -2))
    return torch.exp(-err / sigma) * _stance(env)


def tracking_ee_rot(env: ManagerBasedRlEnv, sigma: float) -> torch.Tensor:
    """exp(−mean palm rotation angle / σ), in stance only."""
    _, quat = palm_pose_in_pelvis(env)
    angle = quat_error_magnitude(quat, command(env).ref_palm_quat).mean(-1)
    return torch.exp(-angle / sigma) * _stance(env)


class ee_velocity_change(ManagerTermBase):
    """Σ over the palms of the squared one-step change of their world velocity (linear or angular)."""

    def __init__(self, cfg, env: ManagerBasedRlEnv):
        super().__init__(env)
        self._prev: torch.Tensor | None = None
        self._kind = cfg.params.get("kind", "linear")

    def _velocity(self, env: ManagerBasedRlEnv) -> torch.Tensor:
        data = _data(env)
        s = ids(env, "site", PALM_SITES)
        return (data.site_lin_vel_w if self._kind == "linear" else data.site_ang_vel_w)[:, s]

    def reset(self, env_ids: torch.Tensor | slice | None = None) -> None:
        if self._prev is not None:
            self._prev[env_ids] = self._velocity(self._env)[env_ids]

    def __call__(self, env: ManagerBasedRlEnv, kind: str) -> torch.Tensor:
        v = self._velocity(env)
        if self._prev is None:
            self._prev = v.clone()
        out = (v - self._prev).square().sum(dim=(-1, -2))
        self._prev = v.clone()
        return out


# ---------------------------------------------------------------------- regularisation on a joint group
def _group(name: str) -> slice:
    return {"upper": UPPER, "lower": LOWER}[name]


def joint_torques_l2(env: ManagerBasedRlEnv, group: str) -> torch.Tensor:
    return _data(env).actuator_force[:, _group(group)].square().sum(-1)


def joint_vel_l2(env: ManagerBasedRlEnv, group: str) -> torch.Tensor:
    return _data(env).joint_vel[:, _group(group)].square().sum(-1)


def joint_acc_l2(env: ManagerBasedRlEnv, group: str) -> torch.Tensor:
    return _data(env).joint_acc[:, _group(group)].square().sum(-1)


def action_rate_l2(env: ManagerBasedRlEnv, group: str) -> torch.Tensor:
    am = env.action_manager
    return (am.action - am.prev_action)[:, _group(group)].square().sum(-1)


def joint_pos_limits(env: ManagerBasedRlEnv, group: str) -> torch.Tensor:
    """Σ of how far each joint lies outside its soft limits (rad)."""
    data = _data(env)
    g = _group(group)
    q, lim = data.joint_pos[:, g], data.soft_joint_pos_limits[:, g]
    return ((lim[..., 0] - q).clamp(min=0.0) + (q - lim[..., 1]).clamp(min=0.0)).sum(-1)


def joint_vel_limits(env: ManagerBasedRlEnv, group: str, soft: float) -> torch.Tensor:
    """Σ of the joint speed above soft × the motor's velocity limit (rad/s)."""
    g = _group(group)
    limit = torch.as_tensor(velocity_limits()[g], dtype=torch.float32, device=env.device)
    return (_data(env).joint_vel[:, g].abs() - soft * limit).clamp(min=0.0).sum(-1)


def torque_limits(env: ManagerBasedRlEnv, group: str, soft: float) -> torch.Tensor:
    """Σ of the actuator torque above soft × its effort limit (N·m)."""
    g = _group(group)
    effort = torch.as_tensor([m.effort for m in g1.BODY_MOTORS[g]], dtype=torch.float32, device=env.device)
    return (_data(env).actuator_force[:, g].abs() - soft * effort).clamp(min=0.0).sum(-1)


# ---------------------------------------------------------------------- lower group: locomotion and height
def _base_vel_heading(env: ManagerBasedRlEnv) -> torch.Tensor:
    data = _data(env)
    return quat_apply_inverse(yaw_quat(data.root_link_quat_w), data.root_link_lin_vel_w)


def track_lin_vel_x(env: ManagerBasedRlEnv, sigma: float) -> torch.Tensor:
    return torch.exp(-(command(env).lin_vel[:, 0] - _base_vel_heading(env)[:, 0]).square() / sigma)


def track_lin_vel_y(env: ManagerBasedRlEnv, sigma: float) -> torch.Tensor:
    return torch.exp(-(command(env).lin_vel[:, 1] - _base_vel_heading(env)[:, 1]).square() / sigma)


def track_ang_vel_z(env: ManagerBasedRlEnv, sigma: float) -> torch.Tensor:
    wz = _data(env).root_link_ang_vel_w[:, 2]
    return torch.exp(-(command(env).ang_vel - wz).square() / sigma)


def base_height_exp(env: ManagerBasedRlEnv, sigma: float, walking: bool) -> torch.Tensor:
    """exp(−|h_cmd − z| / σ), in the named mode only (pelvis height above the floor plane)."""
    z = _data(env).root_link_pos_w[:, 2]
    mode = _walk(env) if walking else _stance(env)
    return torch.exp(-(command(env).height - z).abs() / sigma) * mode


def base_height_l2(env: ManagerBasedRlEnv, stance_factor: float) -> torch.Tensor:
    """(z − h_cmd)², multiplied by ``stance_factor`` in stance."""
    z = _data(env).root_link_pos_w[:, 2]
    err = (z - command(env).height).square()
    return err * (1.0 + (stance_factor - 1.0) * _stance(env))


def track_waist(env: ManagerBasedRlEnv, sigma: float, walking: bool) -> torch.Tensor:
    """exp(−Σ₃ (q_ref − q)² / σ) on the waist, in the named mode only."""
    err = command(env).ref_waist - _data(env).joint_pos[:, WAIST]
    mode = _walk(env) if walking else _stance(env)
    return torch.exp(-err.square().sum(-1) / sigma) * mode


def lin_vel_z_l2(env: ManagerBasedRlEnv) -> torch.Tensor:
    """Base vertical velocity², while walking (``walk_only`` in ``config_values/reward.py``)."""
    return _data(env).root_link_lin_vel_w[:, 2].square() * _walk(env)


def ang_vel_xy_l2(env: ManagerBasedRlEnv) -> torch.Tensor:
    return _data(env).root_link_ang_vel_b[:, :2].square().sum(-1)


def _tilt(gravity_b: torch.Tensor) -> torch.Tensor:
    """1 − cos θ between the body's gravity direction and straight down (paper table, orientation terms)."""
    g = gravity_b / gravity_b.norm(dim=-1, keepdim=True).clamp(min=1e-9)
    return 1.0 + g[..., 2]


def base_orientation(env: ManagerBasedRlEnv) -> torch.Tensor:
    return _tilt(_data(env).projected_gravity_b)


def _body_gravity(env: ManagerBasedRlEnv, bodies: tuple[str, ...]) -> torch.Tensor:
    data = _data(env)
    b = ids(env, "body", bodies)
    q = data.body_link_quat_w[:, b]
    down = torch.tensor([0.0, 0.0, -1.0], device=env.device).expand(q.shape[0], len(b), 3)
    return quat_apply_inverse(q, down)


def torso_orientation(env: ManagerBasedRlEnv) -> torch.Tensor:
    return _tilt(_body_gravity(env, (g1.TORSO_BODY,))[:, 0])


def torso_ang_vel_xy_l2(env: ManagerBasedRlEnv) -> torch.Tensor:
    data = _data(env)
    b = ids(env, "body", (g1.TORSO_BODY,))
    w = quat_apply_inverse(data.body_link_quat_w[:, b[0]], data.body_link_ang_vel_w[:, b[0]])
    return w[:, :2].square().sum(-1)


def hip_pos_l2(env: ManagerBasedRlEnv) -> torch.Tensor:
    """Σ (hip roll, hip yaw − default)² over both legs."""
    data = _data(env)
    return (data.joint_pos[:, _HIP_ROLL_YAW] - data.default_joint_pos[:, _HIP_ROLL_YAW]).square().sum(-1)


def ankle_roll_abs(env: ManagerBasedRlEnv) -> torch.Tensor:
    return _data(env).joint_pos[:, _ANKLE_ROLL].abs().sum(-1)


def negative_knee(env: ManagerBasedRlEnv, knee_min: float) -> torch.Tensor:
    return (_data(env).joint_pos[:, _KNEES] < knee_min).float().sum(-1)


def stance_symmetry(env: ManagerBasedRlEnv) -> torch.Tensor:
    """Σ |q_L − q_R| over sagittal and |q_L + q_R| over the other leg joints, in stance only."""
    q = _data(env).joint_pos

    def j(side: str, name: str) -> int:
        return g1.BODY_JOINTS.index(f"{side}_{name}_joint")

    sag = sum((q[:, j("left", n)] - q[:, j("right", n)]).abs() for n in _SAGITTAL)
    anti = sum((q[:, j("left", n)] + q[:, j("right", n)]).abs() for n in _ANTI_SAGITTAL)
    return (sag + anti) * _stance(env)


def _contacts(env: ManagerBasedRlEnv) -> torch.Tensor:
    sensor: ContactSensor = env.scene[FEET_SENSOR]
    return sensor.data.found.reshape(env.num_envs, -1)[:, :2] > 0


def feet_contact(env: ManagerBasedRlEnv) -> torch.Tensor:
    """Paper table: 𝟙(n < 2) in stance (both feet down), 𝟙(n = 2 ∨ n = 0) while walking (one foot down)."""
    n = _contacts(env).float().sum(-1)
    stance_bad = (n < 2).float()
    walk_bad = ((n == 2) | (n == 0)).float()
    walking = _walk(env) * (command(env).lin_vel.norm(dim=-1) + command(env).ang_vel.abs() > 0.1).float()
    return stance_bad * (1.0 - walking) + walk_bad * walking


def feet_orientation(env: ManagerBasedRlEnv) -> torch.Tensor:
    """‖g_xy‖ of each foot, summed."""
    return _body_gravity(env, FOOT_BODIES)[..., :2].norm(dim=-1).sum(-1)


def feet_too_close(env: ManagerBasedRlEnv, min_distance: float) -> torch.Tensor:
    data = _data(env)
    b = ids(env, "body", FOOT_BODIES)
    d = (data.body_link_pos_w[:, b[0], :2] - data.body_link_pos_w[:, b[1], :2]).norm(dim=-1)
    return (d < min_distance).float()


def contact_no_vel(env: ManagerBasedRlEnv, stance_factor: float) -> torch.Tensor:
    """Σ of squared foot velocity while the foot touches the ground; × ``stance_factor`` in stance."""
    data = _data(env)
    b = ids(env, "body", FOOT_BODIES)
    v = data.body_link_lin_vel_w[:, b].square().sum(-1)
    out = (v * _contacts(env).float()).sum(-1)
    return out * (1.0 + (stance_factor - 1.0) * _stance(env))


def feet_air_time(env: ManagerBasedRlEnv, threshold: float, command_threshold: float) -> torch.Tensor:
    """Σ (air time − threshold) at each touchdown, while the walking command exceeds ``command_threshold``."""
    sensor: ContactSensor = env.scene[FEET_SENSOR]
    first = sensor.compute_first_contact(env.step_dt)[:, :2].float()
    air = sensor.data.last_air_time[:, :2]
    cmd = command(env)
    moving = ((cmd.lin_vel.norm(dim=-1) + cmd.ang_vel.abs()) > command_threshold).float() * _walk(env)
    return ((air - threshold) * first).sum(-1) * moving


def is_terminated(env: ManagerBasedRlEnv) -> torch.Tensor:
    """1 where the episode ended by a failure (not a time-out)."""
    return env.termination_manager.terminated.float()
