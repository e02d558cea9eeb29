"""Dual-actor, dual-critic PPO on rsl-rl 5.4.2 (the authors' ``hero_isaacsim/agents/ppo_dual``).

rsl-rl's PPO has one critic and one reward. Here the two reward groups (``env_cfg.REWARD_GROUPS``: upper,
lower) each get a critic, a GAE, normalised advantages, a clipped surrogate on their own head's log-probability,
an entropy bonus, an AdamW optimiser with its own adaptive learning rate (KL target per group) and gradient-norm
clipping; the losses are summed. Both actor heads read the same observation. Time-outs bootstrap each group
with its own critic. The per-group rewards arrive in ``extras["reward_groups"]`` (``runner.RewardGroupEnv``).
Column order of every per-group tensor: (upper, lower).
"""

from __future__ import annotations

import copy
from itertools import chain

import torch
from rsl_rl.algorithms import PPO
from rsl_rl.models import MLPModel
from rsl_rl.modules import MLP
from rsl_rl.modules.distribution import GaussianDistribution
from rsl_rl.storage import RolloutStorage
from rsl_rl.utils import resolve_callable, resolve_obs_groups, resolve_optimizer
from tensordict import TensorDict
from torch import nn
from torch.distributions import Normal

NUM_GROUPS = 2  # (upper, lower)


class TwoHeadMLP(nn.Module):
    """Two MLPs on the same input; output = [lower | upper] (the action order of BODY_JOINTS)."""

    def __init__(self, input_dim: int, lower_dim: int, upper_dim: int, hidden_dims, activation: str):
        super().__init__()
        self.lower = MLP(input_dim, lower_dim, hidden_dims, activation)
        self.upper = MLP(input_dim, upper_dim, hidden_dims, activation)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.lower(x), self.upper(x)], dim=-1)


class GroupGaussianDistribution(GaussianDistribution):
    """Diagonal Gaussian with one learnable std vector per head (initial 0.8 lower / 0.6 upper, the authors'
    ``agents/ppo_dual/modules.py``)."""

    def __init__(
        self,
        output_dim: int,
        lower_dim: int = 15,
        init_std_lower: float = 0.8,
        init_std_upper: float = 0.6,
        std_range: tuple[float, float] = (1e-6, 1e6),
    ):
        super().__init__(output_dim, init_std=1.0, std_range=std_range, std_type="scalar")
        if not 0 < lower_dim < output_dim:
            raise ValueError(f"lower_dim must lie in (0, {output_dim}), got {lower_dim}")
        del self.std_param
        self.lower_dim = lower_dim
        self.std_lower = nn.Parameter(init_std_lower * torch.ones(lower_dim))
        self.std_upper = nn.Parameter(init_std_upper * torch.ones(output_dim - lower_dim))

    def update(self, mlp_output: torch.Tensor) -> None:
        std = torch.cat([self.std_lower, self.std_upper]).clamp(self.std_range[0], self.std_range[1])
        self._distribution = Normal(mlp_output, std)

    def _by_group(self, x: torch.Tensor) -> torch.Tensor:
        k = self.lower_dim
        return torch.stack([x[..., k:].sum(-1), x[..., :k].sum(-1)], dim=-1)

    def group_log_prob(self, outputs: torch.Tensor) -> torch.Tensor:
        """(…, 2) log-probability of each head's part of ``outputs``, (upper, lower)."""
        return self._by_group(self._distribution.log_prob(outputs))

    def group_entropy(self) -> torch.Tensor:
        return self._by_group(self._distribution.entropy())

    def group_kl(self, old: tuple[torch.Tensor, ...], new: tuple[torch.Tensor, ...]) -> torch.Tensor:
        kl = torch.distributions.kl_divergence(Normal(old[0], old[1]), Normal(new[0], new[1]))
        return self._by_group(kl)


