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
from hero.bench.paper_numbers import (
    PAPER_TABLE2_SIM, PAPER_TABLE4_FORWARD_MODEL, PAPER_TABLE5_ABLATION, TWIN_REACH_MAX_CM, TWIN_REACH_ORACLE_MARGIN,
)
from hero.bench.plots import plot_cdf, plot_error_vs_time
from hero.bench.report import reach_table_markdown, read_episode_records, write_json
from hero.bench.targets import PAPER_TABLE_HEIGHTS, ReachTarget, select_reach_benchmark
from hero.control.loop import LoopConfig
from hero.control.registry import TRACKERS
from hero.errors import HeroError, InvalidInputError
from hero.kinematics.ik import neutral_palm_rotation
from hero.sim.twin import resolve_seed
from hero.tasks.reach import (
    EE_ESTIMATORS, HOLD_SECONDS, LEARNED_ODOMETRY_VARIANTS, ODOMETRIES, ReachConfig, ReachEpisode, ReachLog,
)

ABLATIONS: dict[str, LoopConfig] = {
    "full": LoopConfig(),
    # no replanning at all: the first plan's reference is tracked to the end (holding the goal from the current
    # odometry after the reach is a replan of the EE reference at every step, so it goes too)
    "no_replan": LoopConfig(replan=False, hold_goal_after_reach=False),
    "no_goal_adjust": LoopConfig(goal_adjust=False),
    # the paper's loop exactly: ΔE against the plan until the next replan (ours holds the goal after the reach)
    "paper_loop": LoopConfig(hold_goal_after_reach=False),
    # ours: the full loop, but a due replan is skipped while the settled palm is within δ of the goal
    "quiet_replan": LoopConfig(replan_only_beyond=LoopConfig.grasp_threshold),
}
DEFAULT_ABLATIONS = ("full", "no_replan", "no_goal_adjust", "paper_loop")
# wbc_limits: ours, the WBC with limit-aware ΔE steps (not yet default); policy: the learned π_t (control.policy)
CONTROLLERS = TRACKERS
DEFAULT_CONTROLLERS = ("wbc", "pd")
# The loop's (EE estimate, base odometry) per estimator set (tasks.reach EE_ESTIMATORS / ODOMETRIES). "sim" is
# the nominal simulation's: analytical FK, which is exact there, and the simulator's pelvis pose (paper §5.2:
# "in simulation, analytical FK and odometry are exact"). On the twin, "EE/odometry" names any pair: paper
# Table 4's rows (fk/fk … mocap/mocap), ours with the ξ variants (learned/learned_imu: ξ with the IMU's gravity
# direction, learned_legs: with both legs' encoders, learned_legs_imu: with both), and mixed pairs such as
# learned/mocap that split a set's error between its two estimates.
_EE_SHORT = {"fk" if e == "analytical" else e: e for e in EE_ESTIMATORS}
_ODOMETRY_SHORT = {"fk" if o == "leg_fk" else o: o for o in ODOMETRIES if o != "ground_truth"}
ESTIMATOR_SETS: dict[str, tuple[str, str]] = {"sim": ("analytical", "ground_truth")} | {
    f"{e}/{o}": (ee, odo) for e, ee in _EE_SHORT.items() for o, odo in _ODOMETRY_SHORT.items()}
_PAPER_TABLE4_NAMES = {"fk/fk": "FK / FK", "learned/fk": "Ours / FK", "fk/learned": "FK / Ours",
                       "learned/learned": "Ours / Ours", "mocap/mocap": "MoCap / MoCap"}
TWIN_ESTIMATORS = tuple(_PAPER_TABLE4_NAMES)  # the default sets on the twin: paper Table 4's rows
_PAPER_TABLE5_NAMES = {"full": "HERO (full)", "no_replan": "w/o Replan", "no_goal_adjust": "w/o Goal Adj."}
CURVE_DT = 0.1  # s, resolution of the stored error-vs-time curves


