"""`hero grasp "<query>"`: one open-vocabulary grasp in a simulated scene; `hero scenes` lists scenes and objects."""

from __future__ import annotations

import argparse
import math
import shlex
import sys
from pathlib import Path

from hero.cli import view_cmd

EXIT_NOT_FEASIBLE = 3  # as hero.cli.main: nothing matched, no grasp, out of reach — the robot did not move
EXIT_GRASP_FAILED = 4  # the trial ran and failed (the reason is printed and in summary.json)


def add_robot_options(p, controller: bool = True, dds: bool = False) -> None:
    """The options that say which robot runs and what it senses with (``hero grasp``, ``hero bench grasp``)."""
    from hero.control.registry import TRACKERS
    from hero.tasks.perceive import PERCEPTIONS, SEGMENTERS
    from hero.tasks.reach import EE_ESTIMATORS, ODOMETRIES

    p.add_argument(
        "--perception",
        choices=PERCEPTIONS,
        default="embedded",
        help="embedded (default): objects from pixels and depth, recognised by the shipped model; "
        "grounding-dino / owlv2: open-vocabulary detectors from --detector-model; oracle: the "
        "simulator's segmentation and object names (an upper bound)",
    )
    p.add_argument("--detector-model", default=None, help="local weights folder of the detector (save_pretrained)")
    p.add_argument(
        "--segmenter",
        choices=SEGMENTERS,
        default="default",
        help="default: the chain's own masks; sam: SAM from --segmenter-model",
    )
    p.add_argument("--segmenter-model", default=None, help="local weights folder of SAM (save_pretrained)")
    p.add_argument(
        "--odometry",
        choices=list(ODOMETRIES),
        default="leg_fk",
        help="base odometry: leg_fk (default, analytical leg odometry with the IMU's tilt), learned ξ "
        "variants (--models), or an oracle: mocap, ground_truth (the simulator's pelvis)",
    )
    p.add_argument(
        "--ee",
        choices=list(EE_ESTIMATORS),
        default="analytical",
        help="palm estimate: analytical FK (default), learned η (--models), or the mocap oracle",
    )
    p.add_argument("--models", default=None, help="`hero train` folder with the learned η / ξ")
    p.add_argument(
        "--robot",
        default=None,
        help="the digital twin to drive (twin-a | twin-b | twin-c | twin:<seed>)"
        + (", or dds: a G1 over DDS (a real robot or `hero sim-server`)" if dds else ""),
    )
    p.add_argument(
        "--camera-calibration",
        default=None,
        help="`hero calibrate camera` output (folder or extrinsic.json): the believed camera mount",
    )
    if controller:
        p.add_argument(
            "--controller",
            choices=list(TRACKERS),
            default="wbc",
            help="tracker (default: wbc; policy: the learned π_t shipped with HERO, or $HERO_POLICY)",
        )


def perception_choice(args: argparse.Namespace):
    from hero.tasks.perceive import PerceptionChoice

    return PerceptionChoice(args.perception, args.detector_model, args.segmenter, args.segmenter_model)


def add_parser(sub) -> None:
    from hero.cli.main import finite_float

    p = sub.add_parser("grasp", help="pick up the object named in words with the head camera and the HERO loop")
    p.add_argument(
        "query", nargs="?", default=None, help='what to pick up, e.g. "red coke can" (default: the scene\'s own query)'
    )
    p.add_argument(
        "--scene",
        default="standard",
        help="scene (`hero scenes` lists them; default: standard, the 0.74 m table with one object)",
    )
    p.add_argument("--object", default=None, help="object on the standard / short table (default: coke_can)")
    p.add_argument("--table-height", type=finite_float, default=None, help="override the scene's table height (m)")
    add_robot_options(p, dds=True)
    p.add_argument("--seed", type=int, default=0, help="placement and simulation seed")
    p.add_argument("--out", default="runs/grasp", help="output folder (default: runs/grasp)")
    p.add_argument("--video", action="store_true", help="also render an MP4 offscreen")
    view_cmd.add_view_options(p)
    from hero.cli import dds_options, grasp_dds

    dds_options.add_arguments(p)
    grasp_dds.add_camera_arguments(p)
    p.set_defaults(func=run)

    s = sub.add_parser("scenes", help="list the grasping scenes and objects")
    s.set_defaults(func=list_scenes)


