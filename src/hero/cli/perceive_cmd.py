"""`hero perceive "<query>"`: render the head camera in a grasping scene — or replay a recorded frame
(``--camera-file``, real data offline) — and run the perception chain (detect → segment → propose → select →
retarget to the Dex-3); save the annotated image, depth and a JSON."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np


def add_parser(sub) -> None:
    from hero.cli.main import finite_float

    p = sub.add_parser("perceive", help="find the queried object in a simulated scene and choose a Dex-3 grasp")
    p.add_argument("query", nargs="?", help='what to pick up, in words, e.g. "red apple"')
    p.add_argument(
        "--scene",
        default="standard",
        help="scene name (standard, short, the ten testing scenes, clutter_*, apple_pair_*); "
        "`hero perceive --list-scenes` lists them",
    )
    p.add_argument("--object", default=None, help="object placed on the standard / short table (default: coke_can)")
    p.add_argument("--table-height", type=finite_float, default=None, help="override the scene's table height (m)")
    p.add_argument("--seed", type=int, default=0, help="placement seed")
    p.add_argument("--out", default="runs/perceive", help="output folder (default: runs/perceive)")
    from hero.tasks.perceive import PERCEPTIONS, SEGMENTERS

    p.add_argument(
        "--perception",
        choices=PERCEPTIONS,
        default="embedded",
        help="embedded (default): objects from pixels and depth, recognised by the shipped model; "
        "grounding-dino / owlv2: open-vocabulary detectors from --detector-model; oracle: the "
        "simulator's segmentation and object names (an upper bound)",
    )
    p.add_argument("--detector-model", default=None, help="local directory of the detector's weights (save_pretrained)")
    p.add_argument(
        "--segmenter",
        choices=SEGMENTERS,
        default="default",
        help="default: the chain's own masks; sam: SAM from --segmenter-model",
    )
    p.add_argument("--segmenter-model", default=None, help="local directory of SAM's weights (save_pretrained)")
    p.add_argument(
        "--camera-calibration",
        default=None,
        help="`hero calibrate camera` output (folder or extrinsic.json): the believed camera mount",
    )
    p.add_argument(
        "--camera-file",
        default=None,
        help="a recorded RGB-D file (.npz, `hero robot record-camera`) instead of a rendered scene: perception on "
        "real data offline, the robot standing in its default pose (no scene, no truth to judge by)",
    )
    p.add_argument("--frame", type=int, default=0, help="--camera-file: the frame to perceive (default: the first)")
    p.add_argument("--list-scenes", action="store_true", help="list scenes and objects, then exit")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hero.sim.grasp_scenes import make_setup, scene_names
    from hero.sim.objects import OBJECTS

    if args.list_scenes:
        print("scenes:", ", ".join(scene_names()))
        print("objects:", ", ".join(o.name for o in OBJECTS))
        return 0
    t_start = time.perf_counter()
    if args.camera_file is not None:
        return run_recorded(args)
    setup = make_setup(args.scene, seed=args.seed, target=args.object, table_height=args.table_height)

    from hero.errors import InvalidInputError
    from hero.estimation.camera import CameraExtrinsicBelief
    from hero.kinematics.fk import Kinematics
    from hero.perception.detector import check_query
    from hero.robot.g1 import Hand
    from hero.sim.plant import Plant, PlantConfig
    from hero.tasks.judging import GraspJudge
    from hero.tasks.perceive import PerceptionChoice, capture_frame, make_pipeline

    if args.query is None:
        raise InvalidInputError('name the object to find, e.g. hero perceive "red apple"')
    query = check_query(args.query)
    choice = PerceptionChoice(args.perception, args.detector_model, args.segmenter, args.segmenter_model)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plant = Plant(PlantConfig(scene=setup.scene_config()))
    kin = Kinematics()
    obs = plant.read()
    palms = {h: kin.T_pelvis_palm(h, obs.q)[:3, 3] for h in Hand}  # FK from the encoders
    belief = (
        CameraExtrinsicBelief.from_calibration(kin, args.camera_calibration)
        if args.camera_calibration
        else CameraExtrinsicBelief(kin)
    )
    T_heading_pelvis = kin.standing_pelvis_pose(obs.q)
    t = time.perf_counter()
    frame = capture_frame(plant, belief)
    t_render = time.perf_counter() - t
    pipe = make_pipeline(choice, plant)
    t = time.perf_counter()
    pipe.warm_up()
    t_load = time.perf_counter() - t
    _write_frame(out, frame)
    record = {
        "command": _command(args),
        "setup": setup.describe(),
        "camera": {
            "width": frame.intrinsics.width,
            "height": frame.intrinsics.height,
            "fx": frame.intrinsics.fx,
            "fy": frame.intrinsics.fy,
            "cx": frame.intrinsics.cx,
            "cy": frame.intrinsics.cy,
            "T_base_camera": np.round(frame.T_base_camera, 6).tolist(),
            "depth_png_unit": "mm",
        },
        "render_s": round(t_render, 4),
        "model_load_s": round(t_load, 3),
        "perception": choice.label,
    }
    print(
        f"scene {setup.name} (table {setup.table.height:.2f} m, seed {setup.seed}): "
        f"{', '.join(p.name for p in setup.placements)}; query {query!r}"
    )
    print(f"  render        {t_render * 1000:7.1f} ms   (model load {t_load:.2f} s, once)")
    try:
        result = pipe.run(frame, query, palms, floor_height=-float(T_heading_pelvis[2, 3]))
    except Exception as exc:
        record.update({"success": False, "failure": type(exc).__name__, "message": str(exc)})
        (out / "perception.json").write_text(json.dumps(record, indent=2))
        raise
    for stage, secs in result.timings.items():
        print(f"  {stage:13s} {secs * 1000:7.1f} ms")
    s = result.summary()
    judge = GraspJudge(plant, setup)  # the scene's truth, for the record only
    record.update(
        {
            "success": True,
            **s,
            "true_target": setup.target,
            "detected_target": judge.chose_target(
                result.selection.grasp.T_base_grasp, T_heading_pelvis, judge.heading_frame()
            ),
            "wall_s": round(time.perf_counter() - t_start, 3),
        }
    )
    plant.close()
    _write_result(out, frame, result, record)
    d = result.dex3
    p = d.T_base_palm[:3, 3]
    print(
        f"  detected {result.detection.label} (score {result.detection.score:.2f}); "
        f"{len(result.grasps)} grasps → {s['filter_counts']}"
    )
    print(
        f"  {d.hand.value} hand, palm target (base) [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}] m, yaw {d.yaw_deg:.0f}°"
        f"{' (clipped)' if d.yaw_clipped else ''}, jaw width {result.selection.grasp.width * 100:.1f} cm, "
        f"pre-grasp {'required' if d.pregrasp_required else 'not needed'}"
    )
    print(
        f"  perception {result.perception_time * 1000:.0f} ms; wrote {out}/annotated.png, depth.png, mask.png, perception.json"
    )
    return 0


def run_recorded(args: argparse.Namespace) -> int:
    """Perception on one frame of a recording, the robot standing in its default pose with its IMU upright (the
    pose the frame is placed from; a recording carries no encoders)."""

    from hero.deploy.camera import RecordedCamera
    from hero.errors import InvalidInputError
    from hero.estimation.camera import CameraExtrinsicBelief
    from hero.kinematics.fk import Kinematics
    from hero.perception.detector import check_query
    from hero.robot import g1
    from hero.robot.interface import Proprioception
    from hero.tasks.perceive import PerceptionChoice, make_pipeline

    if args.query is None:
        raise InvalidInputError('name the object to find, e.g. hero perceive "red apple" --camera-file F.npz')
    if args.object is not None or args.table_height is not None:
        raise InvalidInputError("--object and --table-height place a simulated scene; a recording has its own")
    query = check_query(args.query)
    choice = PerceptionChoice(args.perception, args.detector_model, args.segmenter, args.segmenter_model)
    camera = RecordedCamera(args.camera_file)
    if not 0 <= args.frame < len(camera):
        raise InvalidInputError(f"--frame must lie in [0, {len(camera) - 1}] for {args.camera_file}, got {args.frame}")
    camera.index = args.frame
    image = camera.capture()
    kin = Kinematics()
    q = g1.default_body_pose()
    hands = {h: g1.hand_pose(h, 0.0) for h in g1.Hand}
    obs = Proprioception(0.0, q, np.zeros_like(q), hands, np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))
    belief = (
        CameraExtrinsicBelief.from_calibration(kin, args.camera_calibration)
        if args.camera_calibration
        else CameraExtrinsicBelief(kin)
    )
    frame = belief.frame(image, obs)
    palms = {h: kin.T_pelvis_palm(h, q)[:3, 3] for h in g1.Hand}
    pipe = make_pipeline(choice)
    pipe.warm_up()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _write_frame(out, frame)
    record = {
        "command": "hero " + shlex.join(sys.argv[1:]),
        "camera_file": str(args.camera_file),
        "frame": args.frame,
        "assumed_pose": "default standing pose, IMU upright",
        "perception": choice.label,
    }
    result = pipe.run(frame, query, palms, floor_height=-float(kin.standing_pelvis_pose(q)[2, 3]))
    for stage, secs in result.timings.items():
        print(f"  {stage:13s} {secs * 1000:7.1f} ms")
    record.update({"success": True, **result.summary()})
    _write_result(out, frame, result, record)
    d = result.dex3
    p = d.T_base_palm[:3, 3]
    print(
        f"frame {args.frame} of {args.camera_file}: detected {result.detection.label} (score "
        f"{result.detection.score:.2f}); {d.hand.value} hand, palm target (base) [{p[0]:.3f}, {p[1]:.3f}, "
        f"{p[2]:.3f}] m; wrote {out}/annotated.png, depth.png, mask.png, perception.json"
    )
    return 0


def _write_frame(out: Path, frame) -> None:
    import imageio.v2 as imageio

    imageio.imwrite(out / "rgb.png", frame.rgb)
    imageio.imwrite(out / "depth.png", np.clip(frame.depth * 1000.0, 0, 65535).astype(np.uint16))  # millimetres


def _write_result(out: Path, frame, result, record: dict) -> None:
    """annotated.png, mask.png and perception.json of one perceived frame."""
    import imageio.v2 as imageio

    from hero.perception.pipeline import annotate

    imageio.imwrite(out / "annotated.png", annotate(frame, result))
    imageio.imwrite(out / "mask.png", (result.mask * 255).astype(np.uint8))
    (out / "perception.json").write_text(json.dumps(record, indent=2))


def _command(args: argparse.Namespace) -> str:
    parts = ["hero", "perceive", args.query or "", "--scene", args.scene, "--seed", str(args.seed), "--out", args.out]
    for opt in ("perception", "detector_model", "segmenter", "segmenter_model", "camera_calibration"):
        v = getattr(args, opt, None)
        if v and v not in ("embedded", "default"):
            parts += ["--" + opt.replace("_", "-"), v]
    if args.object:
        parts += ["--object", args.object]
    if args.table_height is not None:
        parts += ["--table-height", str(args.table_height)]
    return shlex.join(parts)