@dataclass(frozen=True)
class ReachBenchConfig:
    controllers: tuple[str, ...] = DEFAULT_CONTROLLERS
    ablations: tuple[str, ...] = DEFAULT_ABLATIONS
    table_heights: tuple[float, ...] = PAPER_TABLE_HEIGHTS
    per_height: int = 60  # facts §7: 60 clips per height, 30 per hand
    seconds: float = 14.0  # facts §7: horizon max(14 s, clip + 6 s)
    workers: int = 2
    seed: int = 0
    robot: str | None = None  # None: the nominal simulation; a twin name: the digital twin (issue 5, Tables 4–5)
    estimators: tuple[str, ...] = ("sim",)  # ESTIMATOR_SETS keys
    models: str | None = None  # `hero train` folder for the learned estimators
    ablate_with: tuple[str, ...] = ()  # on the twin, the sets the ablations run with; () = learned/learned

    def __post_init__(self) -> None:
        bad = [e for e in self.estimators if e not in ESTIMATOR_SETS]
        if bad or not self.estimators:
            raise InvalidInputError(f"estimators must be among {tuple(ESTIMATOR_SETS)}, got {self.estimators}")
        if self.robot is None and self.estimators not in (("sim",), ("fk/fk",)):
            raise InvalidInputError("on the nominal simulation the estimators are 'sim' or 'fk/fk' (analytical FK and "
                                    "leg odometry); other sets need the digital twin (--robot twin-a, …)")
        if self.robot is not None:
            resolve_seed(self.robot)
            if "sim" in self.estimators:
                raise InvalidInputError("on the twin the simulator's pose is no estimator; use mocap/mocap as the oracle")
            bad = [e for e in self.ablate_with if e not in self.estimators]
            if bad:
                raise InvalidInputError(f"--ablate-with sets must be among the estimators {self.estimators}, got {bad}")
            needs = [e for e in self.estimators if "learned" in e]
            if needs:
                self._check_models(needs)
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

    def _check_models(self, sets: list[str]) -> None:
        """Every checkpoint the learned estimator sets load exists, before any episode runs."""
        from hero.estimation.learned import end_effector_checkpoints, odometry_checkpoint

        if self.models is None:
            raise InvalidInputError(f"estimator sets {sets} need --models (a `hero train` folder)")
        need: set[Path] = set()
        for e in sets:
            ee, odo = ESTIMATOR_SETS[e]
            if ee == "learned":
                need |= set(end_effector_checkpoints(self.models).values())
            if odo in LEARNED_ODOMETRY_VARIANTS:
                need.add(odometry_checkpoint(self.models, **LEARNED_ODOMETRY_VARIANTS[odo]))
        missing = sorted(p.name for p in need if not p.is_file())
        if missing:
            raise InvalidInputError(f"{self.models} lacks {', '.join(missing)}; train them with "
                                    "`hero train fk` and `hero train odometry` (--imu for the _imu model, --both-legs for _legs)")

    def groups(self) -> list[tuple[str, str, str]]:
        """(controller, ablation, estimators) of every reported row. The ablations run for the first controller
        only (the others run the full loop); on the twin the full loop runs with every estimator set and the
        ablations with the :attr:`ablated_sets` (default: the learned estimators, paper Tables 4 and 5)."""
        main = self.controllers[0]
        return [(c, a, e) for c in self.controllers for e in self.estimators for a in self.ablations
                if a == "full" or (c == main and (self.robot is None or e in self.ablated_sets))]

    @property
    def ablated_sets(self) -> tuple[str, ...]:
        return tuple(e for e in (self.ablate_with or ("learned/learned",)) if e in self.estimators)

    def jobs(self, targets: list[ReachTarget]) -> list[tuple[str, str, str, ReachTarget]]:
        """(controller, ablation, estimators, target) of every episode."""
        return [(c, a, e, t) for c, a, e in self.groups() for t in targets]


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


def _job(controller: str, ablation: str, estimators: str, target: ReachTarget, seconds: float,
         robot: str | None = None, models: str | None = None) -> dict[str, Any]:
    ee, odometry = ESTIMATOR_SETS[estimators]
    cfg = ReachConfig(
        hand=target.hand, position=tuple(target.position), rpy=(target.roll, target.pitch, target.yaw),
        table_height=target.table_height, table_edge_x=target.table_edge_x, controller=controller,
        seconds=seconds, pad_horizon=True, loop=ABLATIONS[ablation], seed=target.index,
        ee=ee, odometry=odometry, models=models, robot=robot,
    )
    record: dict[str, Any] = {"key": _key(controller, ablation, estimators, target), "controller": controller,
                              "ablation": ablation, "estimators": estimators, "target": target.name,
                              "hand": target.hand.value, "table_height": target.table_height}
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


