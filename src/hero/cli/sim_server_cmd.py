"""`hero sim-server`: the simulated G1 served over DDS as the robot serves itself (hero.deploy.sim_server)."""

from __future__ import annotations

import argparse
import signal
import sys


def add_parser(sub) -> None:
    from hero.cli.main import finite_float
    from hero.deploy.dds import LOOPBACK, SIM_DOMAIN

    p = sub.add_parser("sim-server", help="serve the simulated G1 over Unitree's DDS topics (loopback, domain 1)")
    p.add_argument(
        "--robot", default="nominal", help="nominal (default) or a digital twin: twin-a | twin-b | twin-c | twin:<seed>"
    )
    p.add_argument(
        "--scene",
        default="reach",
        help="reach (default: the reach task's table), empty (floor only), or a grasp scene "
        "(`hero perceive --list-scenes`)",
    )
    p.add_argument("--table-height", type=finite_float, default=0.74, help="reach scene: table top (m); 0: no table")
    p.add_argument(
        "--table-distance", type=finite_float, default=0.30, help="reach scene: table edge from the feet (m)"
    )
    p.add_argument("--scene-seed", type=int, default=0, help="grasp scenes: object placement seed")
    p.add_argument("--domain", type=int, default=SIM_DOMAIN, help=f"DDS domain (default {SIM_DOMAIN})")
    p.add_argument(
        "--network-interface",
        default=LOOPBACK,
        help=f"network interface (default {LOOPBACK}: unicast on 127.0.0.1 only)",
    )
    p.add_argument(
        "--lockstep",
        action="store_true",
        help="one control period of physics per numbered LowCmd (deterministic; for tests and benches)",
    )
    p.add_argument("--truth-log", default=None, help="JSONL of the true palm / pelvis poses (for judging only)")
    p.add_argument("--camera-hz", type=finite_float, default=0.0, help="head-camera RGB-D frames per second (0: off)")
    p.add_argument(
        "--motion-mode",
        choices=["", "ai"],
        default="",
        help="'ai': the built-in controller is active until a motion-switcher ReleaseMode",
    )
    p.add_argument(
        "--command-timeout",
        type=finite_float,
        default=None,
        help="damp when no LowCmd arrives for this many seconds (default: keep the last command)",
    )
    p.add_argument("--hand-state-hz", type=finite_float, default=500.0, help="Dex-3 state rate (default 500 Hz)")
    p.add_argument("--seconds", type=finite_float, default=None, help="stop after this much simulated time")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--model", default=None, help="robot model file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hero.deploy.dds import DdsConfig
    from hero.deploy.sim_server import SimServer, SimServerConfig

    cfg = SimServerConfig(
        dds=DdsConfig(domain=args.domain, interface=args.network_interface),
        robot=None if args.robot == "nominal" else args.robot,
        scene=args.scene,
        table_height=None if args.table_height == 0 else args.table_height,
        table_edge_x=args.table_distance,
        scene_seed=args.scene_seed,
        lockstep=args.lockstep,
        truth_log=args.truth_log,
        camera_hz=args.camera_hz,
        motion_mode=args.motion_mode,
        command_timeout=args.command_timeout,
        hand_state_hz=args.hand_state_hz,
        seconds=args.seconds,
        seed=args.seed,
        model_file=args.model,
    )
    server = SimServer(cfg)
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: server.stop())
    mode = "lock-step" if cfg.lockstep else "real time"
    print(
        f"hero sim-server: {args.robot} G1, scene {cfg.scene}, {mode}, DDS domain {cfg.dds.domain} on "
        f"{cfg.dds.interface}; Ctrl-C stops",
        file=sys.stderr,
        flush=True,
    )
    server.run()
    c = server.counts
    print(
        f"hero sim-server: stopped at t = {server.plant.time:.2f} s; {c['lowcmd']} LowCmd received, "
        f"{c['crc_dropped']} dropped for CRC, {c['wrong_mode_machine']} for mode_machine, {c['lost']} lost; "
        f"{c['states']} LowState sent; {c['overruns']} overruns",
        file=sys.stderr,
    )
    return 0
