"""The action term: 29 joint-position targets, legs + waist about the default pose, arms as a residual on the
reference (layout module docstring; ``model_hero.json`` ``hero_residual_upper_v1``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from mjlab.envs.mdp.actions import JointPositionAction, JointPositionActionCfg

from hero.train.mjlab_task import layout
from hero.train.mjlab_task.observations import command

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv


@dataclass(kw_only=True)
class ResidualArmActionCfg(JointPositionActionCfg):
    """Joint-position action whose arm targets are q_ref + scale·a instead of q_default + scale·a."""

    def build(self, env: ManagerBasedRlEnv) -> ResidualArmAction:
        return ResidualArmAction(self, env)


class ResidualArmAction(JointPositionAction):
    def __init__(self, cfg: ResidualArmActionCfg, env: ManagerBasedRlEnv):
        super().__init__(cfg, env)
        self._arms = torch.tensor(layout.RESIDUAL_JOINTS, dtype=torch.long, device=self.device)
        self.reference_arms = torch.zeros(self.num_envs, len(layout.RESIDUAL_JOINTS), device=self.device)

    def process_actions(self, actions: torch.Tensor) -> None:
        super().process_actions(actions)
        ref = command(self._env).ref_arms
        self.reference_arms = ref.clone()  # the reference these targets were formed on
        self._processed_actions[:, self._arms] += ref - self._offset[:, self._arms]
