"""`hero train fk|odometry|policy|references`: η (residual FK) or ξ (residual leg odometry) on a MOCAP collection;
the tracking policy π_t; the reference-clip library its training reads."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("train", help="train the learned forward models on a `hero collect` folder (paper §3.2)")
    tsub = p.add_subparsers(dest="model", required=True, parser_class=type(p))
    for kind, helptext in (("fk", "η: residual FK of a palm (input: waist + arm encoders and FK)"),
                           ("odometry", "ξ: residual leg odometry (input: leg encoders at t and 0, and O_FK)")):
        t = tsub.add_parser(kind, help=helptext)
        t.add_argument("--data", default="runs/collect", help="a `hero collect` output folder")
        t.add_argument("--out", default="runs/train", help="folder for checkpoints, curves and histories")
        t.add_argument("--no-residual", action="store_true", help="regress the pose directly (Table 6 baseline)")
        if kind == "fk":
            t.add_argument("--hands", nargs="+", default=["left", "right"], choices=["left", "right"])
        else:
            t.add_argument("--leg", default="left", choices=["left", "right"])
            t.add_argument("--imu", action="store_true",
                           help="also feed the IMU gravity direction at t and 0 (not in the paper; see docs/decisions.md)")
            t.add_argument("--both-legs", action="store_true",
                           help="also feed the other leg's encoders at t and 0 (not in the paper; see docs/decisions.md)")
            t.add_argument("--start-anchor-fraction", type=float, default=None,
                           help="share of training pairs that begin where a trajectory starts, the robot standing "
                                "(default: 0.3; 0 = uniform pairs only)")
        t.add_argument("--epochs", type=int, default=None, help="training epochs (default: 40)")
        t.add_argument("--hidden", type=int, default=256, help="hidden width of the 3-layer MLP")
        t.add_argument("--seed", type=int, default=0)
        t.add_argument("--quick", action="store_true", help="3 epochs of small batches (for tests)")
        t.set_defaults(func=run, kind=kind)
    from hero.train.ppo import add_ppo_arguments
    from hero.train.reference_library import add_library_arguments

    pol = tsub.add_parser("policy", help="the tracking policy π_t (paper §3.1): PPO on mjlab (needs `make mjlab-env`)")
    add_ppo_arguments(pol)
    pol.set_defaults(func=run_policy)
    ref = tsub.add_parser("references", help="reach reference clips from HERO's IK and planner, for policy training")
    add_library_arguments(ref)
    ref.set_defaults(func=run_references)
    from hero.cli import train_recognizer_cmd

    train_recognizer_cmd.add_parser(tsub)


def run_policy(args: argparse.Namespace) -> int:
    from hero.train.ppo import config_from_args, run_ppo

    return run_ppo(config_from_args(args))


def run_references(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from hero.train.reference_library import build_library, library_config_from_args, save_library

    cfg = library_config_from_args(args)
    command = "hero " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    with tqdm(total=cfg.clips, desc="reference clips", unit="clip", file=sys.stderr) as bar:
        arrays = build_library(cfg, progress=lambda done, total: bar.update(done - bar.n))
    path = save_library(arrays, args.out, command)
    frames = int(arrays["clip_length"].sum())
    print(f"wrote {path}: {cfg.clips} clips, {frames} frames ({frames * float(arrays['dt']):.0f} s of reference), "
          f"{int(arrays['rejected_targets'])} targets redrawn, {float(arrays['build_seconds']):.1f} s")
    return 0


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from hero.errors import InvalidInputError
    from hero.estimation.learned import ModelConfig, checkpoint_name, train_model, write_history
    from hero.tasks.collect import load_dataset

    epochs = 3 if args.quick else (args.epochs or 40)
    if not 1 <= epochs <= 10_000:
        raise InvalidInputError(f"--epochs must lie in [1, 10000], got {epochs}")
    ds = load_dataset(args.data)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sides = args.hands if args.kind == "fk" else [args.leg]
    residual = not args.no_residual
    command = "hero " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    anchor = getattr(args, "start_anchor_fraction", None)
    extra = {} if anchor is None else {"start_anchor_fraction": anchor}
    for side in sides:
        cfg = ModelConfig(kind=args.kind, residual=residual, side=side, hidden=args.hidden, epochs=epochs,
                          seed=args.seed, pairs_per_epoch=20_000 if args.quick else 100_000,
                          imu=getattr(args, "imu", False), both_legs=getattr(args, "both_legs", False), **extra)
        stem = checkpoint_name(args.kind, side, residual, cfg.imu, cfg.both_legs)
        with tqdm(total=epochs, desc=stem, unit="epoch", file=sys.stderr) as bar:
            def progress(epoch: int, last: dict) -> None:
                bar.set_postfix(val_cm=f"{100 * last['val_translation_m']:.2f}",
                                val_deg=f"{last['val_rotation_rad'] * 57.2958:.2f}")
                bar.update()

            model = train_model(ds, cfg, progress=progress)
        model.history["command"] = command
        model.history["data"] = str(args.data)
        model.save(out / f"{stem}.pt")
        write_history(model, out, stem)
        h = model.history
        print(f"{stem}: validation {100 * h['val_translation_m'][-1]:.2f} cm / "
              f"{h['val_rotation_rad'][-1] * 57.2958:.2f}° after {epochs} epochs; wrote {out}/{stem}.pt, "
              f"{stem}_curves.png, {stem}_history.json")
        if h.get("val_start_translation_m"):
            print(f"{stem}: from a standing start {100 * h['val_start_translation_m'][-1]:.2f} cm / "
                  f"{h['val_start_rotation_rad'][-1] * 57.2958:.2f}°")
    (out / "command.txt").open("a").write(json.dumps({"command": command}) + "\n")
    return 0
