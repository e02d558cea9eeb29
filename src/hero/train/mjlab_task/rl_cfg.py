"""PPO configuration of the tracking task (paper appendix "Policy Training"; the authors'
``hero_isaacsim/config_values/experiment.py``)."""

from __future__ import annotations

from dataclasses import dataclass

from mjlab.rl import RslRlModelCfg, RslRlOnPolicyRunnerCfg, RslRlPpoAlgorithmCfg

from hero.train.mjlab_task import layout

_MODULE = "hero.train.mjlab_task.dual_ppo"


@dataclass
class HeroPpoRunnerCfg(RslRlOnPolicyRunnerCfg):
    """rsl-rl runner settings plus the student checkpoint the actor starts from ('' = random init)."""

    init_from: str = ""


def hero_ppo_cfg() -> HeroPpoRunnerCfg:
    hidden = (512, 256, 128)  # agents/ppo_dual/modules.py: [512, 256, 128] ELU, both actors and both critics
    return HeroPpoRunnerCfg(
        actor=RslRlModelCfg(
            class_name=f"{_MODULE}:DualActorModel",
            hidden_dims=hidden,
            activation="elu",
            obs_normalization=True,
            distribution_cfg={
                "class_name": f"{_MODULE}:GroupGaussianDistribution",
                "lower_dim": layout.LOWER_ACTIONS,
                "init_std_lower": 0.8,
                "init_std_upper": 0.6,
            },  # per-joint std 0.8 / 0.6 (hero_isaacsim/agents/ppo_dual/modules.py)
        ),
        critic=RslRlModelCfg(
            class_name=f"{_MODULE}:DualCriticModel", hidden_dims=hidden, activation="elu", obs_normalization=True
        ),
        algorithm=RslRlPpoAlgorithmCfg(
            class_name=f"{_MODULE}:DualCriticPPO",
            # paper appendix: AdamW, lr 1e-4, weight decay 1e-2 (torch's AdamW default); the rest as in
            # hero_isaacsim/config_values/experiment.py
            optimizer="adamw",
            learning_rate=1e-4,
            schedule="adaptive",
            desired_kl=0.01,
            num_learning_epochs=5,
            num_mini_batches=4,
            clip_param=0.2,
            gamma=0.99,
            lam=0.95,
            value_loss_coef=1.0,
            entropy_coef=0.01,
            max_grad_norm=1.0,
            use_clipped_value_loss=True,
        ),
        num_steps_per_env=24,
        max_iterations=20_000,  # paper appendix: 20 K iterations
        save_interval=500,
        experiment_name="hero_ee_tracking",
        logger="tensorboard",
        clip_actions=layout.ACTION_CLIP,
    )
