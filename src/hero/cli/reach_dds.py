"""`hero reach --robot dds`: the reach on a G1 over DDS (a real robot or `hero sim-server`), inside the bring-up.

With ``--truth-log`` (the file `hero sim-server --truth-log` writes) the run is judged against the simulator's true
palm and written like an in-process reach (summary.json, log.npz, error_vs_time.png); without it only the robot's
own estimate of its goal error is reported — a real robot has no truth.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import numpy as np


def run(args: argparse.Namespace, cfg) -> int:
    from hero.bench.plots import plot_episode
    from hero.bench.reach import summarise_episode
    from hero.bench.report import write_json
    from hero.cli.dds_options import bringup_config, refuse_simulator_options, robot_config
    from hero.cli.progress import percent_bar
    from hero.deploy.reach import check_robot_estimators, judge_reach, run_reach

    check_robot_estimators(cfg.ee, cfg.odometry)
    refuse_simulator_options(
        [("--video", args.video), ("--delay", args.delay), ("--noise", args.noise), ("--push", args.push is not None)]
    )
    robot_cfg = robot_config(args, cfg.model_file)
    bring = bringup_config(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with percent_bar(f"reach over DDS ({cfg.controller}, {cfg.hand.value} hand)") as (bar, progress):

        def phase(p) -> None:
            bar.set_postfix_str(p.value)

        rec = run_reach(cfg, robot_cfg, bring, progress, on_phase=phase)
    command = "hero " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    config = {
        "hand": cfg.hand.value,
        "target": list(cfg.position),
        "rpy_deg": list(np.rad2deg(cfg.rpy)),
        "frame": cfg.frame,
        "table_height": cfg.table_height,
        "controller": cfg.controller,
        "seconds": cfg.seconds,
        "odometry": cfg.odometry,
        "ee": cfg.ee,
        "robot": "dds",
        "domain": args.domain,
        "interface": args.network_interface,
        "lockstep": args.lockstep,
    }
    if args.truth_log is None:
        est = 100.0 * float(np.mean(rec.goal_error_estimated[-50:]))
        write_json(
            out / "summary.json",
            {"command": command, "config": config, "judged": False, "estimated_translation_error_cm": est},
        )
        print(f"estimated translation error {est:.2f} cm (the robot's own estimate, final second; no truth log)")
        print(f"wrote {out}/summary.json")
        return 0
    log = judge_reach(cfg, rec, args.truth_log)
    log.save_npz(out / "log.npz")
    summary = summarise_episode(log)
    summary.update(command=command, config=config, judged=True, final_palm_world=log.palm_world[-1].tolist())
    write_json(out / "summary.json", summary)
    plot_episode(
        log.time,
        log.translation_error,
        log.rotation_error,
        out / "error_vs_time.png",
        events=[(t, "replan") for t in log.replan_times],
    )
    print(
        f"translation error {summary['translation_error_cm']:.2f} cm, rotation error "
        f"{summary['rotation_error_deg']:.2f}°, joint error {summary['joint_error_rad']:.3f} rad (final-second "
        f"means, simulator truth); fell: {summary['fell']}; reached: {summary['reached']}"
    )
    print(f"wrote {out}/summary.json, log.npz, error_vs_time.png")
    return 0
