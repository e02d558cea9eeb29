"""π_t's network (paper §3.1; the authors' ``hero_isaacsim/agents/ppo_dual/modules.py``): two MLPs of 512-256-128
ELU units read the same observation; the lower head gives the 15 leg and waist actions, the upper head the 14
arm actions, concatenated into the 29 of the G1's joint order.

Optional parts, both baked into the exported graph so the ONNX model takes the raw observation:
- an observation normaliser (mean, std per input, as rsl-rl's ``obs_normalization``);
- an output scale and offset per action, and a skip that adds the previous action (the newest frame's
  ``actions`` term) to the arms' (or all) outputs: those heads then predict the change of the action. Off by
  default (the PPO route's plain actor); the DAgger route uses it on the arms (docs/decisions.md, "the DAgger
  student's arm skip").
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

from hero.control.policy_contract import ACTION_DIM, LAST_ACTION_COLUMNS, LOWER_ACTIONS, OBS_DIM, UPPER_ACTIONS
from hero.errors import InvalidInputError

HIDDEN = (512, 256, 128)  # paper §3.1 / ppo_dual/modules.py: three hidden layers
SKIPS = ("none", "arms", "all")  # which outputs get the previous action added


@dataclass(frozen=True)
class NetworkConfig:
    obs_dim: int = OBS_DIM
    hidden: tuple[int, ...] = HIDDEN
    action_skip: str = "none"  # one of SKIPS

    def __post_init__(self) -> None:
        if self.obs_dim < 1 or not self.hidden or any(h < 1 for h in self.hidden):
            raise InvalidInputError(f"network sizes must be positive, got obs {self.obs_dim}, hidden {self.hidden}")
        if self.action_skip not in SKIPS:
            raise InvalidInputError(f"action_skip must be one of {SKIPS}, got {self.action_skip!r}")
        if self.action_skip != "none" and self.obs_dim != OBS_DIM:
            raise InvalidInputError(
                f"the action skip reads the contract's observation layout; obs_dim must be {OBS_DIM}"
            )

    def skip_mask(self) -> np.ndarray:
        """(29,) 1 where the previous action is added to the output."""
        m = np.zeros(ACTION_DIM, dtype=np.float32)
        if self.action_skip == "all":
            m[:] = 1.0
        elif self.action_skip == "arms":
            m[UPPER_ACTIONS] = 1.0
        return m


def mlp(n_in: int, hidden: tuple[int, ...], n_out: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for h in hidden:
        layers += [nn.Linear(n_in, h), nn.ELU()]
        n_in = h
    layers.append(nn.Linear(n_in, n_out))
    return nn.Sequential(*layers)


class DualActor(nn.Module):
    """obs (…, obs_dim) → actions (…, 29): lower head (legs + waist, 15) and upper head (arms, 14)."""

    def __init__(self, cfg: NetworkConfig | None = None):
        super().__init__()
        self.cfg = cfg or NetworkConfig()
        n_lower = LOWER_ACTIONS.stop - LOWER_ACTIONS.start
        n_upper = UPPER_ACTIONS.stop - UPPER_ACTIONS.start
        self.lower = mlp(self.cfg.obs_dim, self.cfg.hidden, n_lower)
        self.upper = mlp(self.cfg.obs_dim, self.cfg.hidden, n_upper)
        self.register_buffer("obs_mean", torch.zeros(self.cfg.obs_dim))
        self.register_buffer("obs_std", torch.ones(self.cfg.obs_dim))
        self.register_buffer("action_mean", torch.zeros(ACTION_DIM))
        self.register_buffer("action_std", torch.ones(ACTION_DIM))
        self.register_buffer("skip_columns", torch.as_tensor(LAST_ACTION_COLUMNS, dtype=torch.long))
        self.register_buffer("skip_mask", torch.as_tensor(self.cfg.skip_mask()))

    def set_normalization(self, obs_mean, obs_std, action_mean, action_std, min_std: float = 1e-4) -> None:
        """Fix the input normaliser and the output scale (numpy or torch arrays)."""
        with torch.no_grad():
            self.obs_mean.copy_(torch.as_tensor(obs_mean, dtype=torch.float32))
            self.obs_std.copy_(torch.as_tensor(obs_std, dtype=torch.float32).clamp_min(min_std))
            self.action_mean.copy_(torch.as_tensor(action_mean, dtype=torch.float32))
            self.action_std.copy_(torch.as_tensor(action_std, dtype=torch.float32).clamp_min(min_std))

    def heads(self, obs: torch.Tensor) -> torch.Tensor:
        """The two heads' normalised outputs (…, 29), before the output scale and the skip."""
        x = (obs - self.obs_mean) / self.obs_std
        return torch.cat([self.lower(x), self.upper(x)], dim=-1)

    def base(self, obs: torch.Tensor) -> torch.Tensor:
        """What the heads' output is added to: the output offset, plus the previous action with the skip."""
        out = self.action_mean.expand(obs.shape[:-1] + (ACTION_DIM,))
        if self.cfg.action_skip != "none":
            out = out + obs.index_select(-1, self.skip_columns) * self.skip_mask
        return out

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.base(obs) + self.heads(obs) * self.action_std

    def config_dict(self) -> dict:
        return asdict(self.cfg)

    @classmethod
    def from_config(cls, d: dict) -> DualActor:
        d = dict(d)
        d["hidden"] = tuple(d.get("hidden", HIDDEN))
        return cls(NetworkConfig(**d))
