"""The tracking command: stand/walk mode, velocity and height commands, and the upper-body / palm reference
read from a library of HERO reference clips (``hero.train.reference_library``).

Command sampling follows the authors' default "h1" generator (``hero_isaacsim/managers/command/hero.py``):
P(walk) = 0.6; v ~ U[−1, 1]² with a 0.1 dead zone; yaw rate = clip(0.5·heading error, ±1) towards a
heading ~ U(±π); the upper-body reference is frozen with probability 0.3; resampled every 5 s; the reference
is read one frame ahead; a clip holds its last frame. The base-height command is the clip's planned pelvis
height h_t while standing (paper appendix reward table, "Base height exp" against h^base(Ref)); the authors'
h1 rule, 0.75 + U(−0.25, 0)·curriculum·(1 − walk) with a per-environment curriculum, is the option
``height_source="random"``. While walking the waist reference is zero and the palm reference is the clip's
zero-waist FK (``hero_isaacsim/utils/ee_residual.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import torch
from mjlab.managers.command_manager import CommandTerm, CommandTermCfg
from mjlab.utils.lab_api.math import wrap_to_pi

from hero.train.reference_library import load_library

if TYPE_CHECKING:
    from mjlab.entity import Entity
    from mjlab.envs import ManagerBasedRlEnv


@dataclass(kw_only=True)
class HeroCommandCfg(CommandTermCfg):
    """Settings of :class:`HeroCommand` (the authors' h1 generator unless noted)."""

    entity_name: str = "robot"
    library_file: str = "runs/ppo/references.npz"
    resampling_time_range: tuple[float, float] = (5.0, 5.0)  # resample every 5 s
    walk_probability: float = 0.6
    lin_vel_range: tuple[float, float] = (-1.0, 1.0)  # m/s, each of vx, vy
    lin_vel_dead_zone: float = 0.1  # m/s: a component below this is zero
    heading_range: tuple[float, float] = (-math.pi, math.pi)
    heading_stiffness: float = 0.5  # yaw rate = stiffness · heading error
    max_yaw_rate: float = 1.0  # rad/s
    freeze_probability: float = 0.3  # the upper-body reference stays at its first frame
    lookahead_frames: int = 1  # the reference is read one frame ahead
    height_source: Literal["reference", "random"] = "reference"
    nominal_height: float = 0.75  # m, h_cmd while walking (and the h1 rule's base)
    random_height_drop: tuple[float, float] = (-0.25, 0.0)  # m, h1 rule: 0.75 + U(−0.25, 0)·level·(1 − walk)
    # per-environment height curriculum of the h1 rule: starts at 0.1, +0.02 after an episode over 210 steps,
    # −0.01 after one under 200
    height_level_init: float = 0.1
    height_level_up: float = 0.02
    height_level_down: float = 0.01
    height_level_up_steps: int = 210
    height_level_down_steps: int = 200

    def __post_init__(self) -> None:
        if not 0.0 <= self.walk_probability <= 1.0 or not 0.0 <= self.freeze_probability <= 1.0:
            raise ValueError("walk_probability and freeze_probability must lie in [0, 1]")
        if self.lin_vel_range[0] > self.lin_vel_range[1] or self.lin_vel_dead_zone < 0:
            raise ValueError("lin_vel_range must have low ≤ high and lin_vel_dead_zone ≥ 0")
        if self.lookahead_frames < 0:
            raise ValueError("lookahead_frames must be ≥ 0")
        if self.height_source not in ("reference", "random"):
            raise ValueError(f"height_source must be 'reference' or 'random', got {self.height_source!r}")
        if not 0.3 <= self.nominal_height <= 1.0:
            raise ValueError(f"nominal_height must lie in [0.3, 1.0] m, got {self.nominal_height}")

    def build(self, env: ManagerBasedRlEnv) -> HeroCommand:
        return HeroCommand(self, env)


class HeroCommand(CommandTerm):
    """Per-environment mode, velocity, heading, height and reference-clip state."""

    cfg: HeroCommandCfg

    def __init__(self, cfg: HeroCommandCfg, env: ManagerBasedRlEnv):
        super().__init__(cfg, env)
        self.robot: Entity = env.scene[cfg.entity_name]
        lib = load_library(cfg.library_file)
        dev = self.device

        def t(x, dtype=torch.float32):
            return torch.as_tensor(x, dtype=dtype, device=dev)

        self._q = t(lib.q_body)
        self._h = t(lib.base_height)
        self._pp, self._pq = t(lib.palm_pos), t(lib.palm_quat)
        self._ppw, self._pqw = t(lib.palm_pos_walk), t(lib.palm_quat_walk)
        self._start, self._len = t(lib.clip_start, torch.long), t(lib.clip_length, torch.long)
        n = self.num_envs
        self.walk = torch.zeros(n, device=dev)
        self.lin_vel = torch.zeros(n, 2, device=dev)
        self.ang_vel = torch.zeros(n, device=dev)
        self.heading_target = torch.zeros(n, device=dev)
        self.height = torch.full((n,), cfg.nominal_height, device=dev)
        self.height_level = torch.full((n,), cfg.height_level_init, device=dev)
        self._height_drop = torch.zeros(n, device=dev)
        self.clip = torch.zeros(n, dtype=torch.long, device=dev)
        self.frame = torch.zeros(n, dtype=torch.long, device=dev)
        self.frozen = torch.zeros(n, dtype=torch.bool, device=dev)
        self.metrics["palm_position_error"] = torch.zeros(n, device=dev)

    # ------------------------------------------------------------------ reference at the current frame
    def _index(self) -> torch.Tensor:
        ahead = torch.minimum(self.frame + self.cfg.lookahead_frames, self._len[self.clip] - 1)
        return self._start[self.clip] + ahead

    @property
    def walking(self) -> torch.Tensor:
        """(N,) bool, True where the command is to walk."""
        return self.walk > 0.5

    @property
    def ref_waist(self) -> torch.Tensor:
        """(N, 3) reference waist angles (zero while walking)."""
        return self._q[self._index(), 12:15] * (~self.walking).unsqueeze(-1)

    @property
    def ref_arms(self) -> torch.Tensor:
        """(N, 14) reference arm joints (BODY_JOINTS 15–28)."""
        return self._q[self._index(), 15:29]

    @property
    def ref_palm_pos(self) -> torch.Tensor:
        """(N, 2, 3) reference palm positions in the pelvis frame, left then right."""
        i = self._index()
        return torch.where(self.walking[:, None, None], self._ppw[i], self._pp[i])

    @property
    def ref_palm_quat(self) -> torch.Tensor:
        """(N, 2, 4) reference palm orientations (w x y z) in the pelvis frame."""
        i = self._index()
        return torch.where(self.walking[:, None, None], self._pqw[i], self._pq[i])

    @property
    def command(self) -> torch.Tensor:
        """(N, 22): yaw rate, height, vx, vy, walk flag, waist (3), arms (14)."""
        return torch.cat(
            [
                self.ang_vel[:, None],
                self.height[:, None],
                self.lin_vel,
                self.walk[:, None],
                self.ref_waist,
                self.ref_arms,
            ],
            dim=-1,
        )

    # ------------------------------------------------------------------ CommandTerm
    def reset(self, env_ids):
        if isinstance(env_ids, torch.Tensor) and len(env_ids) > 0:
            self._update_height_level(env_ids)
        return super().reset(env_ids)

    def _update_height_level(self, env_ids: torch.Tensor) -> None:
        c = self.cfg
        steps = self._env.episode_length_buf[env_ids]
        level = self.height_level[env_ids]
        level = torch.where(steps > c.height_level_up_steps, level + c.height_level_up, level)
        level = torch.where(steps < c.height_level_down_steps, level - c.height_level_down, level)
        self.height_level[env_ids] = level.clamp(0.0, 1.0)

    def _resample_command(self, env_ids: torch.Tensor) -> None:
        c, k, dev = self.cfg, len(env_ids), self.device
        walk = (torch.rand(k, device=dev) < c.walk_probability).float()
        v = torch.empty(k, 2, device=dev).uniform_(*c.lin_vel_range)
        v = torch.where(v.abs() < c.lin_vel_dead_zone, torch.zeros_like(v), v)
        self.walk[env_ids] = walk
        self.lin_vel[env_ids] = v * walk[:, None]
        self.heading_target[env_ids] = torch.empty(k, device=dev).uniform_(*c.heading_range)
        self._height_drop[env_ids] = torch.empty(k, device=dev).uniform_(*c.random_height_drop)
        self.clip[env_ids] = torch.randint(0, int(self._start.shape[0]), (k,), device=dev)
        self.frame[env_ids] = 0
        self.frozen[env_ids] = torch.rand(k, device=dev) < c.freeze_probability
        self._update_command(env_ids)

    def _update_command(self, env_ids: torch.Tensor | None) -> None:
        c = self.cfg
        if env_ids is None:  # the per-step path: advance the clips that are not frozen, hold at the end
            step = (~self.frozen).long()
            self.frame = torch.minimum(self.frame + step, self._len[self.clip] - 1)
        heading = self.robot.data.heading_w
        err = wrap_to_pi(self.heading_target - heading)
        self.ang_vel = (c.heading_stiffness * err).clamp(-c.max_yaw_rate, c.max_yaw_rate) * self.walk
        if c.height_source == "reference":
            stance_h = self._h[self._index()]
        else:
            stance_h = c.nominal_height + self._height_drop * self.height_level
        self.height = torch.where(self.walking, torch.full_like(stance_h, c.nominal_height), stance_h)

    def _update_metrics(self) -> None:
        from hero.train.mjlab_task.observations import palm_pose_in_pelvis

        pos, _ = palm_pose_in_pelvis(self._env)
        err = (pos - self.ref_palm_pos).norm(dim=-1).mean(dim=-1)
        self.metrics["palm_position_error"] = err * (~self.walking)
