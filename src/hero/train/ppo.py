"""``hero train policy --algo ppo``: train the tracking policy with PPO on mjlab (MuJoCo-Warp, rsl-rl).

mjlab 1.6 pins its own MuJoCo (~=3.11) and rsl-rl (==5.4.2), while HERO's core runs on its own MuJoCo, so the
PPO route lives in a second virtual environment, ``.venv-mjlab`` (``make mjlab-env``: torch first, then
mjlab, then HERO itself without dependencies). This command re-executes the trainer
``python -m hero.train.mjlab_task.train`` in that environment, or says how to create it.
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

from hero.errors import InvalidInputError, MissingEnvironmentError

MJLAB_PYTHON_ENV_VAR = "HERO_MJLAB_PYTHON"
DEFAULT_VENV = ".venv-mjlab"
DEVICES = ("cuda", "cpu")


@dataclass(frozen=True)
class PpoConfig:
    """One PPO run (4096 environments: the authors' ``hero_isaacsim/config_values/experiment.py``; 20 K
    iterations: paper appendix)."""

    references: str = "runs/ppo/references.npz"
    out: str = "runs/ppo"
    device: str = "cuda"
    num_envs: int = 4096
    max_iterations: int = 20_000
    gpus: str = "0"  # comma-separated GPU ids or "all"
    init_from: str | None = None  # a student checkpoint (hero.train.mjlab_task.student) to start from
    seed: int = 42
    save_interval: int | None = None  # iterations between checkpoints (None: the task's 500)

    def __post_init__(self) -> None:
        if self.device not in DEVICES:
            raise InvalidInputError(f"--device must be one of {DEVICES}, got {self.device!r}")
        if not 1 <= self.num_envs <= 65_536:
            raise InvalidInputError(f"--num-envs must lie in [1, 65536], got {self.num_envs}")
        if not 1 <= self.max_iterations <= 1_000_000:
            raise InvalidInputError(f"--max-iterations must lie in [1, 1000000], got {self.max_iterations}")
        if self.gpus != "all" and not all(g.strip().isdigit() for g in self.gpus.split(",")):
            raise InvalidInputError(f"--gpus must be comma-separated GPU ids or 'all', got {self.gpus!r}")
        if self.device == "cpu" and self.gpus not in ("0", ""):
            raise InvalidInputError("--gpus applies to --device cuda only")
        if self.save_interval is not None and not 1 <= self.save_interval <= 1_000_000:
            raise InvalidInputError(f"--save-interval must lie in [1, 1000000], got {self.save_interval}")
        if not Path(self.references).is_file():
            raise InvalidInputError(
                f"reference library {self.references} not found; build it with `hero train references --out "
                f"{self.references}`"
            )
        if not zipfile.is_zipfile(self.references):  # an NPZ is a zip archive of arrays
            raise InvalidInputError(
                f"{self.references} is not a reference library (an NPZ from `hero train references`)"
            )
        if self.init_from is not None and not Path(self.init_from).is_file():
            raise InvalidInputError(f"--init-from checkpoint not found: {self.init_from}")


DEFAULT_OUT = "runs/ppo"  # log root: checkpoints, ONNX, tensorboard
DEFAULT_SEED = 42


def add_ppo_arguments(parser: argparse.ArgumentParser) -> None:
    """The PPO-only options of ``hero train policy --algo ppo`` (``--out`` and ``--seed`` are the command's own)."""
    parser.add_argument("--device", choices=DEVICES, default="cuda", help="where MuJoCo-Warp and PPO run")
    parser.add_argument("--num-envs", type=int, default=4096, help="parallel environments (default: 4096)")
    parser.add_argument("--max-iterations", type=int, default=20_000, help="PPO iterations (default: 20000)")
    parser.add_argument("--gpus", default="0", help="GPU ids, comma-separated, or 'all' (several: mjlab's launcher)")
    parser.add_argument("--init-from", default=None, help="student checkpoint to initialise the actor from")
    parser.add_argument("--references", default="runs/ppo/references.npz", help="reference library NPZ")
    parser.add_argument("--save-interval", type=int, default=None, help="iterations between checkpoints")


def config_from_args(args: argparse.Namespace) -> PpoConfig:
    out = args.out if args.out is not None else DEFAULT_OUT
    seed = args.seed if args.seed is not None else DEFAULT_SEED
    return PpoConfig(
        references=args.references,
        out=out,
        device=args.device,
        num_envs=args.num_envs,
        max_iterations=args.max_iterations,
        gpus=args.gpus,
        init_from=args.init_from,
        seed=seed,
        save_interval=args.save_interval,
    )


def mjlab_python() -> Path:
    """The interpreter of the mjlab environment: ``$HERO_MJLAB_PYTHON``, else ``.venv-mjlab`` of the checkout."""
    env = os.environ.get(MJLAB_PYTHON_ENV_VAR)
    if env:
        p = Path(env)
    else:
        root = Path(__file__).resolve().parents[3]  # src/hero/train/ppo.py → the checkout
        p = root / DEFAULT_VENV / "bin" / "python"
    if not p.is_file():
        raise MissingEnvironmentError(
            f"the mjlab environment is missing ({p}); create it with `make mjlab-env` (on a GPU machine: "
            f"`make mjlab-env TORCH=torch`) or point {MJLAB_PYTHON_ENV_VAR} at its python"
        )
    return p


def trainer_command(cfg: PpoConfig, python: Path) -> list[str]:
    cmd = [
        str(python),
        "-m",
        "hero.train.mjlab_task.train",
        "--references",
        str(Path(cfg.references).resolve()),
        "--num-envs",
        str(cfg.num_envs),
        "--max-iterations",
        str(cfg.max_iterations),
        "--device",
        cfg.device,
        "--gpus",
        cfg.gpus,
        "--log-root",
        str(Path(cfg.out).resolve()),
        "--seed",
        str(cfg.seed),
    ]
    if cfg.init_from:
        cmd += ["--init-from", str(Path(cfg.init_from).resolve())]
    if cfg.save_interval is not None:
        cmd += ["--save-interval", str(cfg.save_interval)]
    return cmd


def run_ppo(cfg: PpoConfig) -> int:
    """Run the trainer in the mjlab environment; its exit status."""
    cmd = trainer_command(cfg, mjlab_python())
    print("hero: " + " ".join(shlex.quote(c) for c in cmd), file=sys.stderr)
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    return subprocess.call(cmd, env=env)
