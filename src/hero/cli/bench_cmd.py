"""`hero bench reach|speed|fk|perception|workspace`."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path


def add_parser(sub) -> None:
    from hero.bench.reach import ESTIMATOR_SETS
    from hero.cli.main import finite_float
    from hero.control.registry import TRACKERS

    twin_sets = [k for k in ESTIMATOR_SETS if k != "sim"]

    p = sub.add_parser("bench", help="benchmarks that reproduce the paper's tables")
    bsub = p.add_subparsers(dest="bench", required=True, parser_class=type(p))

    r = bsub.add_parser("reach", help="the paper's 180-target reach benchmark (Tables 2, 3, 5; CDF figure)")
    r.add_argument("--quick", action="store_true", help="2 targets per table height, full loop only (for CI)")
    r.add_argument("--controllers", nargs="+", default=None, choices=list(TRACKERS),
                   help="trackers (default: wbc pd; wbc_limits: ours, the WBC with limit-aware ΔE steps; policy: the "
                        "learned π_t; with --stress the first one runs)")
    r.add_argument("--ablations", nargs="+", default=None, choices=["full", "no_replan", "no_goal_adjust", "paper_loop", "quiet_replan"],
                   help="loop ablations, run for the first controller (and on the twin the learned estimators); "
                        "paper_loop: the paper's ΔE against the plan until the next replan; quiet_replan (ours): "
                        "no replan while the settled palm is within δ = 1.5 cm of the goal")
    r.add_argument("--per-height", type=int, default=None, help="targets per table height (even; paper: 60)")
    r.add_argument("--seconds", type=finite_float, default=14.0, help="minimum horizon per episode (s)")
    r.add_argument("--workers", type=int, default=2, help="worker processes (default: 2, one per core)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--robot", default=None,
                   help="run on the digital twin (twin = twin-a | twin-b | twin-c | twin:<seed>): paper Tables 4 and 5")
    r.add_argument("--estimators", nargs="+", default=None,
                   choices=twin_sets,
                   help="EE estimate / base odometry sets on the twin (default: the five rows of paper Table 4); on "
                        "the nominal simulation fk/fk runs analytical FK with analytical leg odometry instead of the "
                        "simulator's pelvis pose")
    r.add_argument("--ablate-with", nargs="+", default=None,
                   choices=twin_sets,
                   help="on the twin, the estimator sets the ablations run with (default: learned/learned)")
    r.add_argument("--models", default=None,
                   help="`hero train` folder with the learned η / ξ checkpoints (twin; default: runs/train)")
    r.add_argument("--stress", type=int, default=None, metavar="N",
                   help="instead: N random reachable targets in a row on one robot, checking for falls and NaNs")
    r.add_argument("--out", default=None, help="output folder (default: runs/bench_reach[_quick])")
    r.set_defaults(func=run_reach)

    g = bsub.add_parser("grasp", help="the paper's grasping evaluation (Table 1, scenes, clutter, language pairs)")
    g.add_argument("--quick", action="store_true", help="two objects, one scene, one layout, one pair, one trial (CI)")
    g.add_argument("--controllers", nargs="+", default=None, choices=list(TRACKERS))
    g.add_argument("--suites", nargs="+", default=None, choices=["objects", "scenes", "clutter", "language"])
    g.add_argument("--trials", type=int, default=3, help="trials per object / scene / layout (paper: 3)")
    g.add_argument("--first-seed", type=int, default=0,
                   help="seed of the first trial; trial k uses first seed + k (default 0; 3 gives held-out seeds 3-5)")
    g.add_argument("--workers", type=int, default=2, help="worker processes (default: 2, one per core)")
    g.add_argument("--out", default=None, help="output folder (default: runs/bench_grasp[_quick])")
    g.set_defaults(func=run_grasp)

    rb = bsub.add_parser("robustness", help="trackers under a push, a 2-step delay and the palm-mass range; hand jitter")
    rb.add_argument("--controllers", nargs="+", default=["policy", "wbc"], choices=list(TRACKERS))
    rb.add_argument("--cases", nargs="+", default=None, choices=["nominal", "push", "delay", "palm_light", "palm_heavy"])
    rb.add_argument("--per-height", type=int, default=4, help="benchmark targets per table height (even)")
    rb.add_argument("--odometry", default="leg_fk", choices=["leg_fk", "ground_truth"],
                    help="the loop's base odometry (default: analytical leg odometry)")
    rb.add_argument("--workers", type=int, default=2)
    rb.add_argument("--out", default="runs/bench_robustness")
    rb.set_defaults(func=run_robustness)

    s = bsub.add_parser("speed", help="latency of control, IK and planning; closed-loop real-time factor")
    s.add_argument("--repeats", type=int, default=300, help="timed calls per measurement")
    s.add_argument("--out", default="runs/bench_speed")
    s.set_defaults(func=run_speed)

    f = bsub.add_parser("fk", help="FK and odometry accuracy of four estimators on the twin (Table 6)")
    f.add_argument("--data", default="runs/collect", help="a `hero collect` folder (validation part is used)")
    f.add_argument("--models", default="runs/train", help="the `hero train` folder with the checkpoints")
    f.add_argument("--leg", default="left", choices=["left", "right"])
    f.add_argument("--quick", action="store_true", help="fewer pairs, a short calibration, strided validation (CI)")
    f.add_argument("--out", default=None, help="output folder (default: runs/bench_fk[_quick])")
    f.set_defaults(func=run_fk)

    pe = bsub.add_parser("perception", help="embedded perception on every grasping scene: detection, grasp, time")
    pe.add_argument("--seeds", type=int, default=3, help="placements per scene (default: 3)")
    pe.add_argument("--scenes", nargs="+", default=None, help="scenes to run (default: all)")
    pe.add_argument("--seed", type=int, default=0, help="first placement seed")
    pe.add_argument("--probe", action="store_true", help="also try each palm target with a floating Dex-3 hand")
    pe.add_argument("--out", default="runs/bench_perception")
    pe.set_defaults(func=run_perception)

    w = bsub.add_parser("workspace", help="batched reachability vs a per-point mink reference; table wall time")
    w.add_argument("--points", type=int, default=2000, help="random grid points checked against the reference")
    w.add_argument("--resolution", type=finite_float, default=0.02, help="grid step (m) of the points and the table")
    w.add_argument("--no-table", action="store_true", help="skip timing the full four-setting table")
    w.add_argument("--seed", type=int, default=0)
    w.add_argument("--out", default="runs/bench_workspace")
    w.set_defaults(func=run_workspace)


def _command() -> str:
    return "hero " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def run_grasp(args: argparse.Namespace) -> int:
    from hero.bench.grasp import GraspBenchConfig, run_grasp_bench

    cfg = GraspBenchConfig(controllers=tuple(args.controllers or (("wbc",) if args.quick else ("wbc", "pd"))),
                           suites=tuple(args.suites or ("objects", "scenes", "clutter", "language")),
                           trials=args.trials, first_seed=args.first_seed, quick=args.quick,
                           workers=args.workers)
    out = Path(args.out or ("runs/bench_grasp_quick" if args.quick else "runs/bench_grasp"))
    run_grasp_bench(cfg, out, command=_command())
    print((out / "report.md").read_text())
    print(f"wrote {out}/report.md, results.json, episodes.jsonl, success_rates.png")
    return 0


def run_reach(args: argparse.Namespace) -> int:
    from hero.bench.reach import ReachBenchConfig, run_reach_bench
    from hero.errors import InvalidInputError

    if args.stress is not None:
        from hero.bench.stress import run_stress

        if not 1 <= args.stress <= 100_000:
            raise InvalidInputError(f"--stress takes 1–100000 targets, got {args.stress}")
        out = Path(args.out or "runs/bench_stress")
        controller = (args.controllers or ["wbc"])[0]
        return run_stress(args.stress, out, seed=args.seed, command=_command(), controller=controller)
    from hero.bench.reach import DEFAULT_ABLATIONS, TWIN_ESTIMATORS

    quick, twin = args.quick, args.robot is not None
    if not twin and (args.models or args.ablate_with or (args.estimators and tuple(args.estimators) != ("fk/fk",))):
        raise InvalidInputError("--ablate-with, --models and estimator sets other than fk/fk apply to the digital twin "
                                "only; add --robot twin-a")
    cfg = ReachBenchConfig(
        controllers=tuple(args.controllers or (("wbc",) if twin else ("wbc", "pd"))),
        ablations=tuple(args.ablations or (("full",) if quick else DEFAULT_ABLATIONS)),
        per_height=args.per_height or (2 if quick else 60),
        seconds=args.seconds, workers=args.workers, seed=args.seed,
        robot=args.robot, estimators=tuple(args.estimators or (TWIN_ESTIMATORS if twin else ("sim",))),
        models=args.models or ("runs/train" if twin else None),
        ablate_with=tuple(args.ablate_with or ()),
    )
    default_out = "runs/bench_reach" + ("_twin" if twin else "") + ("_quick" if quick else "")
    out = Path(args.out or default_out)
    run_reach_bench(cfg, out, command=_command())
    print((out / "report.md").read_text())
    print(f"wrote {out}/report.md, results.json, episodes.jsonl and the CDF / error-vs-time plots")
    return 0


def run_robustness(args: argparse.Namespace) -> int:
    from hero.bench.robustness import CASES, RobustnessConfig, run_robustness as run

    cfg = RobustnessConfig(controllers=tuple(args.controllers), cases=tuple(args.cases or CASES),
                           per_height=args.per_height, odometry=args.odometry, workers=args.workers)
    out = Path(args.out)
    print(run(cfg, out, command=_command()))
    print(f"wrote {out}/report.md, results.json, episodes.jsonl")
    return 0


def run_speed(args: argparse.Namespace) -> int:
    from hero.bench.speed import run_speed_bench
    from hero.errors import InvalidInputError

    if not 10 <= args.repeats <= 100_000:
        raise InvalidInputError(f"--repeats must lie in [10, 100000], got {args.repeats}")
    out = Path(args.out)
    report = run_speed_bench(out, repeats=args.repeats, command=_command())
    print(report)
    return 0


def run_workspace(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from hero.bench.workspace import WorkspaceBenchConfig, run_workspace_bench

    cfg = WorkspaceBenchConfig(points=args.points, resolution=args.resolution, seed=args.seed, table=not args.no_table)
    out = Path(args.out)
    bars: dict = {}

    def progress(stage: str, done: int, total: int) -> None:
        bar = bars.get(stage)
        if bar is None:
            bar = bars[stage] = tqdm(total=total, desc=stage, file=sys.stderr, mininterval=0.5)
        bar.total = total
        bar.update(done - bar.n)

    try:
        run_workspace_bench(cfg, out, command=_command(), progress=progress)
    finally:
        for bar in bars.values():
            bar.close()
    print((out / "report.md").read_text())
    print(f"wrote {out}/report.md and results.json")
    return 0


def run_fk(args: argparse.Namespace) -> int:
    from hero.bench.fk import FkBenchConfig, run_fk_bench

    cfg = FkBenchConfig.quick() if args.quick else FkBenchConfig()
    from dataclasses import replace

    cfg = replace(cfg, leg=args.leg)
    out = Path(args.out or ("runs/bench_fk_quick" if args.quick else "runs/bench_fk"))
    run_fk_bench(Path(args.data), Path(args.models), out, cfg, command=_command())
    print((out / "report.md").read_text())
    print(f"wrote {out}/report.md, results.json, errors_cdf.png and the calibration fits")
    return 0


def run_perception(args: argparse.Namespace) -> int:
    from hero.bench.perception import PerceptionBenchConfig, run_perception_bench

    cfg = PerceptionBenchConfig(scenes=tuple(args.scenes or ()), seeds=args.seeds, seed=args.seed, probe=args.probe)
    out = Path(args.out)
    run_perception_bench(cfg, out, command=_command())
    print((out / "report.md").read_text())
    print(f"wrote {out}/report.md, results.json, trials.jsonl")
    return 0
