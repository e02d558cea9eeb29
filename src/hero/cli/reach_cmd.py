"""`hero reach`: one reach episode with a progress bar, a summary, logs, a plot and optionally a video."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import numpy as np

from hero.cli import view_cmd
from hero.control.loop import LoopConfig
from hero.robot.g1 import Hand
from hero.sim import PushConfig


def add_parser(sub) -> None:
    from hero.cli.main import finite_float
    from hero.control.registry import TRACKERS
    from hero.tasks.reach import ODOMETRIES

    p = sub.add_parser("reach", help="reach a palm target with the HERO loop in simulation")
    p.add_argument("--hand", choices=[h.value for h in Hand], default="right")
    p.add_argument(
        "--target",
        nargs=3,
        type=finite_float,
        metavar=("X", "Y", "Z"),
        default=[0.40, -0.20, 0.85],
        help="palm target position (m) in --frame (default: 0.40 -0.20 0.85)",
    )
    p.add_argument(
        "--rpy",
        nargs=3,
        type=finite_float,
        metavar=("ROLL", "PITCH", "YAW"),
        default=[0.0, 0.0, 0.0],
        help="palm target orientation in degrees: yaw 0 = fingers forward, palm facing the midline; "
        "negative pitch = fingers down (default: 0 0 0)",
    )
    p.add_argument(
        "--frame",
        choices=["heading", "pelvis", "world"],
        default="heading",
        help="heading (default) = the paper's robot frame: gravity-aligned, origin on the floor "
        "between the feet, x forward; pelvis = the base link; world = the simulator's world",
    )
    p.add_argument("--table-height", type=finite_float, default=0.74, help="table top height (m); 0 for no table")
    p.add_argument(
        "--table-distance", type=finite_float, default=0.30, help="table edge distance from the feet centre (m)"
    )
    p.add_argument(
        "--controller",
        choices=list(TRACKERS),
        default="wbc",
        help="tracker: wbc (default), pd (the paper's baseline), wbc_plain (the WBC without limit-aware ΔE steps)",
    )
    p.add_argument("--seconds", type=finite_float, default=14.0, help="episode length (s), 1–600")
    p.add_argument("--no-replan", action="store_true", help="ablation: never replan")
    p.add_argument("--no-goal-adjust", action="store_true", help="ablation: no goal adjustment")
    p.add_argument("--replan-every", type=int, default=300, help="replan every k control steps (paper: 300)")
    p.add_argument(
        "--replan-settled",
        action="store_true",
        help="the paper's schedule: replan every k steps even while the settled palm is within δ of the goal "
        "(default: such a replan is skipped)",
    )
    p.add_argument(
        "--paper-loop",
        action="store_true",
        help="the paper's loop exactly: ΔE against the plan until the next replan (default: after the "
        "reach, hold the goal as seen from the current odometry)",
    )
    p.add_argument(
        "--odometry",
        choices=list(ODOMETRIES),
        default="leg_fk",
        help="base odometry: leg_fk (default: analytical leg odometry with the IMU's tilt), learned ξ "
        "(paper, with the IMU, with both legs, or with both; --models), or an oracle: mocap (with "
        "--robot), ground_truth (the simulator's pelvis)",
    )
    p.add_argument(
        "--ee",
        choices=["analytical", "learned", "mocap"],
        default="analytical",
        help="palm estimate f_EE: analytical FK (default), learned η, or the MOCAP oracle",
    )
    p.add_argument("--models", default=None, help="`hero train` folder with the learned checkpoints")
    p.add_argument(
        "--robot",
        default=None,
        help="the digital twin to drive (twin-a | twin-b | twin-c | twin:<seed>), or dds: a G1 over DDS "
        "(the real robot or `hero sim-server`); default: the nominal model",
    )
    p.add_argument("--delay", type=int, default=0, help="control delay in control steps (0–2)")
    p.add_argument("--noise", action="store_true", help="add encoder and IMU noise")
    p.add_argument(
        "--push",
        nargs=3,
        type=finite_float,
        metavar=("FX", "FY", "FZ"),
        default=None,
        help="push the pelvis with this force (N) for 0.2 s at t = 2 s",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--model", default=None, help="robot model file (default: $HERO_G1_MODEL or Menagerie's g1_with_hands.xml)"
    )
    p.add_argument("--out", default="runs/reach", help="output folder (default: runs/reach)")
    p.add_argument("--video", action="store_true", help="also render an MP4 offscreen")
    view_cmd.add_view_options(p)
    from hero.cli import dds_options

    dds_options.add_arguments(p)
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace):
    from hero.tasks.reach import ReachConfig

    return ReachConfig(
        hand=Hand(args.hand),
        position=tuple(args.target),
        rpy=tuple(np.deg2rad(args.rpy)),
        frame=args.frame,
        table_height=None if args.table_height == 0 else args.table_height,
        table_edge_x=args.table_distance,
        controller=args.controller,
        seconds=args.seconds,
        loop=LoopConfig(
            replan=not args.no_replan,
            goal_adjust=not args.no_goal_adjust,
            replan_every_steps=args.replan_every,
            hold_goal_after_reach=not (args.paper_loop or args.no_replan),
            replan_only_beyond=None if (args.paper_loop or args.replan_settled) else LoopConfig.replan_only_beyond,
        ),
        odometry=args.odometry,
        ee=args.ee,
        models=args.models,
        robot=args.robot,
        control_delay_steps=args.delay,
        sensor_noise=args.noise,
        push=None if args.push is None else PushConfig(force=tuple(args.push), start=2.0, duration=0.2),
        seed=args.seed,
        model_file=args.model,
    )


def screen_target(cfg) -> None:
    """Raise UnreachableTargetError when the batched solver's relaxed whole-body check cannot reach the goal."""
    from hero.errors import UnreachableTargetError
    from hero.kinematics.batched_ik import quick_reachability, standing_T_heading_pelvis
    from hero.tasks.reach import goal_pose

    T_goal = goal_pose(cfg)
    if cfg.frame == "pelvis":
        T_goal = standing_T_heading_pelvis(cfg.model_file) @ T_goal
    verdict = quick_reachability(cfg.hand, T_goal, model_file=cfg.model_file)
    if not verdict.reachable:
        raise UnreachableTargetError(
            f"{cfg.hand.value} palm target {np.round(T_goal[:3, 3], 3).tolist()} (heading "
            f"frame) is out of reach: {verdict.reason}",
            verdict.position_residual,
            verdict.rotation_residual,
        )


