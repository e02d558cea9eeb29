"""`hero train recognizer`: render randomised table-top scenes and train the embedded perception's image model."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path


def add_parser(tsub) -> None:
    from hero.train.recognizer import RecognizerDataConfig, RecognizerTrainConfig

    d, t = RecognizerDataConfig(), RecognizerTrainConfig()
    p = tsub.add_parser(
        "recognizer",
        help="the embedded perception's recogniser, on rendered scenes "
        "(seeds from 10000, disjoint from the benchmarks')",
    )
    p.add_argument("--out", default="runs/recognizer", help="folder for the rendered shards, weights and record")
    p.add_argument("--scenes", type=int, default=d.scenes, help=f"scenes to render (default: {d.scenes})")
    p.add_argument("--views", type=int, default=d.views, help=f"camera poses per scene (default: {d.views})")
    p.add_argument(
        "--first-seed",
        type=int,
        default=d.first_seed,
        help=f"first scene seed (default: {d.first_seed}; the benchmarks use seeds below 1000)",
    )
    p.add_argument("--epochs", type=int, default=t.epochs, help=f"training epochs (default: {t.epochs})")
    p.add_argument("--seed", type=int, default=t.seed, help="training seed")
    p.add_argument("--quick", action="store_true", help="2 scenes, 1 view, 1 epoch (for tests)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hero.train.recognizer import (
        RecognizerDataConfig,
        RecognizerTrainConfig,
        run_training,
    )

    scenes, views, epochs = (2, 1, 1) if args.quick else (args.scenes, args.views, args.epochs)
    data = RecognizerDataConfig(scenes=scenes, views=views, first_seed=args.first_seed)
    train = RecognizerTrainConfig(epochs=epochs, seed=args.seed)
    out = Path(args.out)
    command = (
        "hero " + " ".join(shlex.quote(a) for a in sys.argv[1:])
        if sys.argv[1:2] == ["train"]
        else shlex.join(
            [
                "hero",
                "train",
                "recognizer",
                "--out",
                str(out),
                "--scenes",
                str(scenes),
                "--views",
                str(views),
                "--first-seed",
                str(args.first_seed),
                "--epochs",
                str(epochs),
                "--seed",
                str(args.seed),
            ]
        )
    )
    meta = run_training(data, train, out, command=command)
    print(
        f"recogniser: {meta['data']['crops']} crops from {scenes} scenes × {views} views "
        f"(seeds {meta['data']['scene_seeds'][0]}–{meta['data']['scene_seeds'][1]}), rendered in "
        f"{meta['render_wall_s'] if meta['render_wall_s'] is not None else '?'} s, trained {epochs} epochs in "
        f"{meta['train_wall_s']:.0f} s; "
        f"validation accuracy {meta['final_val_accuracy'] if meta['final_val_accuracy'] is not None else '–'}; "
        f"wrote {out}/recognizer.pt and recognizer.json"
    )
    return 0
