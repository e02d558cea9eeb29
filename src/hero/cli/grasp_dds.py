"""`hero grasp --robot dds`: the grasp on a G1 over DDS (a real robot or `hero sim-server`), inside the bring-up.

The head camera is the simulator server's rendered frames (``--camera sim-server``, the default: start the server
with ``--camera-hz``), the D435i (``--camera realsense``) or a recording (``--camera-file``). With ``--truth-log``
(the file `hero sim-server --truth-log` writes) the trial is judged against the simulator's truth — the object's
pose and contacts, the true palm — exactly as in process; without it the result is the robot's own view, unjudged.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

CAMERAS = ("sim-server", "realsense")


def add_camera_arguments(p: argparse.ArgumentParser) -> None:
    from hero.cli.main import finite_float

    g = p.add_argument_group("the head camera of a G1 over DDS (--robot dds)")
    g.add_argument(
        "--camera",
        choices=CAMERAS,
        default="sim-server",
        help="sim-server (default): the frames `hero sim-server --camera-hz` renders; realsense: the D435i",
    )
    g.add_argument("--camera-file", default=None, help="replay recorded RGB-D frames (.npz) as the head camera")
    g.add_argument(
        "--camera-max-age",
        type=finite_float,
        default=0.25,
        help="sim-server frames: the oldest frame perception takes, in robot time (s; default 0.25)",
    )


def _camera(args: argparse.Namespace):
    from hero.deploy.camera import DdsCamera, RealSenseCamera, RecordedCamera
    from hero.deploy.dds import DdsConfig
    from hero.deploy.grasp import FreshFrames
    from hero.errors import InvalidInputError

    if args.camera_file is not None:
        return RecordedCamera(args.camera_file, loop=True)  # every look replays the next frame
    if args.camera == "realsense":
        return RealSenseCamera()
    if not 0.02 <= args.camera_max_age <= 5.0:
        raise InvalidInputError(f"--camera-max-age must lie in [0.02, 5] s, got {args.camera_max_age}")
    return FreshFrames(
        DdsCamera(DdsConfig(domain=args.domain, interface=args.network_interface)), None, args.camera_max_age
    )


def run(args: argparse.Namespace, cfg) -> int:
    from hero.cli.dds_options import bringup_config, refuse_simulator_options, robot_config
    from hero.cli.grasp_cmd import print_phase, report, write_results
    from hero.deploy.grasp import TruthLogTail, run_grasp, server_setup
    from hero.deploy.reach import check_robot_estimators
    from hero.errors import InvalidInputError

    check_robot_estimators(cfg.ee, cfg.odometry)
    refuse_simulator_options(
        [
            ("--video", args.video),
            ("--view (watch a robot over DDS with `hero view --robot dds`)", args.view),
            ("--object", args.object is not None),
            ("--table-height", args.table_height is not None),
        ]
    )
    if cfg.perception.perception == "oracle":
        raise InvalidInputError("--perception oracle reads the in-process simulator; a robot over DDS has none")
    setup = None
    if args.truth_log is not None:
        tail = TruthLogTail(args.truth_log)
        try:
            setup = server_setup(tail, cfg.scene)
        finally:
            tail.close()
    elif cfg.query is None:
        raise InvalidInputError(
            'a robot over DDS without a truth log has no scene to take a query from: say what to pick up, e.g. "red coke can"'
        )
    robot_cfg = robot_config(args)
    bring = bringup_config(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    camera = _camera(args)
    print(
        f"grasp over DDS (domain {args.domain}, {args.network_interface}"
        + (", lock-step" if args.lockstep else "")
        + f"): {'scene ' + setup.name if setup else 'the robot’s table'}; query {cfg.query or setup.query!r}; "
        f"controller {cfg.controller}; perception {cfg.perception.label}; odometry {cfg.odometry}; palm estimate "
        f"{cfg.ee}; judged: {'from ' + args.truth_log if setup else 'no (no truth log)'}",
    )

    def on_bringup(phase) -> None:
        print(f"  bring-up: {phase.value}", file=sys.stderr)

    try:
        result, log, perception, frame = run_grasp(
            cfg, robot_cfg, bring, camera, args.truth_log, setup, on_phase=print_phase, on_bringup=on_bringup
        )
    finally:
        camera.close()
    extra = {"robot": "dds", "domain": args.domain, "interface": args.network_interface, "lockstep": args.lockstep}
    files = write_results(out, cfg, result, log, perception, frame, extra)
    t = result.timings_s
    print(f"episode: {t['simulated']:.1f} s of robot time in {t['episode_wall']:.1f} s wall")
    return report(result, out, files)
