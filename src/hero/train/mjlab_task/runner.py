"""The training runner: mjlab's on-policy runner with per-group rewards, the dual-critic PPO, the optional
student initialisation and the deploy ONNX written next to every checkpoint."""

from __future__ import annotations

from pathlib import Path

import torch
from mjlab.rl import MjlabOnPolicyRunner

from hero.train.mjlab_task.env_cfg import REWARD_GROUPS, reward_group
from hero.train.mjlab_task.export import export_onnx
from hero.train.mjlab_task.student import apply_student, read_student_checkpoint

DEPLOY_ONNX = "policy_deploy.onnx"


class RewardGroupEnv:
    """Wraps mjlab's rsl-rl env: ``step`` also returns ``extras["reward_groups"]`` (N, groups), each group's share
    of the step reward (the reward manager's per-term rates × the step dt), in REWARD_GROUPS order."""

    def __init__(self, env):
        self.env = env
        self.num_envs, self.num_actions = env.num_envs, env.num_actions
        self.max_episode_length, self.device = env.max_episode_length, env.device
        rm = env.unwrapped.reward_manager
        masks = [[reward_group(name) == g for g in REWARD_GROUPS] for name in rm.active_terms]
        self._masks = torch.tensor(masks, dtype=torch.float32, device=env.unwrapped.device)
        self._dt = env.unwrapped.step_dt

    @property
    def cfg(self):
        return self.env.cfg

    @property
    def unwrapped(self):
        return self.env.unwrapped

    @property
    def episode_length_buf(self):
        return self.env.episode_length_buf

    @episode_length_buf.setter
    def episode_length_buf(self, value) -> None:
        self.env.episode_length_buf = value

    def get_observations(self):
        return self.env.get_observations()

    def reset(self):
        return self.env.reset()

    def group_rewards(self) -> torch.Tensor:
        # _step_reward: the reward manager's per-term rates of the last step (weight · value, NaN-cleaned)
        return (self.env.unwrapped.reward_manager._step_reward * self._dt) @ self._masks

    def step(self, actions: torch.Tensor):
        obs, rew, dones, extras = self.env.step(actions)
        extras["reward_groups"] = self.group_rewards()
        return obs, rew, dones, extras

    def close(self) -> None:
        self.env.close()


class HeroPpoRunner(MjlabOnPolicyRunner):
    """Runner for ``Hero-EE-Tracking-G1``; ``train_cfg["init_from"]`` (a student checkpoint) seeds the actor."""

    def __init__(self, env, train_cfg: dict, log_dir: str | None = None, device: str = "cpu"):
        init_from = train_cfg.pop("init_from", "") or ""
        super().__init__(RewardGroupEnv(env), train_cfg, log_dir, device)
        if init_from:
            apply_student(self.alg.actor, read_student_checkpoint(init_from))
            print(f"[INFO] actor initialised from the student checkpoint {init_from}")

    def save(self, path: str, infos=None) -> None:
        super().save(path, infos)
        export_onnx(self.alg.get_policy(), Path(path).parent / DEPLOY_ONNX, run_path=str(Path(path).parent))