class DualActorModel(MLPModel):
    """rsl-rl actor with the two heads; ``distribution_cfg`` must name GroupGaussianDistribution."""

    def __init__(
        self,
        obs: TensorDict,
        obs_groups,
        obs_set: str,
        output_dim: int,
        hidden_dims=(512, 256, 128),
        activation: str = "elu",
        obs_normalization: bool = False,
        distribution_cfg: dict | None = None,
    ):
        super().__init__(
            obs, obs_groups, obs_set, output_dim, hidden_dims, activation, obs_normalization, distribution_cfg
        )
        if not isinstance(self.distribution, GroupGaussianDistribution):
            raise TypeError("DualActorModel needs distribution_cfg class_name GroupGaussianDistribution")
        k = self.distribution.lower_dim
        self.mlp = TwoHeadMLP(self._get_latent_dim(), k, output_dim - k, hidden_dims, activation)


class MultiHeadValue(nn.Module):
    """One value MLP per reward group, outputs side by side."""

    def __init__(self, input_dim: int, num_heads: int, hidden_dims, activation: str):
        super().__init__()
        self.heads = nn.ModuleList(MLP(input_dim, 1, hidden_dims, activation) for _ in range(num_heads))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.cat([h(x) for h in self.heads], dim=-1)


class DualCriticModel(MLPModel):
    """rsl-rl critic with one value head per reward group (``output_dim`` = number of groups)."""

    def __init__(
        self,
        obs: TensorDict,
        obs_groups,
        obs_set: str,
        output_dim: int,
        hidden_dims=(512, 256, 128),
        activation: str = "elu",
        obs_normalization: bool = False,
    ):
        super().__init__(obs, obs_groups, obs_set, output_dim, hidden_dims, activation, obs_normalization)
        self.mlp = MultiHeadValue(self._get_latent_dim(), output_dim, hidden_dims, activation)


class GroupRolloutStorage(RolloutStorage):
    """Rollout storage whose rewards, values, returns, advantages and log-probabilities have one column per
    reward group."""

    def __init__(
        self,
        num_envs: int,
        num_transitions_per_env: int,
        obs: TensorDict,
        actions_shape,
        device: str,
        num_groups: int = NUM_GROUPS,
    ):
        super().__init__("rl", num_envs, num_transitions_per_env, obs, actions_shape, device)
        shape = (num_transitions_per_env, num_envs, num_groups)
        for name in ("rewards", "values", "returns", "advantages", "actions_log_prob"):
            setattr(self, name, torch.zeros(shape, device=device))

    def add_transition(self, transition: RolloutStorage.Transition) -> None:
        if self.step >= self.num_transitions_per_env:
            raise OverflowError("rollout buffer overflow: call clear() before adding transitions")
        self.observations[self.step].copy_(transition.observations)
        self.actions[self.step].copy_(transition.actions)
        self.rewards[self.step].copy_(transition.rewards)
        self.dones[self.step].copy_(transition.dones.view(-1, 1))
        self.values[self.step].copy_(transition.values)
        self.actions_log_prob[self.step].copy_(transition.actions_log_prob)
        if self.distribution_params is None:
            self.distribution_params = tuple(
                torch.zeros(self.num_transitions_per_env, *p.shape, device=self.device)
                for p in transition.distribution_params
            )
        for i, p in enumerate(transition.distribution_params):
            self.distribution_params[i][self.step].copy_(p)
        self.step += 1


