"""`hero bench reach`: the paper's 180-target reach benchmark (Tables 2, 3, 5 and the CDF figure).

Every (controller, ablation, target) episode is one job; jobs run on a process pool and each finished
episode is appended to ``episodes.jsonl`` at once, so an interrupted run keeps what it recorded and a rerun
with the same output folder resumes where it stopped.
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hero.bench.metrics import EpisodeLog, EpisodeMetrics, Window, aggregate, episode_metrics
from hero.bench.paper_numbers import PAPER_TABLE2_SIM
from hero.bench.plots import plot_cdf, plot_error_vs_time
from hero.bench.report import reach_table_markdown, read_episode_records, write_json
from hero.bench.targets import PAPER_TABLE_HEIGHTS, ReachTarget, select_reach_benchmark
from hero.control.loop import LoopConfig
from hero.errors import HeroError, InvalidInputError
from hero.kinematics.ik import neutral_palm_rotation
from hero.tasks.reach import HOLD_SECONDS, ReachConfig, ReachEpisode, ReachLog

ABLATIONS: dict[str, LoopConfig] = {
    "full": LoopConfig(),
    "no_replan": LoopConfig(replan=False),
    "no_goal_adjust": LoopConfig(goal_adjust=False),
}
CONTROLLERS = ("wbc", "pd")
CURVE_DT = 0.1  # s, resolution of the stored error-vs-time curves


@dataclass(frozen=True)
class ReachBenchConfig:
    controllers: tuple[str, ...] = CONTROLLERS
    ablations: tuple[str, ...] = tuple(ABLATIONS)
    table_heights: tuple[float, ...] = PAPER_TABLE_HEIGHTS
    per_height: int = 60  # facts §7: 60 clips per height, 30 per hand
    seconds: float = 14.0  # facts §7: horizon max(14 s, clip + 6 s)
    workers: int = 2
    seed: int = 0

    def __post_init__(self) -> None:
        bad = [c for c in self.controllers if c not in CONTROLLERS]
        if bad or not self.controllers:
            raise InvalidInputError(f"controllers must be among {CONTROLLERS}, got {self.controllers}")
        bad = [a for a in self.ablations if a not in ABLATIONS]
        if bad or not self.ablations:
            raise InvalidInputError(f"ablations must be among {tuple(ABLATIONS)}, got {self.ablations}")
        if self.per_height < 2 or self.per_height % 2:
            raise InvalidInputError(f"targets per height must be an even number ≥ 2, got {self.per_height}")
        if not 1 <= self.workers <= 64:
            raise InvalidInputError(f"workers must lie in [1, 64], got {self.workers}")
        if not 3.0 <= self.seconds <= 120.0:
            raise InvalidInputError(f"seconds must lie in [3, 120], got {self.seconds}")


def summarise_episode(log: ReachLog, metrics: EpisodeMetrics | None = None) -> dict[str, Any]:
    """The numbers a reach run reports: final-second means (closed loop), hold-window means, flags
    (``metrics`` when the caller has already judged the log)."""
    metrics = metrics or judge(log)
    fell = bool(np.any(log.fell))
    return {
        "translation_error_cm": 100.0 * metrics.final_translation,
        "rotation_error_deg": float(np.rad2deg(metrics.final_rotation)),
        "joint_error_rad": metrics.final_joint,
        "hold_translation_error_cm": 100.0 * metrics.hold_translation,
        "hold_rotation_error_deg": float(np.rad2deg(metrics.hold_rotation)),
        "fell": fell,
        "reached": bool(metrics.c3),
        "S7.5": metrics.s75,
        "S5": metrics.s5,
        "C3": metrics.c3,
        "reach_end_s": log.reach_end_time,
        "duration_s": float(log.time[-1]) if log.time.size else 0.0,
        "replans_s": log.replan_times,
        "failed_replans": log.failed_replans,
        "goal_adjustments_s": log.goal_adjust_times,
        "grasp_trigger_s": log.grasp_trigger_time,
        "ik_residual_cm": 100.0 * log.ik_translation_residual,
        "ik_residual_deg": float(np.rad2deg(log.ik_rotation_residual)),
        "max_joint_velocity_over_limit": log.max_velocity_ratio,
        "finite": bool(np.all(np.isfinite(log.q)) and np.all(np.isfinite(log.tau_ff))),
    }


def judge(log: ReachLog) -> EpisodeMetrics:
    """Hold window [reach_end, reach_end + 3 s) and the final 1 s of the run (facts §7 "Windows")."""
    end = float(log.time[-1]) + 1e-9 if log.time.size else 1.0
    ep = EpisodeLog(time=log.time, translation_error=log.translation_error, rotation_error=log.rotation_error,
                    joint_error=log.joint_error, fell=log.fell)
    hold = Window(log.reach_end_time, max(log.reach_end_time + HOLD_SECONDS, log.reach_end_time + 1e-6))
    return episode_metrics(ep, hold, Window.final(end))


def _job(controller: str, ablation: str, target: ReachTarget, seconds: float) -> dict[str, Any]:
    cfg = ReachConfig(
        hand=target.hand, position=tuple(target.position), rpy=(target.roll, target.pitch, target.yaw),
        table_height=target.table_height, table_edge_x=target.table_edge_x, controller=controller,
        seconds=seconds, pad_horizon=True, loop=ABLATIONS[ablation], seed=target.index,
    )
    record: dict[str, Any] = {"key": _key(controller, ablation, target), "controller": controller,
                              "ablation": ablation, "target": target.name, "hand": target.hand.value,
                              "table_height": target.table_height}
    try:
        log = ReachEpisode(cfg).run()
    except HeroError as exc:
        record.update(error=f"{type(exc).__name__}: {exc}")
        return record
    m = judge(log)
    record.update(summarise_episode(log, m))
    record["metrics"] = {"hold": [m.hold_translation, m.hold_rotation, m.hold_joint],
                         "final": [m.final_translation, m.final_rotation, m.final_joint], "fell": m.fell}
    stride = max(1, int(round(CURVE_DT / (log.time[1] - log.time[0])))) if log.time.size > 1 else 1
    record["curve_t"] = log.time[::stride].round(3).tolist()
    record["curve_translation_cm"] = (100 * log.translation_error[::stride]).round(3).tolist()
    record["curve_rotation_deg"] = np.rad2deg(log.rotation_error[::stride]).round(2).tolist()
    return record


def _key(controller: str, ablation: str, target: ReachTarget) -> str:
    return f"{controller}/{ablation}/{target.name}"


def reach_targets(cfg: ReachBenchConfig) -> tuple[list[ReachTarget], dict[str, Any]]:
    """The benchmark's targets: facts §7 sampling, kept when our IK reaches them from the standing pose."""
    from hero.kinematics.fk import Kinematics
    from hero.kinematics.ik import ReachIK
    from hero.planning.collision import CollisionWorld
    from hero.robot.g1 import default_body_pose
    from hero.sim import TableConfig

    kin = Kinematics()
    ik = ReachIK(kin)
    q0 = default_body_pose()
    T0 = kin.standing_pelvis_pose(q0)

    worlds: dict[float, tuple[CollisionWorld, float]] = {}

    def accept(t: ReachTarget) -> bool:
        """IK meets its tolerance from the standing pose and the goal posture is collision-free
        (facts §7: collisions and limit hits always reject)."""
        sol = ik.solve(t.T_heading_palm, t.hand, q0, T0)
        if not sol.success:
            return False
        if t.table_height not in worlds:  # one world per height; tables differ only in their edge
            worlds[t.table_height] = (CollisionWorld(tables=(TableConfig(t.table_height, edge_x=t.table_edge_x),)), t.table_edge_x)
        world, edge0 = worlds[t.table_height]
        T = sol.T_heading_pelvis.copy()
        T[0, 3] += edge0 - t.table_edge_x  # the robot moved instead of the table: the same relative geometry
        return not world.in_collision(sol.q_body, T)

    bench = select_reach_benchmark(cfg.table_heights, cfg.per_height, cfg.seed, neutral_palm_rotation, accept)
    info = {"heights": [{"table_height": h.table_height, "candidates_drawn": h.candidates_drawn,
                         "accepted": {k.value: v for k, v in h.accepted.items()}} for h in bench.heights]}
    return list(bench.targets), info


