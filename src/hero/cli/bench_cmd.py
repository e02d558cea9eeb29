"""`hero bench reach|grasp|speed|fk|perception|workspace|view|dds`."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path


def add_parser(sub) -> None:
    from hero.bench.reach import ESTIMATOR_SETS
    from hero.cli.main import finite_float
    from hero.control.registry import TRACKERS

    sets = list(ESTIMATOR_SETS)

    p = sub.add_parser("bench", help="benchmarks that reproduce the paper's tables")
    bsub = p.add_subparsers(dest="bench", required=True, parser_class=type(p))

    r = bsub.add_parser("reach", help="the authors' reach protocol hero_bench_v1: 180 targets (Tables 2, 3, 5; CDF)")
    from hero.bench.protocol import HERO_BENCH_V1
    from hero.bench.reach import ABLATIONS, TABLE_MODES

    r.add_argument("--quick", action="store_true", help="1 target per hand and table height, full loop only (for CI)")
    r.add_argument(
        "--controllers",
        nargs="+",
        default=None,
        choices=list(TRACKERS),
        help="trackers (default: wbc pd; policy: the learned π_t; wbc_plain: the WBC without limit-aware "
        "ΔE steps; with --stress the first one runs)",
    )
    r.add_argument(
        "--ablations",
        nargs="+",
        default=None,
        choices=list(ABLATIONS),
        help="loop ablations, run for the first controller (and on the twin the learned estimators); "
        "no_replan is the protocol's open loop, which every row's S7.5 / S5 come from; paper_loop: "
        "the paper's ΔE against the plan until the next replan and its replanning schedule; paper_replan: "
        "the full loop replanning every k steps even while the settled palm is within δ = 1.5 cm of the goal",
    )
    r.add_argument(
        "--per-height",
        type=int,
        default=None,
        help=f"targets per table height, half per hand (protocol: {2 * HERO_BENCH_V1.per_hand})",
    )
    r.add_argument(
        "--tables",
        nargs="+",
        default=None,
        choices=list(TABLE_MODES),
        help="visual (default): nothing collides with the table, the authors' scorer; solid (ours): the "
        "plant collides with it and the planner avoids it; both: one row each",
    )
    r.add_argument("--workers", type=int, default=2, help="worker processes (default: 2, one per core)")
    r.add_argument(
        "--seed",
        type=int,
        default=HERO_BENCH_V1.seed,
        help=f"the protocol's seed (default {HERO_BENCH_V1.seed}, the authors'; --stress: its own draw)",
    )
    r.add_argument(
        "--robot",
        default=None,
        help="run on the digital twin (twin = twin-a | twin-b | twin-c | twin:<seed>): paper Tables 4 and 5",
    )
    r.add_argument(
        "--estimators",
        nargs="+",
        default=None,
        choices=sets,
        help="EE estimate / base odometry sets: fk/fk (analytical FK and leg odometry, the nominal default), "
        "fk/truth (the simulator's true pelvis: the paper's Table 2 protocol, privileged), learned/…, "
        "mocap/mocap (the oracle); on the twin the default is the five rows of paper Table 4",
    )
    r.add_argument(
        "--ablate-with",
        nargs="+",
        default=None,
        choices=sets,
        help="the estimator sets the ablations run with (default: the first set; on the twin learned/learned)",
    )
    r.add_argument(
        "--models",
        default=None,
        help="`hero train` folder with the learned η / ξ checkpoints (twin; default: runs/train)",
    )
    r.add_argument(
        "--stress",
        type=int,
        default=None,
        metavar="N",
        help="instead: N random reachable targets in a row on one robot, checking for falls and NaNs",
    )
    r.add_argument("--out", default=None, help="output folder (default: runs/bench_reach[_quick])")
    r.set_defaults(func=run_reach)

    g = bsub.add_parser("grasp", help="the paper's grasping evaluation (Table 1, scenes, clutter, language pairs)")
    g.add_argument("--quick", action="store_true", help="two objects, one scene, one layout, one pair, one trial (CI)")
    from hero.bench.grasp import SUITES as GRASP_SUITES
    from hero.cli.grasp_cmd import add_robot_options

    g.add_argument("--controllers", nargs="+", default=None, choices=list(TRACKERS), help="default: wbc pd")
    g.add_argument("--suites", nargs="+", default=None, choices=list(GRASP_SUITES), help="default: all")
    add_robot_options(g, controller=False)
    g.add_argument("--trials", type=int, default=3, help="trials per object / scene / layout (paper: 3)")
    g.add_argument(
        "--first-seed",
        type=int,
        default=0,
        help="seed of the first trial; trial k uses first seed + k (default 0: the tuning seeds; 100: the report seeds)",
    )
    g.add_argument("--workers", type=int, default=2, help="worker processes (default: 2, one per core)")
    g.add_argument("--out", default=None, help="output folder (default: runs/bench_grasp[_quick])")
    g.set_defaults(func=run_grasp)

    rb = bsub.add_parser(
        "robustness", help="trackers under a push, a 2-step delay and the palm-mass range; hand jitter"
    )
    rb.add_argument("--controllers", nargs="+", default=["policy", "wbc"], choices=list(TRACKERS))
    rb.add_argument(
        "--cases", nargs="+", default=None, choices=["nominal", "push", "delay", "palm_light", "palm_heavy"]
    )
    rb.add_argument("--per-height", type=int, default=4, help="benchmark targets per table height (even)")
    rb.add_argument(
        "--odometry",
        default="leg_fk",
        choices=["leg_fk", "ground_truth"],
        help="the loop's base odometry (default: analytical leg odometry)",
    )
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

    pe = bsub.add_parser(
        "perception",
        help="perception on every grasping scene and the language suite: the queried "
        "object, its mask, the table, refusals, time",
    )
    pe.add_argument("--seeds", type=int, default=3, help="placements per scene (default: 3)")
    pe.add_argument(
        "--scenes",
        nargs="+",
        default=None,
        help="scenes to run (default: every grasping scene and the language suite's lang_* tables)",
    )
    pe.add_argument(
        "--seed",
        type=int,
        default=0,
        help="first placement seed (default 0; seeds 0-11 tuned the design, report on --seed 100)",
    )
    pe.add_argument(
        "--perception",
        choices=("embedded", "oracle"),
        default="embedded",
        help="embedded (default): from pixels and depth; oracle: the simulator's segmentation and object "
        "names (privileged, an upper bound)",
    )
    pe.add_argument("--probe", action="store_true", help="also try each palm target with a floating Dex-3 hand")
    pe.add_argument("--out", default="runs/bench_perception")
    pe.set_defaults(func=run_perception)

    d = bsub.add_parser("dds", help="the G1's DDS link over loopback, a reach over DDS vs in process, the fault suite")
    d.add_argument("--minutes", type=finite_float, default=10.0, help="length of the link test (default 10)")
    d.add_argument("--quick", action="store_true", help="a few seconds of link, a 4 s reach, one injection per fault")
    d.add_argument("--reach-seconds", type=finite_float, default=8.0, help="reach episode length (s)")
    d.add_argument("--fault-repeats", type=int, default=10, help="injections per fault (default 10: 50 in all)")
    d.add_argument("--domain", type=int, default=None, help="DDS domain on loopback (default: a free one)")
    d.add_argument(
        "--rt-priority",
        type=int,
        default=None,
        help="run the wire processes (and the link test's echo) under SCHED_FIFO at this priority (1–99)",
    )
    d.add_argument("--out", default=None, help="output folder (default: runs/bench_dds[_quick])")
    d.set_defaults(func=run_dds)

    w = bsub.add_parser("workspace", help="batched reachability vs a per-point mink reference; table wall time")
    w.add_argument("--points", type=int, default=2000, help="random grid points checked against the reference")
    w.add_argument("--resolution", type=finite_float, default=0.02, help="grid step (m) of the points and the table")
    w.add_argument("--no-table", action="store_true", help="skip timing the full four-setting table")
    w.add_argument("--seed", type=int, default=0)
    w.add_argument("--out", default="runs/bench_workspace")
    w.set_defaults(func=run_workspace)

    v = bsub.add_parser("view", help="the web viewer's scene-update rate while a reach runs (headless browser)")
    v.add_argument("--seconds", type=finite_float, default=8.0, help="simulated seconds per reach (default 8)")
    v.add_argument("--no-browser", action="store_true", help="measure without a headless Chromium connected")
    v.add_argument("--out", default="runs/bench_view")
    v.set_defaults(func=run_view)


def _command() -> str:
    return "hero " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def run_grasp(args: argparse.Namespace) -> int:
    from hero.bench.grasp import DEFAULT_SUITES, GraspBenchConfig, run_grasp_bench
    from hero.cli.grasp_cmd import perception_choice

    cfg = GraspBenchConfig(
        controllers=tuple(args.controllers or (("wbc",) if args.quick else ("wbc", "pd"))),
        suites=tuple(args.suites or DEFAULT_SUITES),
        trials=args.trials,
        first_seed=args.first_seed,
        quick=args.quick,
        workers=args.workers,
        perception=perception_choice(args),
        odometry=args.odometry,
        ee=args.ee,
        robot=args.robot,
        models=args.models,
        camera_calibration=args.camera_calibration,
    )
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
    from hero.bench.protocol import HERO_BENCH_V1
    from hero.bench.reach import DEFAULT_ABLATIONS, DEFAULT_TABLES, NOMINAL_ESTIMATORS, TWIN_ESTIMATORS

    quick, twin = args.quick, args.robot is not None
    cfg = ReachBenchConfig(
        controllers=tuple(args.controllers or (("wbc",) if twin or quick else ("wbc", "pd"))),
        ablations=tuple(args.ablations or (("full",) if quick else DEFAULT_ABLATIONS)),
        per_height=args.per_height or (2 if quick else 2 * HERO_BENCH_V1.per_hand),
        workers=args.workers,
        seed=args.seed,
        tables=tuple(args.tables or DEFAULT_TABLES),
        robot=args.robot,
        estimators=tuple(args.estimators or (TWIN_ESTIMATORS if twin else NOMINAL_ESTIMATORS)),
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
    from hero.bench.robustness import CASES, RobustnessConfig
    from hero.bench.robustness import run_robustness as run

    cfg = RobustnessConfig(
        controllers=tuple(args.controllers),
        cases=tuple(args.cases or CASES),
        per_height=args.per_height,
        odometry=args.odometry,
        workers=args.workers,
    )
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


def run_dds(args: argparse.Namespace) -> int:
    from hero.bench.dds import DdsBenchConfig, run_dds_bench

    out = args.out or ("runs/bench_dds_quick" if args.quick else "runs/bench_dds")
    cfg = DdsBenchConfig(
        minutes=args.minutes,
        quick=args.quick,
        reach_seconds=args.reach_seconds,
        fault_repeats=args.fault_repeats,
        domain=args.domain,
        out=out,
        rt_priority=args.rt_priority,
    )
    command = "hero " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    res = run_dds_bench(cfg, command, log=lambda m: print(f"bench dds: {m}", file=sys.stderr, flush=True))
    for name, t in res["targets"].items():
        print(f"{name}: {t['value']} (target {t['target']}) {'met' if t['met'] else 'NOT met'}")
    print(f"wrote {out}/report.md, results.json")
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

    cfg = PerceptionBenchConfig(
        scenes=tuple(args.scenes or ()), seeds=args.seeds, seed=args.seed, probe=args.probe, perception=args.perception
    )
    out = Path(args.out)
    run_perception_bench(cfg, out, command=_command())
    print((out / "report.md").read_text())
    print(f"wrote {out}/report.md, results.json, trials.jsonl")
    return 0


def run_view(args: argparse.Namespace) -> int:
    from hero.deploy.viewer_bench import ViewBenchConfig, run_view_bench

    cfg = ViewBenchConfig(seconds=args.seconds, browser=not args.no_browser)
    out = Path(args.out)
    run_view_bench(cfg, out, command=_command())
    print((out / "report.md").read_text())
    print(f"wrote {out}/report.md, results.json" + (", viewer.png" if cfg.browser else ""))
    return 0