def _key(controller: str, ablation: str, estimators: str, target: ReachTarget) -> str:
    # the nominal simulation's keys predate estimator sets: files of earlier runs still resume
    if estimators == "sim":
        return f"{controller}/{ablation}/{target.name}"
    return f"{controller}/{ablation}/{estimators}/{target.name}"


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
    jobs = cfg.jobs(targets)
    jsonl = out / "episodes.jsonl"
    done = read_episode_records(jsonl)
    todo = [j for j in jobs if _key(*j) not in done]
    bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc="bench reach", unit="episode",
               file=sys.stderr, disable=not progress)
    with jsonl.open("a") as f:
        if cfg.workers == 1:
            for c, a, e, t in todo:
                rec = _job(c, a, e, t, cfg.seconds, cfg.robot, cfg.models)
                done[rec["key"]] = rec
                f.write(json.dumps(rec) + "\n")
                f.flush()
                bar.update()
        else:
            with ProcessPoolExecutor(max_workers=cfg.workers) as pool:
                futures = [pool.submit(_job, c, a, e, t, cfg.seconds, cfg.robot, cfg.models) for c, a, e, t in todo]
                for fut in as_completed(futures):
                    rec = fut.result()
                    done[rec["key"]] = rec
                    f.write(json.dumps(rec) + "\n")
                    f.flush()
                    bar.update()
    bar.close()
    return write_outputs(cfg, out, [done[_key(*j)] for j in jobs], len(targets), selection, command)


def _metrics(rec: dict[str, Any]) -> EpisodeMetrics | None:
    m = rec.get("metrics")
    if m is None:
        return None
    return EpisodeMetrics(*m["hold"], *m["final"], fell=m["fell"], meta={"key": rec["key"]})


def _group_name(cfg: ReachBenchConfig, controller: str, ablation: str, estimators: str) -> str:
    a = ablation.replace("_", " ")
    return f"{controller} ({a})" if cfg.robot is None and estimators == "sim" else f"{controller} {estimators} ({a})"


def write_outputs(cfg: ReachBenchConfig, out: Path, records: list[dict[str, Any]], n_targets: int,
                  selection: dict[str, Any], command: str) -> dict[str, Any]:
    results: dict[str, dict[str, Any]] = {}
    errors: dict[str, list[str]] = {}
    for c, a, e in cfg.groups():
        name = _group_name(cfg, c, a, e)
        recs = [r for r in records if r["controller"] == c and r["ablation"] == a and r.get("estimators", "sim") == e]
        eps = [m for m in (_metrics(r) for r in recs) if m is not None]
        results[name] = aggregate(eps, n_expected=n_targets)
        results[name]["not_finite"] = sum(1 for r in recs if r.get("finite") is False)
        results[name]["replans"] = sum(len(r.get("replans_s", [])) for r in recs)
        results[name]["failed_replans"] = sum(len(r.get("failed_replans", [])) for r in recs)
        errors[name] = [f"{r['target']}: {r['error']}" for r in recs if "error" in r]
        for h in cfg.table_heights:
            eh = [m for m, r in ((_metrics(r), r) for r in recs) if m is not None and r["table_height"] == h]
            results[name].setdefault("by_height", {})[f"{h:.2f}"] = aggregate(eh)
    where = ("the nominal simulation" if cfg.robot is None else
             f"the digital twin `{cfg.robot}` (hidden deviations; estimators from `{cfg.models}`)")
    lines = ["# Reach benchmark", "", f"Command: `{command}`", "",
             f"{n_targets} targets ({', '.join(f'{h:.2f}' for h in cfg.table_heights)} m tables) on {where}; "
             "errors are final-second means of the true palm pose against the goal, fallen episodes "
             "excluded from the error statistics and counted in the fall rate.", ""]
    checks: list[dict[str, Any]] = []
    if cfg.robot is None:
        # the learned tracker π_t is the paper's HERO: its row stands next to the paper's
        pair = {_group_name(cfg, "policy", "full", cfg.estimators[0]): "HERO"} if "policy" in cfg.controllers else {}
        lines += [reach_table_markdown(results, PAPER_TABLE2_SIM, pair=pair), ""]
    else:
        twin_lines, checks = _twin_tables(cfg, results)
        lines += twin_lines
    lines += ["| method | replans | refused replans (plan kept) | episodes with NaN |", "|---|---|---|---|"]
    lines += [f"| {name} | {r['replans']} | {r['failed_replans']} | {r['not_finite']} |" for name, r in results.items()]
    lines.append("")
    for name, errs in errors.items():
        if errs:
            lines += [f"**{name}: {len(errs)} episodes refused before motion**", ""] + [f"- {e}" for e in errs[:20]] + [""]
    (out / "report.md").write_text("\n".join(lines))
    write_json(out / "results.json", {"command": command, "config": cfg, "selection": selection, "results": results,
                                      "errors": errors, "targets": checks})
    _plots(cfg, out, records)
    return results