def list_scenes(args: argparse.Namespace) -> int:
    from hero.sim.grasp_scenes import CLUTTER_LAYOUTS, LANGUAGE_PAIRS, MOVING_SCENES, TABLE_SETUPS, TESTING_SCENES
    from hero.sim.objects import OBJECTS

    print("table setups (paper Table 1; --object picks the object):")
    for name, h in TABLE_SETUPS.items():
        print(f"  {name:20s} table {h:.2f} m")
    print("testing scenes (paper appendix):")
    for s in TESTING_SCENES:
        print(f"  {s.name:20s} table {s.table_height:.2f} m  query {s.query!r}  with {', '.join(s.distractors)}")
    print("clutter layouts:")
    for c in CLUTTER_LAYOUTS:
        print(f"  {c.name:20s} table {c.table_height:.2f} m  query {c.query!r}  with {', '.join(c.distractors)}")
    print("language pairs:")
    for name, (query, _, others) in LANGUAGE_PAIRS.items():
        print(f"  {name:20s} query {query!r}  with {', '.join(others)}")
    print("moving objects (slid along the table during the reach):")
    for name, (obj, h) in MOVING_SCENES.items():
        print(f"  {name:20s} table {h:.2f} m  object {obj}")
    print("objects:")
    for o in OBJECTS:
        print(f"  {o.name:20s} {o.query!r}")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.robot == "dds":
        from hero.cli import grasp_dds

        return grasp_dds.run(args, grasp_config(args, robot=None))
    cfg = grasp_config(args, robot=args.robot)  # validates before anything runs
    out = Path(args.out)
    viewer = view_cmd.open_task_viewer(args)
    try:
        return _run(args, cfg, out, viewer)
    finally:
        if viewer is not None:
            viewer.close()


def grasp_config(args: argparse.Namespace, robot: str | None):
    from hero.tasks.grasp import GraspConfig

    return GraspConfig(
        scene=args.scene,
        query=args.query,
        object=args.object,
        table_height=args.table_height,
        controller=args.controller,
        seed=args.seed,
        robot=robot,
        perception=perception_choice(args),
        odometry=args.odometry,
        ee=args.ee,
        models=args.models,
        camera_calibration=args.camera_calibration,
    )


def _run(args: argparse.Namespace, cfg, out: Path, viewer) -> int:
    from hero.tasks.grasp import GraspEpisode

    print(f"setting up {cfg.scene} (loading the perception models) …", file=sys.stderr)
    episode = GraspEpisode(cfg)
    setup = episode.setup
    print(
        f"scene {setup.name}: table {setup.table.height:.2f} m, objects {', '.join(p.name for p in setup.placements)}; "
        f"query {episode.query!r}; controller {cfg.controller}; perception {cfg.perception.label}; "
        f"odometry {cfg.odometry}; palm estimate {cfg.ee}"
        + (f"; privileged: {', '.join(cfg.oracles)}" if cfg.oracles else "")
    )
    out.mkdir(parents=True, exist_ok=True)
    recorder = None
    if args.video:
        from hero.sim.video import VideoRecorder

        recorder = VideoRecorder(episode.plant, out / "grasp.mp4")

    hooks = None
    if viewer is not None:
        from hero.deploy.viewer import GraspViewerHooks, simulator_truth

        hooks = GraspViewerHooks(
            viewer,
            episode.loop,
            args.view_speed,
            truth=(lambda: simulator_truth(episode.plant)) if args.view_truth else None,
        )
    try:
        result, log, perception, frame = episode.run(
            on_step=view_cmd.chain(recorder, hooks and hooks.on_step),
            on_phase=view_cmd.chain(print_phase, hooks and hooks.on_phase),
        )
    finally:
        if recorder is not None:
            recorder.close()
    if hooks is not None:
        hooks.finish(result.failure_reason or "success", frame, perception)
    files = write_results(out, cfg, result, log, perception, frame)
    t = result.timings_s
    print(
        f"episode: {t['simulated']:.1f} s simulated in {t['episode_wall']:.1f} s wall "
        f"(model loading {t.get('model_load', 0.0):.1f} s before)"
    )
    episode.plant.close()
    code = report(result, out, files + (", grasp.mp4" if args.video else ""))
    if viewer is not None:
        view_cmd.hold(viewer, args.view_hold)
    return code