def run_reach_bench(cfg: ReachBenchConfig, out: Path, command: str = "", progress: bool = True) -> dict[str, Any]:
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    targets, selection = reach_targets(cfg)
    jobs = [(c, a, t) for c in cfg.controllers for a in cfg.ablations for t in targets]
    jsonl = out / "episodes.jsonl"
    done = read_episode_records(jsonl)
    todo = [j for j in jobs if _key(j[0], j[1], j[2]) not in done]
    bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc="bench reach", unit="episode",
               file=sys.stderr, disable=not progress)
    with jsonl.open("a") as f:
        if cfg.workers == 1:
            for c, a, t in todo:
                rec = _job(c, a, t, cfg.seconds)
                done[rec["key"]] = rec
                f.write(json.dumps(rec) + "\n")
                f.flush()
                bar.update()
        else:
            with ProcessPoolExecutor(max_workers=cfg.workers) as pool:
                futures = [pool.submit(_job, c, a, t, cfg.seconds) for c, a, t in todo]
                for fut in as_completed(futures):
                    rec = fut.result()
                    done[rec["key"]] = rec
                    f.write(json.dumps(rec) + "\n")
                    f.flush()
                    bar.update()
    bar.close()
    return write_outputs(cfg, out, [done[_key(c, a, t)] for c, a, t in jobs], len(targets), selection, command)


