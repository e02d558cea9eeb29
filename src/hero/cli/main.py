"""`hero …` entry point. User errors print one clear line and exit 2, never a traceback."""

from __future__ import annotations

import argparse
import math
import os
import sys

from hero.errors import (
    BringUpError,
    HeroError,
    InvalidInputError,
    MissingEnvironmentError,
    ModelNotFoundError,
    RobotConnectionError,
    SafetyTripError,
)

EXIT_BAD_INPUT = 2  # malformed or out-of-range input (argparse uses 2 as well)
EXIT_NOT_FEASIBLE = 3  # a valid request the robot cannot do: unreachable target, no collision-free plan
EXIT_ROBOT = 4  # the robot over DDS: no answer, a refused bring-up, a safety trip (the robot is then damping)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own errors: usage + message, exit 2
        self.print_usage(sys.stderr)
        print(f"hero: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    from hero.cli import (
        bench_cmd,
        calibrate_cmd,
        collect_cmd,
        export_cmd,
        grasp_cmd,
        perceive_cmd,
        reach_cmd,
        robot_cmd,
        sim_server_cmd,
        train_cmd,
        view_cmd,
        workspace_cmd,
    )

    parser = _Parser(prog="hero", description="HERO: whole-body end-effector control for the Unitree G1 (simulation).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    grasp_cmd.add_parser(sub)
    reach_cmd.add_parser(sub)
    bench_cmd.add_parser(sub)
    collect_cmd.add_parser(sub)
    train_cmd.add_parser(sub)
    export_cmd.add_parser(sub)
    calibrate_cmd.add_parser(sub)
    perceive_cmd.add_parser(sub)
    workspace_cmd.add_parser(sub)
    view_cmd.add_parser(sub)
    robot_cmd.add_parser(sub)
    sim_server_cmd.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """The ``hero`` command. Run as the program (``argv`` None) it also closes the process's DDS participants
    before returning, and exits at once if cyclonedds does not finish that (:func:`_leave_dds`)."""
    code = _run(argv)
    if argv is None:
        _leave_dds(code)
    return code


def _leave_dds(code: int) -> None:
    dds = sys.modules.get("hero.deploy.dds")
    if dds is not None and not dds.close_participants():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)  # everything is recorded and the robot was left damping; only cyclonedds' teardown is skipped


def _run(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (InvalidInputError, ModelNotFoundError, MissingEnvironmentError) as exc:
        print(f"hero: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SafetyTripError as exc:
        print(f"hero: {exc}", file=sys.stderr)
        return EXIT_ROBOT
    except (RobotConnectionError, BringUpError) as exc:
        what = "robot" if isinstance(exc, RobotConnectionError) else "bring-up refused"
        print(
            f"hero: {what}: {exc} (nothing was commanded)" if isinstance(exc, BringUpError) else f"hero: {what}: {exc}",
            file=sys.stderr,
        )
        return EXIT_ROBOT
    except HeroError as exc:
        print(
            f"hero: {type(exc).__name__.removesuffix('Error').lower()}: {exc} (the robot did not move)", file=sys.stderr
        )
        return EXIT_NOT_FEASIBLE
    except KeyboardInterrupt:
        print("hero: interrupted; results recorded so far are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
