"""`hero calibrate camera`: head-camera extrinsic from an ArUco board with MOCAP markers (paper appendix)."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("calibrate", help="calibrate the head camera on the twin (ArUco board + MOCAP, Tsai–Lenz)")
    csub = p.add_subparsers(dest="target", required=True, parser_class=type(p))
    c = csub.add_parser("camera", help="T_base_camera from 60–70 board poses; error against the twin's hidden mount")
    c.add_argument("--robot", default="twin-a", help="twin-a | twin-b | twin-c | twin:<seed> | nominal (no deviations)")
    c.add_argument("--poses", type=int, default=65, help="board poses (paper: 60–70)")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--out", default="runs/calibrate_camera")
    c.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hero.tasks.camera_calibration import CameraCalibrationConfig, run_camera_calibration

    cfg = CameraCalibrationConfig(robot=args.robot, poses=args.poses, seed=args.seed)
    out = Path(args.out)
    summary = run_camera_calibration(cfg, out, command="hero " + " ".join(shlex.quote(a) for a in sys.argv[1:]))
    print((out / "report.md").read_text())
    print(f"wrote {out}/extrinsic.json, summary.json, report.md")
    return 0 if summary["target_met"] else 1
