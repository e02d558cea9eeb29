"""`hero train fk|odometry|policy|references|recognizer`: η (residual FK) or ξ (residual leg odometry) on a MOCAP
collection; the tracking policy π_t (DAgger from the model-based controller on CPU, or PPO on mjlab); the reference
clips PPO reads; the embedded perception's recogniser."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("train", help="train the learned forward models on a `hero collect` folder (paper §3.2)")
    tsub = p.add_subparsers(dest="model", required=True, parser_class=type(p))
    for kind, helptext in (
        ("fk", "η: residual FK of a palm (input: waist + arm encoders and FK)"),
        ("odometry", "ξ: residual leg odometry (input: leg encoders at t and 0, and O_FK)"),
    ):
        t = tsub.add_parser(kind, help=helptext)
        t.add_argument("--data", default="runs/collect", help="a `hero collect` output folder")
        t.add_argument("--out", default="runs/train", help="folder for checkpoints, curves and histories")
        t.add_argument("--no-residual", action="store_true", help="regress the pose directly (Table 6 baseline)")
        if kind == "fk":
            t.add_argument("--hands", nargs="+", default=["left", "right"], choices=["left", "right"])
        else:
            t.add_argument("--leg", default="left", choices=["left", "right"])
            t.add_argument(
                "--imu",
                action="store_true",
                help="also feed the IMU gravity direction at t and 0 (not in the paper; see docs/decisions.md)",
            )
            t.add_argument(
                "--both-legs",
                action="store_true",
                help="also feed the other leg's encoders at t and 0 (not in the paper; see docs/decisions.md)",
            )
            t.add_argument(
                "--start-anchor-fraction",
                type=float,
                default=None,
                help="share of training pairs that begin where a trajectory starts, the robot standing "
                "(default: 0.3; 0 = uniform pairs only)",
            )
        t.add_argument("--epochs", type=int, default=None, help="training epochs (default: 40)")
        t.add_argument("--hidden", type=int, default=256, help="hidden width of the 3-layer MLP")
        t.add_argument("--seed", type=int, default=0)
        t.add_argument("--quick", action="store_true", help="3 epochs of small batches (for tests)")
        t.set_defaults(func=run, kind=kind)
    _add_policy_parser(tsub)
    from hero.train.reference_library import add_library_arguments

    ref = tsub.add_parser("references", help="reach reference clips from HERO's IK and planner, for policy training")
    add_library_arguments(ref)
    ref.set_defaults(func=run_references)
    from hero.cli import train_recognizer_cmd

    train_recognizer_cmd.add_parser(tsub)


def _add_policy_parser(tsub) -> None:
    from hero.train.dagger import TEACHERS, DaggerConfig
    from hero.train.ppo import DEFAULT_OUT, DEFAULT_SEED, add_ppo_arguments

    d = DaggerConfig()
    t = tsub.add_parser(
        "policy",
        help="the tracking policy π_t (paper §3.1): DAgger from the model-based controller "
        "(route A, CPU, resumable) or PPO on mjlab (--algo ppo, needs `make mjlab-env`)",
    )
    t.add_argument(
        "--algo",
        choices=("dagger", "ppo"),
        default="dagger",
        help="dagger (default): distil the teacher on CPU; ppo: the paper's rewards on mjlab, GPU",
    )
    t.add_argument(
        "--out", default=None, help=f"output folder (default: runs/train_policy; with --algo ppo {DEFAULT_OUT})"
    )
    t.add_argument(
        "--seed",
        type=int,
        default=None,
        help=f"dagger: the block of training target seeds, 0–9 (default 0); ppo: default {DEFAULT_SEED}",
    )
    g = t.add_argument_group("DAgger (--algo dagger)")
    g.add_argument("--teacher", default="wbc", choices=list(TEACHERS), help="the labelling controller (default: wbc)")
    g.add_argument("--iterations", type=int, default=d.iterations, help=f"DAgger iterations (default: {d.iterations})")
    g.add_argument(
        "--episodes", type=int, default=d.episodes, help=f"randomised episodes per iteration (default: {d.episodes})"
    )
    g.add_argument(
        "--goals",
        type=int,
        default=d.goals_per_episode,
        help=f"goals reached in a row per episode (default: {d.goals_per_episode})",
    )
    g.add_argument(
        "--updates", type=int, default=d.updates, help=f"gradient steps after each iteration (default: {d.updates})"
    )
    g.add_argument(
        "--final-updates",
        type=int,
        default=d.final_updates,
        help=f"gradient steps after the last iteration (default: {d.final_updates})",
    )
    g.add_argument(
        "--hold",
        type=float,
        nargs=2,
        default=None,
        metavar=("MIN", "MAX"),
        help=f"seconds each goal is held after its reference ends, U(MIN, MAX) (default: "
        f"{d.hold_seconds[0]:g} {d.hold_seconds[1]:g})",
    )
    g.add_argument(
        "--beta",
        type=float,
        nargs="+",
        default=None,
        help=f"per-iteration probability that a step executes the teacher (default: {' '.join(map(str, d.beta))})",
    )
    g.add_argument("--no-randomization", action="store_true", help="train on the nominal robot (no DR, no pushes)")
    g.add_argument("--workers", type=int, default=2, help="rollout processes (default: 2, one per core)")
    g.add_argument("--quick", action="store_true", help="two iterations of four short episodes, two updates (tests)")
    add_ppo_arguments(t.add_argument_group("PPO (--algo ppo)"))
    t.set_defaults(func=run_policy)


def run_policy(args: argparse.Namespace) -> int:
    if args.algo == "ppo":
        from hero.train.ppo import config_from_args, run_ppo

        return run_ppo(config_from_args(args))
    return run_dagger_policy(args)


def run_dagger_policy(args: argparse.Namespace) -> int:
    import time

    from hero.sim.randomization import RandomizationConfig
    from hero.train.dagger import DaggerConfig, run_dagger

    options = dict(teacher=args.teacher, workers=args.workers, seed=0 if args.seed is None else args.seed)
    if args.no_randomization:
        options["randomization"] = RandomizationConfig.nominal()
    if args.quick:
        cfg = DaggerConfig.quick(**options)
    else:
        if args.beta:
            options["beta"] = tuple(args.beta)
        if args.hold:
            options["hold_seconds"] = tuple(args.hold)
        cfg = DaggerConfig(
            iterations=args.iterations,
            episodes=args.episodes,
            goals_per_episode=args.goals,
            updates=args.updates,
            final_updates=args.final_updates,
            **options,
        )
    out = Path(args.out or "runs/train_policy")
    command = "hero " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    t0 = time.perf_counter()
    path = run_dagger(cfg, out, command=command)
    hist = json.loads((out / "history.json").read_text())
    last = sorted(hist["iterations"], key=lambda r: r["iteration"])[-1]
    print(
        f"π_t after {cfg.iterations} DAgger iterations on {hist['dataset_steps']:,} steps "
        f"({hist['dataset_steps'] / 50 / 3600:.2f} h at 50 Hz); this call {time.perf_counter() - t0:.0f} s, all calls "
        f"{hist['wall_seconds_total']:.0f} s; last rollouts: {last['rollouts']['falls']} falls in "
        f"{last['rollouts']['episodes']} episodes, median held palm error {last['rollouts']['median_goal_error_cm']} cm"
    )
    print(f"wrote {path}, {out}/policy.json, {out}/student.pt, {out}/curves.png, {out}/history.json")
    return 0


def run_references(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from hero.train.reference_library import build_library, library_config_from_args, save_library

    cfg = library_config_from_args(args)
    command = "hero " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    with tqdm(total=cfg.clips, desc="reference clips", unit="clip", file=sys.stderr) as bar:
        arrays = build_library(cfg, progress=lambda done, total: bar.update(done - bar.n))
    path = save_library(arrays, args.out, command)
    frames = int(arrays["clip_length"].sum())
    print(
        f"wrote {path}: {cfg.clips} clips, {frames} frames ({frames * float(arrays['dt']):.0f} s of reference), "
        f"{int(arrays['rejected_targets'])} targets redrawn, {float(arrays['build_seconds']):.1f} s"
    )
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
        cfg = ModelConfig(
            kind=args.kind,
            residual=residual,
            side=side,
            hidden=args.hidden,
            epochs=epochs,
            seed=args.seed,
            pairs_per_epoch=20_000 if args.quick else 100_000,
            imu=getattr(args, "imu", False),
            both_legs=getattr(args, "both_legs", False),
            **extra,
        )
        stem = checkpoint_name(args.kind, side, residual, cfg.imu, cfg.both_legs)
        with tqdm(total=epochs, desc=stem, unit="epoch", file=sys.stderr) as bar:

            def progress(epoch: int, last: dict) -> None:
                bar.set_postfix(
                    val_cm=f"{100 * last['val_translation_m']:.2f}", val_deg=f"{last['val_rotation_rad'] * 57.2958:.2f}"
                )
                bar.update()

            model = train_model(ds, cfg, progress=progress)
        model.history["command"] = command
        model.history["data"] = str(args.data)
        model.save(out / f"{stem}.pt")
        write_history(model, out, stem)
        h = model.history
        print(
            f"{stem}: validation {100 * h['val_translation_m'][-1]:.2f} cm / "
            f"{h['val_rotation_rad'][-1] * 57.2958:.2f}° after {epochs} epochs; wrote {out}/{stem}.pt, "
            f"{stem}_curves.png, {stem}_history.json"
        )
        if h.get("val_start_translation_m"):
            print(
                f"{stem}: from a standing start {100 * h['val_start_translation_m'][-1]:.2f} cm / "
                f"{h['val_start_rotation_rad'][-1] * 57.2958:.2f}°"
            )
    (out / "command.txt").open("a").write(json.dumps({"command": command}) + "\n")
    return 0