def _twin_tables(cfg: ReachBenchConfig, results: dict[str, dict[str, Any]]) -> tuple[list[str], list[dict[str, Any]]]:
    """Paper Table 4 (estimator sets, full loop) and Table 5 (ablations with the learned estimators) beside
    ours, and issue 5's targets: learned/learned ≤ 2.44 cm and within 10 % of the MOCAP oracle (also checked for
    our ξ + IMU variant)."""
    lines: list[str] = []
    checks: list[dict[str, Any]] = []
    for c in cfg.controllers:
        t4 = {_group_name(cfg, c, "full", e): results[_group_name(cfg, c, "full", e)] for e in cfg.estimators}
        paper4 = {n: PAPER_TABLE4_FORWARD_MODEL[n] for e, n in _PAPER_TABLE4_NAMES.items() if e in cfg.estimators}
        lines += [f"## Forward-model ablation ({c}, full loop): EE estimate / base estimate (paper Table 4)", "",
                  reach_table_markdown(t4, paper4, "paper Tab. 4 (real G1)"), ""]
        for e in cfg.ablated_sets if len(cfg.ablations) > 1 and c == cfg.controllers[0] else ():
            t5 = {_group_name(cfg, c, a, e): results[_group_name(cfg, c, a, e)] for a in cfg.ablations}
            paper5 = {_PAPER_TABLE5_NAMES[a]: PAPER_TABLE5_ABLATION[_PAPER_TABLE5_NAMES[a]]
                      for a in cfg.ablations if a in _PAPER_TABLE5_NAMES}
            lines += [f"## Closed-loop feedback ablation ({c}, {e}) (paper Table 5)", "",
                      reach_table_markdown(t5, paper5, "paper Tab. 5 (real G1)"), ""]
        oracle = results.get(_group_name(cfg, c, "full", "mocap/mocap"))
        mean = lambda r: (r or {}).get("translation_cm", {}).get("mean")  # noqa: E731
        # the paper's η / ξ, then ours with the ξ variants (not in the paper's Table 4)
        for e, label in (("learned/learned", "learned/learned"), ("learned/learned_legs", "learned/ξ both legs (ours)"),
                         ("learned/learned_imu", "learned/ξ+IMU (ours)"),
                         ("learned/learned_legs_imu", "learned/ξ both legs + IMU (ours)")):
            learned = results.get(_group_name(cfg, c, "full", e))
            if mean(learned) is None:
                continue
            checks.append({"controller": c, "target": f"{label} ≤ {TWIN_REACH_MAX_CM} cm",
                           "ours": mean(learned), "met": mean(learned) <= TWIN_REACH_MAX_CM})
            if mean(oracle) is not None:
                limit = (1 + TWIN_REACH_ORACLE_MARGIN) * mean(oracle)
                checks.append({"controller": c, "target": f"{label} within {TWIN_REACH_ORACLE_MARGIN:.0%} of the "
                               f"MOCAP oracle ({mean(oracle):.2f} cm → ≤ {limit:.2f} cm)",
                               "ours": mean(learned), "met": mean(learned) <= limit})
    if checks:
        lines += ["| controller | target | ours (cm) | met |", "|---|---|---|---|"]
        lines += [f"| {k['controller']} | {k['target']} | {k['ours']:.2f} | {'yes' if k['met'] else '**no**'} |"
                  for k in checks]
        lines.append("")
    return lines, checks


def _plots(cfg: ReachBenchConfig, out: Path, records: list[dict[str, Any]]) -> None:
    ok = [r for r in records if "metrics" in r and not r["metrics"]["fell"]]

    def by(c: str, a: str, e: str) -> list[dict[str, Any]]:
        return [r for r in ok if r["controller"] == c and r["ablation"] == a and r.get("estimators", "sim") == e]

    main = "wbc" if "wbc" in cfg.controllers else cfg.controllers[0]
    if cfg.robot is None:
        e0 = cfg.estimators[0]
        first = {c: by(c, "full", e0) for c in cfg.controllers if "full" in cfg.ablations}
        abl = {a: by(main, a, e0) for a in cfg.ablations}
        sets = (("controllers", first), ("ablations", abl))
    else:
        est = {e: by(main, "full", e) for e in cfg.estimators} if "full" in cfg.ablations else {}
        abl = {a: by(main, a, "learned/learned") for a in cfg.ablations}
        sets = (("estimators", est), ("ablations", abl))
    for name, groups in sets:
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
