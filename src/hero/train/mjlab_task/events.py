"""Custom randomisation event and the penalty curriculum of the tracking task (the authors'
``hero_isaacsim/config_values/randomization.py``, ``curriculum.py``)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from mjlab.managers.event_manager import RecomputeLevel, requires_model_fields

from hero.train.mjlab_task.observations import ids

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv


@requires_model_fields("body_mass", recompute=RecomputeLevel.set_const)
def scaled_added_mass(
    env: ManagerBasedRlEnv,
    env_ids: torch.Tensor | None,
    bodies: tuple[str, ...],
    scale_range: tuple[float, float],
    add_range: tuple[float, float],
) -> None:
    """mass = default mass · U(scale_range) + U(add_range) kg, per environment and body (clamped ≥ 10 g)."""
    robot = env.scene["robot"]
    if env_ids is None:
        env_ids = torch.arange(env.num_envs, device=env.device)
    local = ids(env, "body", tuple(bodies))
    body_ids = robot.indexing.body_ids[local].long()
    default = env.sim.get_default_field("body_mass")[body_ids]
    shape = (len(env_ids), len(local))
    scale = torch.empty(shape, device=env.device).uniform_(*scale_range)
    add = torch.empty(shape, device=env.device).uniform_(*add_range)
    env.sim.model.body_mass[env_ids[:, None], body_ids] = (default * scale + add).clamp(min=0.01)


class penalty_curriculum:
    """Scales the tagged penalty terms' weights by one shared factor (``hero_isaacsim/config_values/curriculum.py``).

    The factor starts at ``initial`` and, at every reset, is multiplied by (1 − rate) when the resetting
    episodes averaged fewer than ``short_steps`` steps and by (1 + rate) when more than ``long_steps``; it stays
    in [low, high].
    """

    def __init__(self, cfg, env: ManagerBasedRlEnv):
        p = cfg.params
        self.terms = tuple(p["terms"])
        self.scale = float(p["initial"])
        self._base = {name: env.reward_manager.get_term_cfg(name).weight for name in self.terms}
        self._apply(env)

    def _apply(self, env: ManagerBasedRlEnv) -> None:
        for name, w in self._base.items():
            env.reward_manager.get_term_cfg(name).weight = w * self.scale

    def __call__(
        self,
        env: ManagerBasedRlEnv,
        env_ids,
        terms,
        initial: float,
        rate: float,
        short_steps: int,
        long_steps: int,
        low: float,
        high: float,
    ) -> torch.Tensor:
        steps = env.episode_length_buf[env_ids].float()
        if steps.numel() > 0 and float(steps.max()) > 0:
            mean = float(steps.mean())
            if mean < short_steps:
                self.scale *= 1.0 - rate
            elif mean > long_steps:
                self.scale *= 1.0 + rate
            self.scale = min(max(self.scale, low), high)
            self._apply(env)
        return torch.tensor(self.scale)
