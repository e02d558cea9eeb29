"""The options of a G1 over DDS (``--robot dds`` on `hero reach` and `hero grasp`) and the configurations they
give: the DDS link, lock-step, the bring-up's ramps and the motion switcher."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    from hero.cli.main import finite_float
    from hero.deploy.dds import LOOPBACK, SIM_DOMAIN

    g = p.add_argument_group("a G1 over DDS (--robot dds)")
    g.add_argument(
        "--domain",
        type=int,
        default=SIM_DOMAIN,
        help=f"DDS domain (default {SIM_DOMAIN}: the simulator server; the robot is 0)",
    )
    g.add_argument(
        "--network-interface",
        default=LOOPBACK,
        help=f"the interface on the robot's network (default {LOOPBACK}: the simulator server)",
    )
    g.add_argument("--lockstep", action="store_true", help="drive `hero sim-server --lockstep` step by step")
    g.add_argument(
        "--truth-log",
        default=None,
        help="the simulator server's truth log, to judge the run against the simulator's truth",
    )
    g.add_argument("--ramp-seconds", type=finite_float, default=3.0, help="ramp to the default pose (s; 0: none)")
    g.add_argument("--hold-seconds", type=finite_float, default=1.0, help="hold the default pose before the task (s)")
    g.add_argument("--return-seconds", type=finite_float, default=3.0, help="return to the default pose after (s)")
    g.add_argument(
        "--ramp",
        choices=["tracker", "pd"],
        default="tracker",
        help="tracker (default): the controller balances along the ramps; pd: joint targets, the robot "
        "hangs on its hoist",
    )
    g.add_argument(
        "--debug-mode",
        action="store_true",
        help="the robot is in debug mode (L2+R2 on the remote): do not ask the motion switcher",
    )
    g.add_argument(
        "--rt-priority",
        type=int,
        default=None,
        help="run the LowCmd publisher (the wire process) under SCHED_FIFO at this priority (1–99)",
    )


def robot_config(args: argparse.Namespace, model_file: str | None = None):
    """The RealG1Config the options name."""
    from hero.deploy.dds import DdsConfig
    from hero.deploy.real_g1 import RealG1Config

    return RealG1Config(
        dds=DdsConfig(domain=args.domain, interface=args.network_interface),
        lockstep=args.lockstep,
        model_file=model_file,
        rt_priority=args.rt_priority,
    )


def bringup_config(args: argparse.Namespace):
    """The BringUpConfig the options name."""
    from hero.deploy.bringup import BringUpConfig

    return BringUpConfig(
        ramp_seconds=args.ramp_seconds,
        hold_seconds=args.hold_seconds,
        return_seconds=args.return_seconds,
        ramp=args.ramp,
        motion_switcher="skip" if args.debug_mode else "release",
    )


def refuse_simulator_options(flags: list[tuple[str, bool]]) -> None:
    """An in-process simulator option given for a robot over DDS is an error naming it."""
    from hero.errors import InvalidInputError

    given = [flag for flag, on in flags if on]
    if given:
        raise InvalidInputError(
            f"{', '.join(given)}: for the in-process simulator only; a robot over DDS has no "
            "such option (`hero sim-server` has its own)"
        )
