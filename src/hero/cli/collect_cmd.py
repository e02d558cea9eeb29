"""`hero collect`: MOCAP data collection on the digital twin (paper §3.2)."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path


def add_parser(sub) -> None:
    from hero.cli.main import finite_float
    from hero.tasks.collect import PAPER_HOURS, PAPER_TRAIN_FRACTION

    p = sub.add_parser("collect", help="sweep the palms through the workspace on the twin; record encoders, IMU, MOCAP")
    p.add_argument("--hours", type=finite_float, default=PAPER_HOURS, help="simulated hours (paper: 3)")
    p.add_argument("--minutes", type=finite_float, default=None, help="simulated minutes instead of --hours")
    p.add_argument("--quick", action="store_true", help="two 10 s chunks (one train, one validation), for tests")
    p.add_argument(
        "--train-fraction",
        type=finite_float,
        default=PAPER_TRAIN_FRACTION,
        help="leading share of the run used for training (paper: 2 h of 3)",
    )
    p.add_argument("--chunk-seconds", type=finite_float, default=60.0, help="simulated seconds per chunk file")
    p.add_argument("--robot", default="twin-a", help="twin-a | twin-b | twin-c | twin:<seed> | nominal (no deviations)")
    p.add_argument("--seed", type=int, default=0, help="seed of the target sweep")
    p.add_argument("--noise", action="store_true", help="encoder and IMU noise on top of the twin's deviations")
    p.add_argument("--workers", type=int, default=1, help="worker processes (chunks are independent)")
    p.add_argument("--out", default="runs/collect", help="output folder; rerunning the same command resumes")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hero.errors import InvalidInputError
    from hero.tasks.collect import CollectConfig, load_dataset, run_collect, summarize

    if not 1 <= args.workers <= 64:
        raise InvalidInputError(f"--workers must lie in [1, 64], got {args.workers}")
    hours, chunk = args.hours, args.chunk_seconds
    if args.quick:
        hours, chunk = 20.0 / 3600, 10.0
    elif args.minutes is not None:
        hours = args.minutes / 60
    cfg = CollectConfig(
        hours=hours,
        train_fraction=args.train_fraction,
        chunk_seconds=chunk,
        robot=args.robot,
        seed=args.seed,
        sensor_noise=args.noise,
    )
    out = Path(args.out)
    command = "hero " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    run_collect(cfg, out, workers=args.workers, command=command)
    summary = summarize(load_dataset(out), out)
    print(summary)
    return 0
