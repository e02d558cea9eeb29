"""`hero view RUN`: replay a recorded reach in the web viewer; `--view` options for `hero reach` / `hero grasp`."""

from __future__ import annotations

import argparse
import json
import sys
import threading
from collections.abc import Callable

DEFAULT_HOST = "127.0.0.1"  # loopback: only this computer can open the viewer unless asked otherwise
DEFAULT_PORT = 8080


def _port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"port must lie in [0, 65535] (0: any free port), got {v}")
    return v


def add_view_options(p: argparse.ArgumentParser) -> None:
    """The live viewer's options of a task command."""
    from hero.cli.main import finite_float

    p.add_argument("--view", action="store_true", help="watch the run live in the web viewer (viser)")
    p.add_argument(
        "--view-host",
        default=DEFAULT_HOST,
        help="address the viewer listens on (default 127.0.0.1; 0.0.0.0 opens it to the network)",
    )
    p.add_argument(
        "--view-port",
        type=_port,
        default=DEFAULT_PORT,
        help="viewer port (default 8080; a busy port moves to the next free one)",
    )
    p.add_argument(
        "--view-speed",
        type=finite_float,
        default=1.0,
        help="pace the run to this multiple of real time while viewing (default 1; 0: unpaced)",
    )
    p.add_argument(
        "--view-truth",
        action="store_true",
        help="also draw the simulator's true pelvis, palms and objects (labelled 'simulator truth')",
    )
    p.add_argument(
        "--view-hold",
        type=finite_float,
        default=None,
        metavar="SECONDS",
        help="keep the viewer open this long after the run (default: until Ctrl+C)",
    )


def add_parser(sub) -> None:
    from hero.cli.main import finite_float

    p = sub.add_parser("view", help="replay a recorded reach (a `hero reach` output folder) in the web viewer")
    p.add_argument("run", help="the run folder (or its log.npz), e.g. runs/reach")
    p.add_argument("--host", default=DEFAULT_HOST, help="address to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=_port, default=DEFAULT_PORT, help="port (default 8080)")
    p.add_argument("--speed", type=finite_float, default=1.0, help="playback speed × real time (default 1; 0: at once)")
    p.add_argument("--repeat", action="store_true", help="loop the replay until Ctrl+C")
    p.add_argument(
        "--truth",
        action="store_true",
        help="also draw the simulator's palm path the run recorded (labelled 'simulator truth')",
    )
    p.add_argument(
        "--hold",
        type=finite_float,
        default=None,
        metavar="SECONDS",
        help="keep the viewer open this long after the replay (default: until Ctrl+C)",
    )
    p.set_defaults(func=run)


def check_view_args(speed: float, hold: float | None) -> None:
    from hero.deploy.viewer import Pacer
    from hero.errors import InvalidInputError

    Pacer(speed)  # validates the range
    if hold is not None and not 0.0 <= hold <= 86_400.0:
        raise InvalidInputError(f"hold must lie in [0, 86400] s, got {hold}")


def open_viewer(host: str, port: int, model_file: str | None = None):
    from hero.deploy.viewer import Viewer, ViewerConfig

    print(f"starting the viewer on {host}:{port} …", file=sys.stderr)
    viewer = Viewer(ViewerConfig(host=host, port=port, model_file=model_file))
    print(f"viewer: open {viewer.url} in a browser", file=sys.stderr)
    return viewer


def open_task_viewer(args: argparse.Namespace, model_file: str | None = None):
    """The viewer for ``--view`` (None without it); the options are checked before anything starts."""
    if not args.view:
        return None
    check_view_args(args.view_speed, args.view_hold)
    return open_viewer(args.view_host, args.view_port, model_file)


def hold(viewer, seconds: float | None) -> None:
    """Keep serving ``seconds`` (None: until Ctrl+C) so the last state can be looked at."""
    if seconds == 0:
        return
    print(
        f"viewer: {viewer.url} stays open " + ("until Ctrl+C" if seconds is None else f"for {seconds:g} s"),
        file=sys.stderr,
    )
    try:
        threading.Event().wait(seconds)
    except KeyboardInterrupt:
        pass


def chain(*callbacks: Callable | None) -> Callable | None:
    """One callback calling each given one in turn (None when none is given)."""
    present = [c for c in callbacks if c is not None]
    if not present:
        return None

    def call(*a, **kw) -> None:
        for c in present:
            c(*a, **kw)

    return call


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from hero.deploy.viewer import TRUTH_COLOR, ReplaySource, replay
    from hero.robot.g1 import Hand
    from hero.sim.scene import TableConfig

    check_view_args(args.speed, args.hold)
    source = ReplaySource(args.run)
    summary_path = source.path.parent / "summary.json"
    config = json.loads(summary_path.read_text()).get("config", {}) if summary_path.is_file() else {}
    hand = Hand(config.get("hand", "right"))
    if not source.estimated_base:
        print(
            "note: this log has no odometry estimate; the pelvis is drawn upright at the simulator's recorded position",
            file=sys.stderr,
        )
    viewer = open_viewer(args.host, args.port)
    try:
        if config.get("table_height"):
            viewer.show_table(TableConfig(height=config["table_height"], edge_x=config.get("table_distance", 0.30)))
        if "T_world_goal" in source.arrays:
            viewer.show_frame(
                "/plan/palm_target", source.arrays["T_world_goal"], 0.1, label=f"{hand.value} palm target"
            )
        viewer.show_path("/estimate/palm_path", source.palm_path(hand))
        if args.truth and "palm_world" in source.arrays:
            viewer.show_path("/simulator_truth/palm_path", source.arrays["palm_world"], color=TRUTH_COLOR)
        viewer.set_status("run", f"replay of {source.path.parent} ({source.time[-1]:.1f} s, {hand.value} hand)")
        stop = threading.Event()
        with tqdm(
            total=100,
            desc="replay",
            unit="%",
            file=sys.stderr,
            mininterval=0.5,
            bar_format="{l_bar}{bar}| {elapsed}<{remaining}",
        ) as bar:

            def progress(frac: float) -> None:
                pct = int(frac * 100)
                if pct > bar.n:
                    bar.update(pct - bar.n)

            try:
                drawn = replay(
                    viewer,
                    source,
                    speed=args.speed,
                    repeat=args.repeat,
                    stop=stop,
                    progress=None if args.repeat else progress,
                )
            except KeyboardInterrupt:
                return 0
        print(f"replayed {drawn} states of {source.path}")
        hold(viewer, args.hold)
    finally:
        viewer.close()
    return 0
