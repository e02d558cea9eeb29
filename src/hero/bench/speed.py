"""`hero bench speed`: medians and p99 of a control step per tracker, an IK solve, a plan, and the
closed-loop real-time factor with the Dex-3 model.

Timings are wall-clock, and beside them the process's CPU time: on a shared machine the wall clock also
counts the time other processes hold the core, the CPU time does not. The load average is recorded."""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path

import numpy as np

from hero.bench.report import write_json
from hero.bench.targets import ReachTarget, sample_reach_targets

# targets (speed): wbc step ≤ 2 ms, IK ≤ 5 ms, plan ≤ 20 ms (cuRobo's GPU figure, paper §3.3), RTF ≥ 10×, the
# learned policy's network ≤ 0.3 ms per step on the CPU
TARGETS = {"control step wbc": 2.0, "ik solve": 5.0, "plan": 20.0, "policy inference": 0.3}
CONTROLLERS = ("wbc", "pd", "policy")
RTF_TARGET = 10.0


class _Clock:
    """Wall and CPU time of timed sections."""

    def __init__(self) -> None:
        self.wall: list[float] = []
        self.cpu: list[float] = []
        self._t = (0.0, 0.0)

    def start(self) -> None:
        self._t = (time.perf_counter(), time.process_time())

    def stop(self) -> None:
        self.wall.append(time.perf_counter() - self._t[0])
        self.cpu.append(time.process_time() - self._t[1])

    def stats(self) -> dict[str, float]:
        a, c = 1e3 * np.asarray(self.wall), 1e3 * np.asarray(self.cpu)
        return {
            "median_ms": float(np.median(a)),
            "p99_ms": float(np.percentile(a, 99)),
            "cpu_median_ms": float(np.median(c)),
            "n": int(a.size),
        }


def _targets(n: int) -> list[ReachTarget]:
    return sample_reach_targets(per_height=max(2, 2 * ((n + 5) // 6)), seed=123)[:n]


def _policy_inference(tracker, repeats: int) -> dict[str, float]:
    """The policy network alone (onnxruntime, one thread) on the inputs of the episode just run."""
    x = tracker.state.history.vector()
    clock = _Clock()
    for _ in range(max(repeats, 1000)):
        clock.start()
        tracker.run(x)
        clock.stop()
    return clock.stats()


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
    steps = tqdm(total=3 + len(CONTROLLERS), desc="bench speed", unit="part")

    # IK and planning from the standing pose, over the benchmark's target distribution and tables
    kin = Kinematics()
    ik = ReachIK(kin)
    q0 = default_body_pose()
    T0 = kin.standing_pelvis_pose(q0)
    ik_clock, plan_clock, sols = _Clock(), _Clock(), []
    load_before = os.getloadavg()[0]
    for k in range(repeats):
        t = targets[k % len(targets)]
        ik_clock.start()
        sol = ik.solve(t.T_heading_palm, t.hand, q0, T0)
        ik_clock.stop()
        if sol.success and k < len(targets):
            table = TableConfig(height=t.table_height, edge_x=t.table_edge_x)
            sols.append((sol, t.hand, ReferencePlanner(CollisionWorld(tables=(table,)), PlannerConfig())))
    results["ik solve"] = ik_clock.stats()
    steps.update()
    plan_failures = 0
    for k in range(min(repeats, 150)):
        sol, hand, planner = sols[k % len(sols)]
        plan_clock.start()
        try:
            planner.plan(q0, T0, sol.q_body, sol.T_heading_pelvis, hand)
        except PlanningError:  # e.g. a goal posture within the table clearance: refused, not timed
            plan_failures += 1
            continue
        plan_clock.stop()
    results["plan"] = plan_clock.stats()  # successful plans only
    results["plan"]["refused"] = plan_failures
    steps.update()

    # control steps and real-time factor on a closed-loop reach per tracker
    # The real-time factor is simulated time over the wall time of the HERO loop's steps (physics at 500 Hz,
    # estimation, tracking, replanning); the episode's per-step judging and logging are timed apart.
    rtf, rtf_cpu, rtf_episode = {}, {}, {}
    for controller in CONTROLLERS:
        cfg = ReachConfig(controller=controller, seconds=8.0)
        episode = ReachEpisode(cfg)
        tracker, loop = episode.tracker, episode.loop
        clock, loop_clock = _Clock(), _Clock()
        original, original_loop_step = tracker.step, loop.step

        def timed(inp, _orig=original, _clock=clock):
            _clock.start()
            cmd = _orig(inp)
            _clock.stop()
            return cmd

        def timed_loop(_orig=original_loop_step, _clock=loop_clock):
            _clock.start()
            out = _orig()
            _clock.stop()
            return out

        tracker.step = timed  # type: ignore[method-assign]
        loop.step = timed_loop  # type: ignore[method-assign]
        t0 = time.perf_counter()
        log = episode.run()
        wall = time.perf_counter() - t0
        first_plan = wall - sum(loop_clock.wall)  # setup, first plan and the episode's logging
        results[f"control step {controller}"] = clock.stats()
        rtf[controller] = float(log.time[-1] / sum(loop_clock.wall))
        rtf_cpu[controller] = float(log.time[-1] / sum(loop_clock.cpu))
        rtf_episode[controller] = float(log.time[-1] / wall)
        results[f"episode overhead {controller}"] = {"seconds": first_plan}
        steps.update()
        if controller == "policy":
            results["policy inference"] = _policy_inference(tracker, repeats)
    results["closed-loop real-time factor"] = (
        dict(rtf)
        | {f"{c}_cpu": v for c, v in rtf_cpu.items()}
        | {f"{c}_episode_with_logging": v for c, v in rtf_episode.items()}
    )
    load = {"before": load_before, "after": os.getloadavg()[0], "cpus": os.cpu_count()}
    steps.update()
    steps.close()

    lines = [
        "# Speed benchmark",
        "",
        f"Command: `{command}`",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {load['cpus']} cores, Python "
        f"{platform.python_version()}; load average {load['before']:.1f} before, {load['after']:.1f} after "
        "(other processes sharing the cores inflate the wall clock, not the CPU time). One process; the "
        "closed loop includes physics (500 Hz), estimation, the tracker and replanning. Targets are judged "
        "on the wall-clock median.",
        "",
        "| measurement | median (ms) | p99 (ms) | CPU median (ms) | n | target | met |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, st in results.items():
        if "median_ms" in st:
            tgt = TARGETS.get(name)
            met = "–" if tgt is None else ("yes" if st["median_ms"] <= tgt else "**no**")
            lines.append(
                f"| {name} | {st['median_ms']:.3f} | {st['p99_ms']:.3f} | {st['cpu_median_ms']:.3f} | "
                f"{st['n']} | {'–' if tgt is None else f'≤ {tgt:g} ms'} | {met} |"
            )
    for c, v in rtf.items():
        lines.append(
            f"| real-time factor, closed loop ({c}) | {v:.1f}× | – | {rtf_cpu[c]:.1f}× | – | "
            f"≥ {RTF_TARGET:g}× | {'yes' if v >= RTF_TARGET else '**no**'} |"
        )
    for c, v in rtf_episode.items():
        lines.append(
            f"| real-time factor, whole episode with its per-step judging and log ({c}) | {v:.1f}× | – | – "
            f"| – | – | – |"
        )
    report = "\n".join(lines) + "\n"
    (out / "report.md").write_text(report)
    write_json(out / "results.json", {"command": command, "results": results, "load_average": load})
    return report
