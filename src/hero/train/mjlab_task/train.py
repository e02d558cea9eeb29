"""Entry point inside the mjlab environment: ``python -m hero.train.mjlab_task.train …`` trains
``Hero-EE-Tracking-G1`` with mjlab's launcher (one process per GPU through torchrunx when several are given).
``hero train policy --algo ppo`` builds this command line (``hero.train.ppo``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def parse(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m hero.train.mjlab_task.train")
    p.add_argument("--references", required=True, help="reference library NPZ (hero train references)")
    p.add_argument("--num-envs", type=int, required=True)
    p.add_argument("--max-iterations", type=int, required=True)
    p.add_argument("--device", choices=("cpu", "cuda"), required=True)
    p.add_argument("--gpus", default="0", help="comma-separated GPU ids or 'all' (cuda only)")
    p.add_argument("--init-from", default="")
    p.add_argument("--log-root", required=True)
    p.add_argument("--seed", type=int, default=42)
    p.add_argument("--save-interval", type=int, default=None)
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    from mjlab.scripts.train import TrainConfig, launch_training

    from hero.train.mjlab_task import TASK_ID, register

    register()
    cfg = TrainConfig.from_task(TASK_ID)
    cfg.env.scene.num_envs = args.num_envs
    cfg.env.commands["hero"].library_file = str(Path(args.references).resolve())
    cfg.agent.max_iterations = args.max_iterations
    cfg.agent.seed = args.seed
    cfg.agent.init_from = str(Path(args.init_from).resolve()) if args.init_from else ""
    if args.save_interval is not None:
        cfg.agent.save_interval = args.save_interval
    gpu_ids = (
        None if args.device == "cpu" else ("all" if args.gpus == "all" else [int(g) for g in args.gpus.split(",")])
    )
    cfg = TrainConfig(**{**cfg.__dict__, "log_root": str(Path(args.log_root).resolve()), "gpu_ids": gpu_ids})
    launch_training(task_id=TASK_ID, args=cfg)
    return 0


if __name__ == "__main__":
    sys.exit(main())