def write_results(out: Path, cfg, result, log, perception, frame, extra: dict | None = None) -> str:
    """summary.json (with the command), log.npz, camera.png and perception.png; the names written."""
    import imageio.v2 as imageio

    from hero.bench.report import write_json

    summary = result.to_dict()
    summary["command"] = "hero " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    summary["controller"] = cfg.controller
    summary.update(extra or {})
    write_json(out / "summary.json", summary)
    log.save_npz(out / "log.npz")
    if frame is not None:
        imageio.imwrite(out / "camera.png", frame.rgb)
    if perception is not None:
        from hero.perception.pipeline import annotate

        imageio.imwrite(out / "perception.png", annotate(frame, perception))
    return (
        "summary.json, log.npz"
        + (", camera.png" if frame is not None else "")
        + (", perception.png" if perception is not None else "")
    )


def report(result, out: Path, files: str) -> int:
    """The outcome in one line, and the exit code: 0 success (or an unjudged run that ended), 3 infeasible before
    any motion, 4 failed."""
    from hero.tasks.grasp import BEFORE_MOTION

    if result.success:
        print(
            f"success: picked up {result.target} ({100 * result.object_lift_m:.1f} cm up after the hold); "
            f"wrote {out}/{{{files}}}"
        )
        return 0
    if not result.judged and result.failure_reason is None:
        print(f"ran to the end (not judged: no truth on a real robot); wrote {out}/{{{files}}}")
        return 0
    print(f"failed ({result.failure_reason}): {result.failure_detail}; wrote {out}/{{{files}}}", file=sys.stderr)
    return EXIT_NOT_FEASIBLE if result.failure_reason in BEFORE_MOTION else EXIT_GRASP_FAILED


def print_phase(name: str, info: dict) -> None:
    """What each phase of a grasp measured, as it ends."""
    if name == "perceive":
        stages = ", ".join(f"{k} {1e3 * v:.0f} ms" for k, v in info["timings"].items())
        print(
            f"  perceive: {info['object']} with the {info['hand']} hand ({stages}; "
            f"{1e3 * info['seconds']:.0f} ms in all)"
        )
    elif name == "pregrasp":
        print(f"  pre-grasp reached at t = {info['seconds']:.1f} s")
    elif name == "back_off":
        print(
            f"  the object moved during the approach (t = {info['seconds']:.1f} s): back to the pre-grasp, then the new one"
        )
    elif name == "approach":
        why = " (the approach stalled against the object)" if info.get("trigger") == "stall" else ""
        print(
            f"  grasp trigger at t = {info['seconds']:.1f} s{why}, palm {_cm(info['translation_error_cm'], 1.0)} "
            f"from the grasp; closing"
        )
    elif name == "hold":
        print(
            f"  lifted and held to t = {info['seconds']:.1f} s; object {_cm(info['object_lift_m'], 100.0)} "
            "above its start"
        )


def _cm(value: float | None, scale: float) -> str:
    """A judged length in cm, '?' where there is no truth to judge by."""
    return "?" if value is None or not math.isfinite(value) else f"{scale * value:.2f} cm"