def _metrics(rec: dict[str, Any]) -> EpisodeMetrics | None:
    m = rec.get("metrics")
    if m is None:
        return None
    return EpisodeMetrics(*m["hold"], *m["final"], fell=m["fell"], meta={"key": rec["key"]})


def write_outputs(cfg: ReachBenchConfig, out: Path, records: list[dict[str, Any]], n_targets: int,
                  selection: dict[str, Any], command: str) -> dict[str, Any]:
    results: dict[str, dict[str, Any]] = {}
    errors: dict[str, list[str]] = {}
    for c in cfg.controllers:
        for a in cfg.ablations:
            name = f"{c} ({a.replace('_', ' ')})"
            recs = [r for r in records if r["controller"] == c and r["ablation"] == a]
            eps = [m for m in (_metrics(r) for r in recs) if m is not None]
            results[name] = aggregate(eps, n_expected=n_targets)
            results[name]["not_finite"] = sum(1 for r in recs if r.get("finite") is False)
            results[name]["replans"] = sum(len(r.get("replans_s", [])) for r in recs)
            results[name]["failed_replans"] = sum(len(r.get("failed_replans", [])) for r in recs)
            errors[name] = [f"{r['target']}: {r['error']}" for r in recs if "error" in r]
            for h in cfg.table_heights:
                eh = [m for m, r in ((_metrics(r), r) for r in recs) if m is not None and r["table_height"] == h]
                results[name].setdefault("by_height", {})[f"{h:.2f}"] = aggregate(eh)
    table = reach_table_markdown(results, PAPER_TABLE2_SIM)
    lines = ["# Reach benchmark", "", f"Command: `{command}`", "",
             f"{n_targets} targets ({', '.join(f'{h:.2f}' for h in cfg.table_heights)} m tables); "
             "errors are final-second means of the true palm pose against the goal, fallen episodes "
             "excluded from the error statistics and counted in the fall rate.", "", table, ""]
    lines += ["| method | replans | refused replans (plan kept) | episodes with NaN |", "|---|---|---|---|"]
    lines += [f"| {name} | {r['replans']} | {r['failed_replans']} | {r['not_finite']} |" for name, r in results.items()]
    lines.append("")
    for name, errs in errors.items():
        if errs:
            lines += [f"**{name}: {len(errs)} episodes refused before motion**", ""] + [f"- {e}" for e in errs[:20]] + [""]
    (out / "report.md").write_text("\n".join(lines))
    write_json(out / "results.json", {"command": command, "config": cfg, "selection": selection, "results": results,
                                      "errors": errors})
    _plots(cfg, out, records)
    return results


def _plots(cfg: ReachBenchConfig, out: Path, records: list[dict[str, Any]]) -> None:
    ok = [r for r in records if "metrics" in r and not r["metrics"]["fell"]]
    by = lambda c, a: [r for r in ok if r["controller"] == c and r["ablation"] == a]  # noqa: E731
    full = {c: by(c, "full") for c in cfg.controllers if "full" in cfg.ablations}
    abl = {a: by("wbc" if "wbc" in cfg.controllers else cfg.controllers[0], a) for a in cfg.ablations}
    for name, groups in (("controllers", full), ("ablations", abl)):
        groups = {k: v for k, v in groups.items() if v}
        if not groups:
            continue
        plot_cdf({k: np.array([100 * r["metrics"]["final"][0] for r in v]) for k, v in groups.items()},
                 "translation error (cm)", out / f"cdf_translation_{name}.png")
        plot_cdf({k: np.array([np.rad2deg(r["metrics"]["final"][1]) for r in v]) for k, v in groups.items()},
                 "rotation error (deg)", out / f"cdf_rotation_{name}.png")
        n = min(len(r["curve_t"]) for v in groups.values() for r in v)
        t = np.array(groups[next(iter(groups))][0]["curve_t"][:n])
        plot_error_vs_time(t, {k: np.array([r["curve_translation_cm"][:n] for r in v]) for k, v in groups.items()},
                           out / f"error_vs_time_{name}.png")