class DualCriticPPO(PPO):
    """PPO with one critic, one advantage, one optimiser and one learning-rate schedule per reward group."""

    actor: DualActorModel
    critic: DualCriticModel

    def __init__(self, actor: DualActorModel, critic: DualCriticModel, storage: GroupRolloutStorage, **kwargs):
        super().__init__(actor, critic, storage, **kwargs)
        dist = actor.distribution
        heads = critic.mlp.heads
        self.group_params = (  # (upper, lower)
            list(chain(actor.mlp.upper.parameters(), [dist.std_upper], heads[0].parameters())),
            list(chain(actor.mlp.lower.parameters(), [dist.std_lower], heads[1].parameters())),
        )
        opt = kwargs.get("optimizer", "adam")
        self.optimizers = [resolve_optimizer(opt)(p, lr=self.learning_rate) for p in self.group_params]
        self.optimizer = None  # the shared optimiser of PPO is not used
        self.learning_rates = [self.learning_rate] * NUM_GROUPS

    # ------------------------------------------------------------------ rollout
    def act(self, obs: TensorDict) -> torch.Tensor:
        t = self.transition
        t.hidden_states = (None, None)
        t.actions = self.actor(obs, stochastic_output=True).detach()
        t.values = self.critic(obs).detach()
        t.actions_log_prob = self.actor.distribution.group_log_prob(t.actions).detach()
        t.distribution_params = tuple(p.detach() for p in self.actor.output_distribution_params)
        t.observations = obs
        return t.actions

    def process_env_step(self, obs: TensorDict, rewards: torch.Tensor, dones: torch.Tensor, extras: dict) -> None:
        if "reward_groups" not in extras:
            raise KeyError("DualCriticPPO needs extras['reward_groups'] (N, 2): wrap the env in RewardGroupEnv")
        self.actor.update_normalization(obs)
        self.critic.update_normalization(obs)
        t = self.transition
        t.rewards = extras["reward_groups"].to(self.device).clone()
        t.dones = dones
        if "time_outs" in extras:  # bootstrap each group with its own critic
            t.rewards += self.gamma * t.values * extras["time_outs"].unsqueeze(1).to(self.device)
        self.storage.add_transition(t)
        t.clear()

    def compute_returns(self, obs: TensorDict) -> None:
        st = self.storage
        last_values = self.critic(obs).detach()
        advantage = torch.zeros_like(last_values)
        for step in reversed(range(st.num_transitions_per_env)):
            next_values = last_values if step == st.num_transitions_per_env - 1 else st.values[step + 1]
            alive = 1.0 - st.dones[step].float()
            delta = st.rewards[step] + alive * self.gamma * next_values - st.values[step]
            advantage = delta + alive * self.gamma * self.lam * advantage
            st.returns[step] = advantage + st.values[step]
        st.advantages = st.returns - st.values
        mean = st.advantages.mean(dim=(0, 1), keepdim=True)
        std = st.advantages.std(dim=(0, 1), keepdim=True)
        st.advantages = (st.advantages - mean) / (std + 1e-8)

    # ------------------------------------------------------------------ update
    def _adapt_learning_rates(self, kl: torch.Tensor) -> None:
        if self.desired_kl is None or self.schedule != "adaptive":
            return
        if self.is_multi_gpu:
            torch.distributed.all_reduce(kl, op=torch.distributed.ReduceOp.SUM)
            kl /= self.gpu_world_size
        for g in range(NUM_GROUPS):
            lr = self.learning_rates[g]
            if self.gpu_global_rank == 0:
                if kl[g] > self.desired_kl * 2.0:
                    lr = max(1e-5, lr / 1.5)
                elif 0.0 < kl[g] < self.desired_kl / 2.0:
                    lr = min(1e-2, lr * 1.5)
            if self.is_multi_gpu:
                lr_t = torch.tensor(lr, device=self.device)
                torch.distributed.broadcast(lr_t, src=0)
                lr = float(lr_t.item())
            self.learning_rates[g] = lr
            for pg in self.optimizers[g].param_groups:
                pg["lr"] = lr
        self.learning_rate = self.learning_rates[0]

    def update(self) -> dict[str, float]:
        stats = {k: torch.zeros(NUM_GROUPS, device=self.device) for k in ("value", "surrogate", "entropy", "kl")}
        n = 0
        for batch in self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs):
            self.actor(batch.observations, stochastic_output=True)
            dist = self.actor.distribution
            log_prob = dist.group_log_prob(batch.actions)
            entropy = dist.group_entropy()
            values = self.critic(batch.observations)
            with torch.no_grad():
                kl = dist.group_kl(batch.old_distribution_params, self.actor.output_distribution_params).mean(0)
            self._adapt_learning_rates(kl.clone())
            ratio = torch.exp(log_prob - batch.old_actions_log_prob)
            adv = batch.advantages
            surrogate = torch.max(-adv * ratio, -adv * ratio.clamp(1.0 - self.clip_param, 1.0 + self.clip_param))
            surrogate = surrogate.mean(0)
            if self.use_clipped_value_loss:
                clipped = batch.values + (values - batch.values).clamp(-self.clip_param, self.clip_param)
                value_loss = torch.max((values - batch.returns).square(), (clipped - batch.returns).square()).mean(0)
            else:
                value_loss = (batch.returns - values).square().mean(0)
            ent = entropy.mean(0)
            loss = (surrogate + self.value_loss_coef * value_loss - self.entropy_coef * ent).sum()
            for opt in self.optimizers:
                opt.zero_grad()
            loss.backward()
            if self.is_multi_gpu:
                self.reduce_parameters()
            for params, opt in zip(self.group_params, self.optimizers):
                nn.utils.clip_grad_norm_(params, self.max_grad_norm)
                opt.step()
            for k, v in (("value", value_loss), ("surrogate", surrogate), ("entropy", ent), ("kl", kl)):
                stats[k] += v.detach()
            n += 1
        self.storage.clear()
        out: dict[str, float] = {}
        for k, v in stats.items():
            for g, name in enumerate(("upper", "lower")):
                out[f"{k}_{name}"] = float(v[g] / max(n, 1))
        return out

    # ------------------------------------------------------------------ persistence
    def save(self) -> dict:
        return {
            "actor_state_dict": self._raw_actor.state_dict(),
            "critic_state_dict": self._raw_critic.state_dict(),
            "optimizer_state_dict": {
                "upper": self.optimizers[0].state_dict(),
                "lower": self.optimizers[1].state_dict(),
            },
            "learning_rates": list(self.learning_rates),
        }

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        load_cfg = load_cfg or {"actor": True, "critic": True, "optimizer": True, "iteration": True}
        if load_cfg.get("actor"):
            self._raw_actor.load_state_dict(loaded_dict["actor_state_dict"], strict=strict)
        if load_cfg.get("critic"):
            self._raw_critic.load_state_dict(loaded_dict["critic_state_dict"], strict=strict)
        if load_cfg.get("optimizer"):
            opt = loaded_dict["optimizer_state_dict"]
            self.optimizers[0].load_state_dict(opt["upper"])
            self.optimizers[1].load_state_dict(opt["lower"])
            self.learning_rates = list(loaded_dict.get("learning_rates", self.learning_rates))
            self.learning_rate = self.learning_rates[0]
        return bool(load_cfg.get("iteration", False))

    @staticmethod
    def construct_algorithm(obs: TensorDict, env, cfg: dict, device: str) -> DualCriticPPO:
        """Build actor, critic, storage and algorithm from the runner's config dict (rsl-rl's factory hook)."""
        alg_cfg = dict(cfg["algorithm"])
        alg_class = resolve_callable(alg_cfg.pop("class_name"))
        for key in ("rnd_cfg", "symmetry_cfg", "share_cnn_encoders"):
            alg_cfg.pop(key, None)
        cfg["algorithm"]["rnd_cfg"] = None  # the runner reads it
        actor_cfg, critic_cfg = copy.deepcopy(cfg["actor"]), copy.deepcopy(cfg["critic"])
        actor_class = resolve_callable(actor_cfg.pop("class_name"))
        critic_class = resolve_callable(critic_cfg.pop("class_name"))
        cfg["obs_groups"] = resolve_obs_groups(obs, cfg["obs_groups"], ["actor", "critic"])
        actor = actor_class(obs, cfg["obs_groups"], "actor", env.num_actions, **actor_cfg).to(device)
        critic = critic_class(obs, cfg["obs_groups"], "critic", NUM_GROUPS, **critic_cfg).to(device)
        print(f"Actor Model: {actor}\nCritic Model: {critic}")
        storage = GroupRolloutStorage(env.num_envs, cfg["num_steps_per_env"], obs, [env.num_actions], device)
        return alg_class(actor, critic, storage, device=device, multi_gpu_cfg=cfg["multi_gpu"], **alg_cfg)
