"""`hero robot check | record-camera`: read-only first contact with a G1 over DDS, and recording its camera."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_parser(sub) -> None:
    from hero.cli.main import finite_float
    from hero.deploy.dds import ROBOT_DOMAIN

    p = sub.add_parser("robot", help="a real G1 (or the simulator server) over Unitree's DDS interface")
    rsub = p.add_subparsers(dest="robot_command", required=True, parser_class=type(p))
    c = rsub.add_parser("check", help="listen and report what the robot publishes; commands nothing")
    c.add_argument(
        "--network-interface",
        default=None,
        help="the PC's interface on the robot's network (e.g. enp3s0; lo: the simulator server)",
    )
    c.add_argument("--domain", type=int, default=ROBOT_DOMAIN, help=f"DDS domain (default {ROBOT_DOMAIN}: the robot)")
    c.add_argument("--seconds", type=finite_float, default=3.0, help="how long to listen (default 3 s)")
    c.add_argument("--json", default=None, help="also write the report as JSON here")
    c.set_defaults(func=run_check)

    r = rsub.add_parser("record-camera", help="record head-camera RGB-D frames to an .npz for offline perception")
    r.add_argument(
        "--source",
        choices=["realsense", "dds"],
        default="realsense",
        help="realsense (pyrealsense2) or dds (the simulator server's frames)",
    )
    r.add_argument("--frames", type=int, default=30)
    r.add_argument("--interval", type=finite_float, default=0.0, help="seconds between frames")
    r.add_argument("--network-interface", default="lo", help="dds source: interface (default lo)")
    r.add_argument("--domain", type=int, default=1, help="dds source: domain (default 1)")
    r.add_argument("--out", required=True, help="the .npz to write")
    r.set_defaults(func=run_record)


def run_check(args: argparse.Namespace) -> int:
    from hero.deploy.check import format_report, listen
    from hero.deploy.dds import DdsConfig

    rep = listen(DdsConfig(domain=args.domain, interface=args.network_interface), args.seconds)
    print(format_report(rep))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(rep.to_dict(), indent=1))
    if rep.states == 0:
        print("hero: robot check: no LowState received", file=sys.stderr)
        return 4
    return 0


def run_record(args: argparse.Namespace) -> int:
    from hero.deploy.camera import DdsCamera, RealSenseCamera, record_frames
    from hero.deploy.dds import DdsConfig

    cam = (
        RealSenseCamera()
        if args.source == "realsense"
        else DdsCamera(DdsConfig(domain=args.domain, interface=args.network_interface))
    )
    try:
        path = record_frames(cam, args.out, args.frames, args.interval)
    finally:
        cam.close()
    print(f"wrote {args.frames} frames to {path}")
    return 0
