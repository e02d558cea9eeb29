"""`hero bench speed`: medians and p99 of a control step per tracker, an IK solve, a plan, and the
closed-loop real-time factor with the Dex-3 model. Timings are wall-clock on this process's core."""

from __future__ import annotations

import platform
import time
from pathlib import Path
from typing import Callable

import numpy as np

from hero.bench.report import write_json
from hero.bench.targets import ReachTarget, sample_reach_targets
from hero.kinematics.ik import neutral_palm_rotation

# issue-2 targets (speed): wbc step ≤ 2 ms, IK ≤ 5 ms, plan ≤ 20 ms (cuRobo's GPU figure, paper §3.3), RTF ≥ 10×
TARGETS = {"control step wbc": 2.0, "ik solve": 5.0, "plan": 20.0}
RTF_TARGET = 10.0


def _stats(samples_s: list[float]) -> dict[str, float]:
    a = 1e3 * np.asarray(samples_s)
    return {"median_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99)), "n": int(a.size)}


def _time(fn: Callable[[], object], repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def _targets(n: int) -> list[ReachTarget]:
    return sample_reach_targets(per_height=max(2, 2 * ((n + 5) // 6)), seed=123, neutral_rotation=neutral_palm_rotation)[:n]


def run_speed_bench(out: Path, repeats: int = 300, command: str = "") -> str:
    from tqdm import tqdm

    from hero.errors import PlanningError
    from hero.kinematics.fk import Kinematics
    from hero.kinematics.ik import ReachIK
    from hero.planning.collision import CollisionWorld
    from hero.planning.planner import PlannerConfig, ReferencePlanner
    from hero.robot.g1 import default_body_pose
    from hero.sim import TableConfig
    from hero.tasks.reach import ReachConfig, ReachEpisode

    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict[str, float]] = {}
    targets = _targets(30)
    steps = tqdm(total=5, desc="bench speed", unit="part")

    # IK and planning from the standing pose, over the benchmark's target distribution and tables
    kin = Kinematics()
    ik = ReachIK(kin)
    q0 = default_body_pose()
    T0 = kin.standing_pelvis_pose(q0)
    ik_times, plan_times, sols = [], [], []
    for k in range(repeats):
        t = targets[k % len(targets)]
        t0 = time.perf_counter()
        sol = ik.solve(t.T_heading_palm, t.hand, q0, T0)
        ik_times.append(time.perf_counter() - t0)
        if sol.success and k < len(targets):
            table = TableConfig(height=t.table_height, edge_x=t.table_edge_x)
            sols.append((sol, t.hand, ReferencePlanner(CollisionWorld(tables=(table,)), PlannerConfig())))
    results["ik solve"] = _stats(ik_times)
    steps.update()
    plan_failures = 0
    for k in range(min(repeats, 150)):
        sol, hand, planner = sols[k % len(sols)]
        t0 = time.perf_counter()
        try:
            planner.plan(q0, T0, sol.q_body, sol.T_heading_pelvis, hand)
        except PlanningError:  # e.g. a goal posture within the table clearance: refused, not timed
            plan_failures += 1
            continue
        plan_times.append(time.perf_counter() - t0)
    results["plan"] = _stats(plan_times)  # successful plans only
    results["plan"]["refused"] = plan_failures
    steps.update()

    # control steps and real-time factor on a closed-loop reach per tracker
    rtf = {}
    for controller in ("wbc", "pd"):
        cfg = ReachConfig(controller=controller, seconds=8.0)
        episode = ReachEpisode(cfg)
        tracker = episode.tracker
        step_times: list[float] = []
        original = tracker.step

        def timed(inp, _orig=original):
            t0 = time.perf_counter()
            cmd = _orig(inp)
            step_times.append(time.perf_counter() - t0)
            return cmd

        tracker.step = timed  # type: ignore[method-assign]
        t0 = time.perf_counter()
        log = episode.run()
        wall = time.perf_counter() - t0
        results[f"control step {controller}"] = _stats(step_times)
        rtf[controller] = float(log.time[-1] / wall)
        steps.update()
    results["closed-loop real-time factor"] = {"wbc": rtf["wbc"], "pd": rtf["pd"]}
    steps.update()
    steps.close()

    lines = ["# Speed benchmark", "", f"Command: `{command}`", "",
             f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
             "one process, wall-clock; the closed loop includes physics (500 Hz), estimation, the tracker and replanning.", "",
             "| measurement | median (ms) | p99 (ms) | n | target | met |", "|---|---|---|---|---|---|"]
    for name, st in results.items():
        if "median_ms" in st:
            tgt = TARGETS.get(name)
            met = "–" if tgt is None else ("yes" if st["median_ms"] <= tgt else "**no**")
            lines.append(f"| {name} | {st['median_ms']:.3f} | {st['p99_ms']:.3f} | {st['n']} | "
                         f"{'–' if tgt is None else f'≤ {tgt:g} ms'} | {met} |")
    for c, v in rtf.items():
        lines.append(f"| real-time factor, closed loop ({c}) | {v:.1f}× | – | – | ≥ {RTF_TARGET:g}× | "
                     f"{'yes' if v >= RTF_TARGET else '**no**'} |")
    report = "\n".join(lines) + "\n"
    (out / "report.md").write_text(report)
    write_json(out / "results.json", {"command": command, "results": results})
    return report