def run(args: argparse.Namespace) -> int:
    from hero.cli.progress import percent_bar
    from hero.tasks.reach import ReachEpisode

    cfg = config_from_args(args)  # validates everything before anything runs
    screen_target(cfg)  # an unreachable target is refused in milliseconds, before the plant is built
    if cfg.robot == "dds":
        from hero.cli import reach_dds

        return reach_dds.run(args, cfg)
    out = Path(args.out)
    viewer = view_cmd.open_task_viewer(args, cfg.model_file)
    try:
        episode = ReachEpisode(cfg)
        recorder = follower = None
        if args.video:
            from hero.sim.video import VideoRecorder

            recorder = VideoRecorder(episode.plant, out / "reach.mp4")
        if viewer is not None:
            from hero.deploy.viewer import LoopFollower, simulator_truth

            follower = LoopFollower(
                viewer,
                episode.loop,
                args.view_speed,
                truth=(lambda: simulator_truth(episode.plant)) if args.view_truth else None,
            )
        out.mkdir(parents=True, exist_ok=True)
        with percent_bar(f"reach ({cfg.controller}, {cfg.hand.value} hand)") as (bar, progress):
            log = episode.run(progress=progress, frame_callback=view_cmd.chain(recorder, follower))
        if recorder is not None:
            recorder.close()
        if follower is not None:
            follower.draw()
        episode.plant.close()
        _write_outputs(args, cfg, out, log)
        if viewer is not None:
            view_cmd.hold(viewer, args.view_hold)
    finally:
        if viewer is not None:
            viewer.close()
    return 0


def _write_outputs(args: argparse.Namespace, cfg, out: Path, log) -> None:
    from hero.bench.plots import plot_episode
    from hero.bench.reach import summarise_episode as episode_summary
    from hero.bench.report import write_json
    from hero.tasks.reach import ORACLE_ESTIMATORS

    log.save_npz(out / "log.npz")
    summary = episode_summary(log)
    summary["command"] = "hero " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    summary["config"] = {
        "hand": cfg.hand.value,
        "target": list(cfg.position),
        "rpy_deg": list(np.rad2deg(cfg.rpy)),
        "frame": cfg.frame,
        "table_height": cfg.table_height,
        "table_distance": cfg.table_edge_x,
        "controller": cfg.controller,
        "seconds": cfg.seconds,
        "replan": cfg.loop.replan,
        "goal_adjust": cfg.loop.goal_adjust,
        "odometry": cfg.odometry,
        "ee": cfg.ee,
        "robot": cfg.robot,
        "oracles": [x for x in (cfg.odometry, cfg.ee) if x in ORACLE_ESTIMATORS],
        "hold_goal_after_reach": cfg.loop.hold_goal_after_reach,
        "replan_only_beyond": cfg.loop.replan_only_beyond,
        "seed": cfg.seed,
    }
    write_json(out / "summary.json", summary)
    plot_episode(
        log.time,
        log.translation_error,
        log.rotation_error,
        out / "error_vs_time.png",
        events=[(t, "replan") for t in log.replan_times]
        + ([(log.grasp_trigger_time, "grasp trigger")] if log.grasp_trigger_time is not None else []),
    )
    print(
        f"translation error {summary['translation_error_cm']:.2f} cm, rotation error {summary['rotation_error_deg']:.2f}°, "
        f"joint error {summary['joint_error_rad']:.3f} rad (final-second means); fell: {summary['fell']}; "
        f"reached: {summary['reached']}"
    )
    print(f"wrote {out}/summary.json, log.npz, error_vs_time.png" + (", reach.mp4" if args.video else ""))
