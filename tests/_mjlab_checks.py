"""Checks that need mjlab, run inside the mjlab environment by tests/test_mjlab_task.py.

Usage: ``.venv-mjlab/bin/python tests/_mjlab_checks.py LIBRARY.npz OUT_DIR``. Writes ``OUT_DIR/results.json``
(values read off the mjlab side) and ``OUT_DIR/parity.npz`` (inputs and outputs the test compares against ONNX).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def robot_constants() -> dict:
    from mjlab.entity import Entity

    from hero.robot import g1
    from hero.train.mjlab_task.robot_cfg import hero_g1_entity_cfg

    entity = Entity(hero_g1_entity_cfg())
    m = entity.spec.compile()
    acts = [m.joint(m.actuator_trnid[i, 0]).name for i in range(m.nu)]
    jids = [m.joint(n).id for n in g1.BODY_JOINTS]
    key = m.key_qpos[0]
    return {
        "mujoco_version": __import__("mujoco").__version__,
        "actuator_joints": acts,
        "entity_joints": list(entity.joint_names),
        "kp": m.actuator_gainprm[:, 0].tolist(),
        "kd": (-m.actuator_biasprm[:, 2]).tolist(),
        "forcerange": m.actuator_forcerange.tolist(),
        "joint_range": m.jnt_range[jids].tolist(),
        "armature": m.dof_armature[m.jnt_dofadr[jids]].tolist(),
        "default_pose": [float(key[m.jnt_qposadr[j]]) for j in jids],
        "pelvis_height": float(key[2]),
        "hinge_count": int(sum(1 for j in range(m.njnt) if m.jnt_type[j] == 3)),
    }


def env_checks(library: str) -> dict:
    import torch
    from mjlab.envs import ManagerBasedRlEnv
    from mjlab.rl import RslRlVecEnvWrapper
    from mjlab.tasks.registry import load_env_cfg

    from hero.train.mjlab_task import TASK_ID, layout
    from hero.train.mjlab_task import observations as obs
    from hero.train.mjlab_task.runner import RewardGroupEnv

    cfg = load_env_cfg(TASK_ID)
    cfg.scene.num_envs = 3
    cfg.commands["hero"].library_file = library
    env = ManagerBasedRlEnv(cfg=cfg, device="cpu")
    wrapped = RewardGroupEnv(RslRlVecEnvWrapper(env))
    torch.manual_seed(0)
    out: dict = {"max_group_sum_error": 0.0, "max_arm_target_error": 0.0, "max_newest_frame_error": 0.0}
    o = wrapped.get_observations()
    out["actor_dim"], out["critic_dim"] = int(o["actor"].shape[1]), int(o["critic"].shape[1])
    perm = layout.frame_major_index()
    for step in range(8):
        a = 0.3 * torch.randn(3, layout.NUM_ACTIONS)
        if step == 0:
            a.zero_()
        o, rew, dones, extras = wrapped.step(a)
        g = extras["reward_groups"]
        out["max_group_sum_error"] = max(out["max_group_sum_error"], float((g.sum(-1) - rew).abs().max()))
        # the arm targets are the reference plus scale·a (residual), read back from the actuator targets
        robot = env.scene["robot"]
        act = env.action_manager.get_term("joint_pos")
        scale = torch.as_tensor(layout.action_scale(), dtype=torch.float32)
        # process_actions formed the targets on the reference of that moment (kept by the action term)
        expected_arm = act.raw_action[:, layout.UPPER_SLICE] * scale[layout.UPPER_SLICE] + act.reference_arms
        got_arm = robot.data.joint_pos_target[:, layout.UPPER_SLICE] + robot.data.encoder_bias[:, layout.UPPER_SLICE]
        alive = ~dones.bool()
        if alive.any():
            err = float((got_arm - expected_arm)[alive].abs().max())
            out["max_arm_target_error"] = max(out["max_arm_target_error"], err)
        # the newest frame of the frame-major actor input equals the 14 terms computed now, in layout order
        frame_major = o["actor"].numpy()[:, perm]
        newest = frame_major[:, -layout.FRAME_DIM :]
        direct = []
        for t in layout.ACTOR_TERMS:
            v = getattr(obs, t.name)(env).clamp(-layout.OBS_CLIP, layout.OBS_CLIP) * t.scale
            direct.append(v.numpy())
        direct = np.concatenate(direct, axis=1)
        reset = dones.numpy().astype(bool)
        if (~reset).any():
            err = np.abs(newest[~reset] - direct[~reset]).max()
            out["max_newest_frame_error"] = max(out["max_newest_frame_error"], float(err))
    out["reward_terms"] = list(env.reward_manager.active_terms)
    env.close()
    return out


def student_parity(out_dir: Path) -> dict:
    import torch
    from tensordict import TensorDict
    from torch import nn

    from hero.train.mjlab_task import layout
    from hero.train.mjlab_task.dual_ppo import DualActorModel
    from hero.train.mjlab_task.rl_cfg import hero_ppo_cfg
    from hero.train.mjlab_task.student import STUDENT_FORMAT, apply_student, read_student_checkpoint

    torch.manual_seed(1)

    def mlp(n_out: int) -> nn.Sequential:
        return nn.Sequential(
            nn.Linear(layout.ACTOR_DIM, 512),
            nn.ELU(),
            nn.Linear(512, 256),
            nn.ELU(),
            nn.Linear(256, 128),
            nn.ELU(),
            nn.Linear(128, n_out),
        )

    student = nn.ModuleDict({"lower": mlp(layout.LOWER_ACTIONS), "upper": mlp(layout.UPPER_ACTIONS)})
    mean, std = torch.randn(layout.ACTOR_DIM), 0.5 + torch.rand(layout.ACTOR_DIM)
    path = out_dir / "student.pt"
    torch.save(
        {
            "format": STUDENT_FORMAT,
            "config": {
                "obs_dim": 675,
                "lower_dim": 15,
                "upper_dim": 14,
                "hidden_dims": [512, 256, 128],
                "activation": "elu",
                "input_layout": "frame_major",
            },
            "state_dict": student.state_dict(),
            "obs_mean": mean,
            "obs_std": std,
        },
        path,
    )
    cfg = hero_ppo_cfg().actor
    obs = TensorDict({"actor": torch.zeros(2, layout.ACTOR_DIM)}, batch_size=[2])
    actor = DualActorModel(
        obs,
        {"actor": ["actor"]},
        "actor",
        layout.NUM_ACTIONS,
        hidden_dims=cfg.hidden_dims,
        activation=cfg.activation,
        obs_normalization=True,
        distribution_cfg=dict(cfg.distribution_cfg),
    )
    apply_student(actor, read_student_checkpoint(path))
    actor.eval()
    x_frame = torch.randn(16, layout.ACTOR_DIM)
    x_term = x_frame[:, torch.as_tensor(layout.term_major_index())]
    with torch.no_grad():
        xs = (x_frame - mean) / std
        want = torch.cat([student["lower"](xs), student["upper"](xs)], dim=-1)
        got = actor(TensorDict({"actor": x_term}, batch_size=[16]))
    return {"student_max_error": float((got - want).abs().max())}


def train_smoke(library: str, out_dir: Path) -> dict:
    import time

    import torch
    from tensordict import TensorDict

    from hero.train.mjlab_task import layout, train
    from hero.train.mjlab_task.dual_ppo import DualActorModel
    from hero.train.mjlab_task.rl_cfg import hero_ppo_cfg

    t0 = time.perf_counter()
    train.main(
        [
            "--references",
            library,
            "--num-envs",
            "4",
            "--max-iterations",
            "2",
            "--device",
            "cpu",
            "--log-root",
            str(out_dir / "logs"),
            "--save-interval",
            "1",
        ]
    )
    seconds = time.perf_counter() - t0
    runs = sorted((out_dir / "logs" / "hero_ee_tracking").iterdir())
    run = runs[-1]
    ckpts = sorted(p.name for p in run.glob("model_*.pt"))
    state = torch.load(run / ckpts[-1], map_location="cpu", weights_only=False)
    cfg = hero_ppo_cfg().actor
    obs = TensorDict({"actor": torch.zeros(1, layout.ACTOR_DIM)}, batch_size=[1])
    actor = DualActorModel(
        obs,
        {"actor": ["actor"]},
        "actor",
        layout.NUM_ACTIONS,
        hidden_dims=cfg.hidden_dims,
        activation=cfg.activation,
        obs_normalization=True,
        distribution_cfg=dict(cfg.distribution_cfg),
    )
    actor.load_state_dict(state["actor_state_dict"])
    actor.eval()
    x_frame = torch.randn(8, layout.ACTOR_DIM)
    with torch.no_grad():
        y = actor(TensorDict({"actor": x_frame[:, torch.as_tensor(layout.term_major_index())]}, batch_size=[8]))
    np.savez(out_dir / "parity.npz", x_frame_major=x_frame.numpy(), actions=y.numpy())
    std = torch.cat(
        [state["actor_state_dict"]["distribution.std_lower"], state["actor_state_dict"]["distribution.std_upper"]]
    )
    return {
        "train_seconds": seconds,
        "checkpoints": ckpts,
        "onnx": str(run / "policy_deploy.onnx"),
        "iteration": int(state["iter"]),
        "critic_heads": sum(
            1 for k in state["critic_state_dict"] if k.startswith("mlp.heads.") and k.endswith(".0.weight")
        ),
        "std_changed": bool((std - torch.tensor([0.8] * 15 + [0.6] * 14)).abs().max() > 0),
        "optimizers": sorted(state["optimizer_state_dict"]),
    }


def main() -> int:
    library, out_dir = sys.argv[1], Path(sys.argv[2])
    out_dir.mkdir(parents=True, exist_ok=True)
    import mjlab.tasks  # noqa: F401  (imports the built-in tasks and the entry-point packages)
    from mjlab.tasks.registry import list_tasks

    results = {"tasks": list_tasks()}
    results["robot"] = robot_constants()
    results["env"] = env_checks(library)
    results["student"] = student_parity(out_dir)
    results["train"] = train_smoke(library, out_dir)
    (out_dir / "results.json").write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
