"""`hero grasp "<query>"`: one open-vocabulary grasp in a simulated scene; `hero scenes` lists scenes and objects."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

EXIT_NOT_FEASIBLE = 3  # as hero.cli.main: nothing matched, no grasp, out of reach — the robot did not move
EXIT_GRASP_FAILED = 4  # the trial ran and failed (the reason is printed and in summary.json)
BEFORE_MOTION = ("no_match", "no_grasp", "unreachable")


def add_parser(sub) -> None:
    from hero.cli.main import finite_float
    from hero.control.registry import TRACKERS

    p = sub.add_parser("grasp", help="pick up the object named in words with the head camera and the HERO loop")
    p.add_argument("query", nargs="?", default=None,
                   help='what to pick up, e.g. "red coke can" (default: the scene\'s own query)')
    p.add_argument("--scene", default="standard",
                   help="scene (`hero scenes` lists them; default: standard, the 0.74 m table with one object)")
    p.add_argument("--object", default=None, help="object on the standard / short table (default: coke_can)")
    p.add_argument("--table-height", type=finite_float, default=None, help="override the scene's table height (m)")
    p.add_argument("--controller", choices=list(TRACKERS), default="wbc",
                   help="tracker (policy: the learned π_t shipped with HERO, or $HERO_POLICY)")
    p.add_argument("--seed", type=int, default=0, help="placement and simulation seed")
    p.add_argument("--out", default="runs/grasp", help="output folder (default: runs/grasp)")
    p.add_argument("--video", action="store_true", help="also render an MP4 offscreen")
    p.set_defaults(func=run)

    s = sub.add_parser("scenes", help="list the grasping scenes and objects")
    s.set_defaults(func=list_scenes)


def list_scenes(args: argparse.Namespace) -> int:
    from hero.sim.grasp_scenes import CLUTTER_LAYOUTS, LANGUAGE_PAIRS, TABLE_SETUPS, TESTING_SCENES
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
    print("objects:")
    for o in OBJECTS:
        print(f"  {o.name:20s} {o.query!r}")
    return 0


def run(args: argparse.Namespace) -> int:
    from hero.bench.report import write_json
    from hero.tasks.grasp import GraspConfig, GraspEpisode

    cfg = GraspConfig(scene=args.scene, query=args.query, object=args.object, table_height=args.table_height,
                      controller=args.controller, seed=args.seed)  # validates before anything runs
    out = Path(args.out)
    print(f"setting up {cfg.scene} (loading the perception models) …", file=sys.stderr)
    episode = GraspEpisode(cfg)
    setup = episode.setup
    print(f"scene {setup.name}: table {setup.table.height:.2f} m, objects {', '.join(p.name for p in setup.placements)}; "
          f"query {episode.query!r}; controller {cfg.controller}")
    out.mkdir(parents=True, exist_ok=True)
    recorder = None
    if args.video:
        from hero.tasks.video import VideoRecorder

        recorder = VideoRecorder(episode.plant, out / "grasp.mp4")

    def on_phase(name: str, info: dict) -> None:
        if name == "perceive":
            stages = ", ".join(f"{k} {1e3 * v:.0f} ms" for k, v in info["timings"].items())
            print(f"  perceive: {info['object']} with the {info['hand']} hand ({stages}; "
                  f"{1e3 * info['seconds']:.0f} ms in all)")
        elif name == "pregrasp":
            print(f"  pre-grasp reached at t = {info['seconds']:.1f} s")
        elif name == "approach":
            why = " (the approach stalled against the object)" if info.get("trigger") == "stall" else ""
            print(f"  grasp trigger at t = {info['seconds']:.1f} s{why}, palm {info['translation_error_cm']:.2f} cm "
                  f"from the grasp; closing")
        elif name == "hold":
            lift = info["object_lift_m"]
            print(f"  lifted and held to t = {info['seconds']:.1f} s; object "
                  f"{'?' if lift is None else f'{100 * lift:.1f} cm'} above its start")

    try:
        result, log, perception, frame = episode.run(on_step=recorder, on_phase=on_phase)
    finally:
        if recorder is not None:
            recorder.close()
    summary = result.to_dict()
    summary["command"] = "hero " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    summary["controller"] = cfg.controller
    write_json(out / "summary.json", summary)
    log.save_npz(out / "log.npz")
    import imageio.v2 as imageio

    imageio.imwrite(out / "camera.png", frame.rgb)
    if perception is not None:
        from hero.perception.pipeline import annotate

        imageio.imwrite(out / "perception.png", annotate(frame, perception))
    t = result.timings_s
    print(f"episode: {t['simulated']:.1f} s simulated in {t['episode_wall']:.1f} s wall "
          f"(model loading {t.get('model_load', 0.0):.1f} s before)")
    files = "summary.json, log.npz, camera.png" + (", perception.png" if perception is not None else "") + \
        (", grasp.mp4" if args.video else "")
    if result.success:
        print(f"success: picked up {result.target} ({100 * result.object_lift_m:.1f} cm up after the hold); "
              f"wrote {out}/{{{files}}}")
        return 0
    print(f"failed ({result.failure_reason}): {result.failure_detail}; wrote {out}/{{{files}}}", file=sys.stderr)
    return EXIT_NOT_FEASIBLE if result.failure_reason in BEFORE_MOTION else EXIT_GRASP_FAILED
