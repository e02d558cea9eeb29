"""`hero bench reach`: the authors' reach protocol ``hero_bench_v1`` (paper Tables 2, 3, 5 and the CDF figure).

The 180 targets are drawn and selected as the authors draw and select them (:mod:`hero.bench.targets`), kept when our
reach IK meets its tolerance from the standing pose, pulled towards the target's sampled base, with a collision-free
goal posture. Each row of the report is a (controller, loop ablation, estimator set, table) group scored as the
authors score a run (:mod:`hero.bench.metrics`): its errors and C3 in the closed loop's final second (7 s after the
first reach ends), S7.5 / S5 in the hold window of the same group's run without replanning.

Every (controller, ablation, estimator set, table, target) episode is one job; jobs run on a process pool and each
finished episode is appended to ``episodes.jsonl`` at once, so an interrupted run keeps what it recorded and a rerun
with the same output folder resumes where it stopped.
"""

from __future__ import annotations

import gc
import json
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from hero.bench.metrics import (
    EpisodeLog,
    EpisodeMetrics,
    Window,
    aggregate,
    episode_metrics,
    protocol_failures,
    protocol_metrics,
    protocol_windows,
)
from hero.bench.paper_numbers import (
    NOMINAL_REACH_MAX_CM,
    NOMINAL_REACH_MAX_DEG,
    PAPER_TABLE2_SIM,
    PAPER_TABLE4_FORWARD_MODEL,
    PAPER_TABLE5_ABLATION,
    TWIN_REACH_MAX_CM,
    TWIN_REACH_ORACLE_MARGIN,
)
from hero.bench.plots import plot_cdf, plot_error_vs_time
from hero.bench.protocol import HERO_BENCH_V1, ReachProtocol
from hero.bench.report import reach_table_markdown, read_episode_records, write_json
from hero.bench.targets import ReachTarget, select_reach_benchmark
from hero.control.loop import LoopConfig
from hero.control.registry import TRACKERS
from hero.errors import HeroError, InvalidInputError
from hero.kinematics.ik import BaseTarget
from hero.sim.twin import resolve_seed
from hero.tasks.reach import (
    EE_ESTIMATORS,
    HOLD_SECONDS,
    LEARNED_ODOMETRY_VARIANTS,
    ODOMETRIES,
    ORACLE_ESTIMATORS,
    ReachConfig,
    ReachEpisode,
    ReachLog,
)

ABLATIONS: dict[str, LoopConfig] = {
    "full": LoopConfig(),
    # no replanning at all: the first plan's reference is tracked to the end (holding the goal from the current
    # odometry after the reach is a replan of the EE reference at every step, so it goes too). This is the
    # protocol's open loop: S7.5 / S5 of every row come from it
    "no_replan": LoopConfig(replan=False, hold_goal_after_reach=False),
    "no_goal_adjust": LoopConfig(goal_adjust=False),
    # the paper's loop exactly: ΔE against the plan until the next replan, a replan every k steps whatever the
    # error (ours holds the goal after the reach and skips replans while the settled palm is within δ)
    "paper_loop": LoopConfig(hold_goal_after_reach=False, replan_only_beyond=None),
    # the full loop with the paper's replanning schedule: every k steps, also from a palm settled within δ
    "paper_replan": LoopConfig(replan_only_beyond=None),
}
OPEN_LOOP = "no_replan"
DEFAULT_ABLATIONS = ("full", "no_replan", "no_goal_adjust", "paper_loop", "paper_replan")
CONTROLLERS = TRACKERS
DEFAULT_CONTROLLERS = ("wbc", "pd")
# The table of a run: "visual" — nothing collides with it, in the plant or in the planner's world, the authors'
# scorer (docs/benchmark.md: the palm may pass through the table unpenalised); "solid" — ours, a solid box the plant
# collides with and the planner avoids. Target selection always checks the goal posture against the solid table,
# as the authors' generator does (data_tools/build_reach_bench.py: table contact always rejects).
TABLE_MODES = ("visual", "solid")
DEFAULT_TABLES = ("visual",)
# The loop's (EE estimate, base odometry) per estimator set "EE/odometry" (tasks.reach EE_ESTIMATORS / ODOMETRIES):
# "fk/fk" — analytical FK and analytical leg odometry, what the robot computes itself — is the nominal robot's
# default; "fk/truth" is the paper's simulation protocol for Table 2 ("in simulation, analytical FK and odometry
# are exact"), the simulator's true pelvis, and its rows are labelled privileged. On the twin: paper Table 4's rows
# (fk/fk … mocap/mocap; "learned" is ours, ξ with both legs and the IMU's gravity direction; learned_paper is the
# paper's ξ, learned_imu / learned_legs the halves of ours), and mixed pairs such as learned/mocap that
# split a set's error between its two estimates.
_EE_SHORT = {"fk" if e == "analytical" else e: e for e in EE_ESTIMATORS}
_ODOMETRY_SHORT = {{"leg_fk": "fk", "ground_truth": "truth"}.get(o, o): o for o in ODOMETRIES}
ESTIMATOR_SETS: dict[str, tuple[str, str]] = {
    f"{e}/{o}": (ee, odo) for e, ee in _EE_SHORT.items() for o, odo in _ODOMETRY_SHORT.items()
}
NOMINAL_ESTIMATORS = ("fk/fk",)


def privileged_set(estimators: str) -> bool:
    """Whether a set reads the simulator's truth or the MOCAP oracle (its rows say so)."""
    return any(x in ORACLE_ESTIMATORS for x in ESTIMATOR_SETS[estimators])


_PAPER_TABLE4_NAMES = {
    "fk/fk": "FK / FK",
    "learned/fk": "Ours / FK",
    "fk/learned": "FK / Ours",
    "learned/learned": "Ours / Ours",
    "mocap/mocap": "MoCap / MoCap",
}
TWIN_ESTIMATORS = tuple(_PAPER_TABLE4_NAMES)  # the default sets on the twin: paper Table 4's rows
_PAPER_TABLE5_NAMES = {"full": "HERO (full)", "no_replan": "w/o Replan", "no_goal_adjust": "w/o Goal Adj."}
CURVE_DT = 0.1  # s, resolution of the stored error-vs-time curves
WORKER_TASKS = 60  # episodes per worker process before fresh ones take over (bounds what a long run accumulates)
Group = tuple[str, str, str, str]  # (controller, ablation, estimator set, table mode)


@dataclass(frozen=True)
class ReachBenchConfig:
    controllers: tuple[str, ...] = DEFAULT_CONTROLLERS
    ablations: tuple[str, ...] = DEFAULT_ABLATIONS
    table_heights: tuple[float, ...] = HERO_BENCH_V1.table_heights
    per_height: int = 2 * HERO_BENCH_V1.per_hand  # half per hand
    workers: int = 2
    seed: int = HERO_BENCH_V1.seed
    robot: str | None = None  # None: the nominal simulation; a twin name: the digital twin (Tables 4–5)
    estimators: tuple[str, ...] = NOMINAL_ESTIMATORS  # ESTIMATOR_SETS keys
    models: str | None = None  # `hero train` folder for the learned estimators
    ablate_with: tuple[str, ...] = ()  # on the twin, the sets the ablations run with; () = learned/learned
    tables: tuple[str, ...] = DEFAULT_TABLES  # TABLE_MODES

    def __post_init__(self) -> None:
        bad = [e for e in self.estimators if e not in ESTIMATOR_SETS]
        if bad or not self.estimators:
            raise InvalidInputError(f"estimators must be among {tuple(ESTIMATOR_SETS)}, got {self.estimators}")
        if self.robot is not None:
            resolve_seed(self.robot)
        bad = [e for e in self.ablate_with if e not in self.estimators]
        if bad:
            raise InvalidInputError(f"--ablate-with sets must be among the estimators {self.estimators}, got {bad}")
        needs = [e for e in self.estimators if "learned" in e]
        if needs:
            self._check_models(needs)
        bad = [c for c in self.controllers if c not in TRACKERS]
        if bad or not self.controllers:
            raise InvalidInputError(f"controllers must be among {TRACKERS}, got {self.controllers}")
        bad = [a for a in self.ablations if a not in ABLATIONS]
        if bad or not self.ablations:
            raise InvalidInputError(f"ablations must be among {tuple(ABLATIONS)}, got {self.ablations}")
        bad = [t for t in self.tables if t not in TABLE_MODES]
        if bad or not self.tables or len(set(self.tables)) != len(self.tables):
            raise InvalidInputError(f"tables must be distinct names among {TABLE_MODES}, got {self.tables}")
        if self.per_height < 2 or self.per_height % 2 or self.per_height > HERO_BENCH_V1.candidates_per_height:
            raise InvalidInputError(
                f"targets per height must be an even number in [2, "
                f"{HERO_BENCH_V1.candidates_per_height}], got {self.per_height}"
            )
        if not 1 <= self.workers <= 64:
            raise InvalidInputError(f"workers must lie in [1, 64], got {self.workers}")
        _ = self.protocol  # validates the heights and the seed

    @property
    def protocol(self) -> ReachProtocol:
        """The authors' protocol with this run's heights, seed and targets per height."""
        return replace(
            HERO_BENCH_V1,
            table_heights=tuple(float(h) for h in self.table_heights),
            seed=int(self.seed),
            per_hand=self.per_height // 2,
        )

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
            raise InvalidInputError(
                f"{self.models} lacks {', '.join(missing)}; train them with "
                "`hero train fk` and `hero train odometry` (--imu for the _imu model, "
                "--both-legs for _legs)"
            )

    def groups(self) -> list[Group]:
        """(controller, ablation, estimators, table) of every reported row. The ablations run for the first
        controller only (the others run the full loop); on the twin the full loop runs with every estimator set and
        the ablations with the :attr:`ablated_sets` (default: the first set; on the twin the learned estimators,
        paper Tables 4 and 5)."""
        main = self.controllers[0]
        return [
            (c, a, e, m)
            for m in self.tables
            for c in self.controllers
            for e in self.estimators
            for a in self.ablations
            if a == "full" or (c == main and e in self.ablated_sets)
        ]

    @property
    def ablated_sets(self) -> tuple[str, ...]:
        default = ("learned/learned",) if self.robot is not None else self.estimators[:1]
        return tuple(e for e in (self.ablate_with or default) if e in self.estimators)

    def run_groups(self) -> list[Group]:
        """Every group that runs: the reported ones and, for each, its open-loop run (S7.5 / S5)."""
        out: list[Group] = []
        for c, a, e, m in self.groups():
            for g in ((c, a, e, m), (c, OPEN_LOOP, e, m)):
                if g not in out:
                    out.append(g)
        return out

    def jobs(self, targets: list[ReachTarget]) -> list[tuple[str, str, str, str, ReachTarget]]:
        """(controller, ablation, estimators, table, target) of every episode."""
        return [(c, a, e, m, t) for c, a, e, m in self.run_groups() for t in targets]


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
    """One `hero reach` run: the hold window [reach end, + 3 s) and the final 1 s of the run; failure = the
    simulator's fall."""
    end = float(log.time[-1]) + 1e-9 if log.time.size else 1.0
    ep = EpisodeLog(
        time=log.time,
        translation_error=log.translation_error,
        rotation_error=log.rotation_error,
        joint_error=log.joint_error,
        fell=log.fell,
    )
    hold = Window(log.reach_end_time, max(log.reach_end_time + HOLD_SECONDS, log.reach_end_time + 1e-6))
    return episode_metrics(ep, hold, Window.final(end))


def judge_protocol(log: ReachLog, protocol: ReachProtocol = HERO_BENCH_V1) -> tuple[EpisodeMetrics, dict[str, Any]]:
    """One benchmark episode as the protocol scores it: hold and final windows after the first reach, the arm joint
    error against the first plan, failure by the protocol's rule. Also the first time (s) each fail cause fired."""
    causes = protocol_failures(log.pelvis_world, log.reference_pelvis_world, protocol)
    failed = np.logical_or.reduce(list(causes.values())) if log.time.size else np.zeros(0, bool)
    first = {k: (float(log.time[np.argmax(v)]) if v.any() else None) for k, v in causes.items()}
    ep = EpisodeLog(
        time=log.time,
        translation_error=log.translation_error,
        rotation_error=log.rotation_error,
        joint_error=log.arm_joint_error,
        fell=failed,
    )
    hold, final = protocol_windows(log.reach_end_time, protocol)
    return episode_metrics(ep, hold, final, protocol=protocol), first


def base_target(target: ReachTarget, protocol: ReachProtocol = HERO_BENCH_V1) -> BaseTarget:
    """The IK's base posture of a target: its sampled pelvis drop below the standing height and its lean."""
    return BaseTarget(
        pelvis_height=protocol.standing_root_z - target.base_drop,
        pelvis_pitch=target.pelvis_pitch,
        waist_pitch=target.waist_pitch,
    )


def _job(
    controller: str,
    ablation: str,
    estimators: str,
    table: str,
    target: ReachTarget,
    protocol: ReachProtocol,
    robot: str | None = None,
    models: str | None = None,
) -> dict[str, Any]:
    try:
        return _episode(controller, ablation, estimators, table, target, protocol, robot, models)
    finally:
        # an episode's MuJoCo models sit in reference cycles (plant, judge, loop); free them now, not at the next
        # full collection, or a worker's memory grows by gigabytes over a few hundred episodes
        gc.collect()


def _episode(
    controller: str,
    ablation: str,
    estimators: str,
    table: str,
    target: ReachTarget,
    protocol: ReachProtocol,
    robot: str | None,
    models: str | None,
) -> dict[str, Any]:
    ee, odometry = ESTIMATOR_SETS[estimators]
    cfg = ReachConfig(
        hand=target.hand,
        position=tuple(target.position),
        rpy=(target.roll, target.pitch, target.yaw),
        table_height=target.table_height,
        table_edge_x=target.table_edge_x,
        controller=controller,
        loop=ABLATIONS[ablation],
        seed=target.index,
        ee=ee,
        odometry=odometry,
        models=models,
        robot=robot,
        base=base_target(target, protocol),
        table_collides=table == "solid",
        stop_after_fall=False,
        run_after_reach=protocol.closed_loop_s,
    )
    record: dict[str, Any] = {
        "key": _key(controller, ablation, estimators, table, target),
        "controller": controller,
        "ablation": ablation,
        "estimators": estimators,
        "table": table,
        "target": target.name,
        "hand": target.hand.value,
        "table_height": target.table_height,
    }
    try:
        log = ReachEpisode(cfg).run()
    except HeroError as exc:
        record.update(error=f"{type(exc).__name__}: {exc}")
        return record
    m, first_fail = judge_protocol(log, protocol)
    record.update(summarise_episode(log, m))
    record["fell_simulator"] = record["fell"]  # the simulator's fall (pelvis low or tilted), for diagnosis
    record["fell"] = m.fell  # the protocol's failure before the end of the closed loop's window
    record["first_fail_s"] = first_fail
    record["metrics"] = {
        "hold": [m.hold_translation, m.hold_rotation, m.hold_joint],
        "final": [m.final_translation, m.final_rotation, m.final_joint],
        "fell": m.fell,
        "hold_fell": m.hold_failed,
    }
    stride = max(1, int(round(CURVE_DT / (log.time[1] - log.time[0])))) if log.time.size > 1 else 1
    record["curve_t"] = log.time[::stride].round(3).tolist()
    record["curve_translation_cm"] = (100 * log.translation_error[::stride]).round(3).tolist()
    record["curve_rotation_deg"] = np.rad2deg(log.rotation_error[::stride]).round(2).tolist()
    return record


def _key(controller: str, ablation: str, estimators: str, table: str, target: ReachTarget) -> str:
    return f"{controller}/{ablation}/{estimators}/{table}/{target.name}"


def reach_targets(cfg: ReachBenchConfig, progress: bool = False) -> tuple[list[ReachTarget], dict[str, Any]]:
    """The benchmark's targets: the protocol's candidates in goal-index order, kept when our IK meets its tolerance
    from the standing pose with the target's base posture and the goal posture is collision-free against the solid
    table (the authors' acceptance: collisions, table contacts and limit hits always reject)."""
    from tqdm import tqdm

    from hero.kinematics.fk import Kinematics
    from hero.kinematics.ik import ReachIK
    from hero.planning.collision import CollisionWorld
    from hero.robot.g1 import default_body_pose
    from hero.sim import TableConfig

    protocol = cfg.protocol
    kin = Kinematics()
    ik = ReachIK(kin)
    q0 = default_body_pose()
    T0 = kin.standing_pelvis_pose(q0)
    worlds: dict[float, tuple[CollisionWorld, float]] = {}
    solved: dict[str, dict[str, float]] = {}

    def collides(t: ReachTarget, q_body: np.ndarray, T_heading_pelvis: np.ndarray) -> bool:
        if t.table_height not in worlds:  # one world per height; tables differ only in their edge
            table = TableConfig(
                t.table_height, edge_x=t.table_edge_x, depth=protocol.table_depth, width=protocol.table_width
            )
            worlds[t.table_height] = (CollisionWorld(tables=(table,)), t.table_edge_x)
        world, edge0 = worlds[t.table_height]
        T = T_heading_pelvis.copy()
        T[0, 3] += edge0 - t.table_edge_x  # the robot moved instead of the table: the same relative geometry
        return world.in_collision(q_body, T)

    def accept(t: ReachTarget) -> bool:
        base = base_target(t, protocol)
        sol = ik.solve(
            t.T_heading_palm, t.hand, q0, T0, accept=lambda s: not collides(t, s.q_body, s.T_heading_pelvis), base=base
        )
        ok = sol.success and not collides(t, sol.q_body, sol.T_heading_pelvis)
        solved[t.name] = {
            "ik_residual_cm": 100 * sol.translation_residual,
            "pelvis_height_offset_cm": 100 * (sol.base_height - base.pelvis_height),
            "accepted": ok,
        }
        return ok

    bar = tqdm(desc="targets (IK)", unit="candidate", file=sys.stderr, disable=not progress)
    bench = select_reach_benchmark(protocol, accept, progress=bar.update)
    bar.close()
    chosen = [solved[t.name] for t in bench.targets]
    info = {
        "protocol": protocol.name,
        "seed": protocol.seed,
        "heights": [
            {
                "table_height": h.table_height,
                "candidates_drawn": h.candidates_drawn,
                "accepted": {k.value: v for k, v in h.accepted.items()},
                "selected_goal_indices": {k.value: list(v) for k, v in h.selected_goals.items()},
            }
            for h in bench.heights
        ],
        "candidates_checked": len(solved),
        "candidates_rejected": sum(not s["accepted"] for s in solved.values()),
        "pelvis_height_offset_cm_mean_abs": float(np.mean([abs(s["pelvis_height_offset_cm"]) for s in chosen]))
        if chosen
        else None,
        "reach_prefilter_failed": sum(not t.reach_prefilter_ok for t in bench.targets),
    }
    return list(bench.targets), info


def run_reach_bench(cfg: ReachBenchConfig, out: Path, command: str = "", progress: bool = True) -> dict[str, Any]:
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    targets, selection = reach_targets(cfg, progress=progress)
    if not targets:
        raise InvalidInputError("no candidate target was accepted; nothing to run")
    protocol = cfg.protocol
    jobs = cfg.jobs(targets)
    jsonl = out / "episodes.jsonl"
    done = read_episode_records(jsonl)
    todo = [j for j in jobs if _key(*j) not in done]
    bar = tqdm(
        total=len(jobs),
        initial=len(jobs) - len(todo),
        desc="bench reach",
        unit="episode",
        file=sys.stderr,
        disable=not progress,
    )
    with jsonl.open("a") as f:

        def keep(rec: dict[str, Any]) -> None:
            done[rec["key"]] = rec
            f.write(json.dumps(rec) + "\n")
            f.flush()
            bar.update()

        if cfg.workers == 1:
            for c, a, e, m, t in todo:
                keep(_job(c, a, e, m, t, protocol, cfg.robot, cfg.models))
        else:
            batch = WORKER_TASKS * cfg.workers
            for start in range(0, len(todo), batch):  # fresh worker processes for every batch of episodes
                with ProcessPoolExecutor(max_workers=cfg.workers) as pool:
                    futures = [
                        pool.submit(_job, c, a, e, m, t, protocol, cfg.robot, cfg.models)
                        for c, a, e, m, t in todo[start : start + batch]
                    ]
                    for fut in as_completed(futures):
                        keep(fut.result())
    bar.close()
    return write_outputs(cfg, out, [done[_key(*j)] for j in jobs], targets, selection, command)


def _metrics(rec: dict[str, Any] | None) -> EpisodeMetrics | None:
    m = None if rec is None else rec.get("metrics")
    if m is None:
        return None
    return EpisodeMetrics(
        *m["hold"], *m["final"], fell=m["fell"], hold_fell=m.get("hold_fell"), meta={"key": rec["key"]}
    )


def group_name(cfg: ReachBenchConfig, group: Group) -> str:
    """A row's name: controller, estimator set, ablation; the table when it is not the authors' visual one, and a
    privileged set says so."""
    c, a, e, m = group
    detail = a.replace("_", " ") + ("" if m == "visual" else f", {m} table")
    return f"{c} {e} ({detail})" + (" — privileged" if privileged_set(e) else "")


def protocol_results(
    cfg: ReachBenchConfig, records: list[dict[str, Any]], targets: list[ReachTarget]
) -> dict[str, dict[str, Any]]:
    """Every reported row's aggregate: per target, the closed loop of the row's own run and the hold window of the
    same controller, estimators and table without replanning."""
    by_key = {r["key"]: r for r in records}
    results: dict[str, dict[str, Any]] = {}
    for g in cfg.groups():
        c, a, e, m = g
        scores, per_height = [], {}
        for t in targets:
            closed = _metrics(by_key.get(_key(c, a, e, m, t)))
            open_ = _metrics(by_key.get(_key(c, OPEN_LOOP, e, m, t)))
            if closed is None and open_ is None:
                continue  # refused before motion: counts as missing
            s = protocol_metrics(open_, closed, meta={"target": t.name})
            scores.append(s)
            per_height.setdefault(f"{t.table_height:.2f}", []).append(s)
        recs = [by_key[k] for k in (_key(c, a, e, m, t) for t in targets) if k in by_key]
        res = aggregate(scores, n_expected=len(targets))
        res["by_height"] = {
            h: aggregate(v, n_expected=sum(1 for t in targets if f"{t.table_height:.2f}" == h))
            for h, v in per_height.items()
        }
        res["not_finite"] = sum(1 for r in recs if r.get("finite") is False)
        res["replans"] = sum(len(r.get("replans_s", [])) for r in recs)
        res["failed_replans"] = sum(len(r.get("failed_replans", [])) for r in recs)
        res["errors"] = [f"{r['target']}: {r['error']}" for r in recs if "error" in r]
        res["group"] = {"controller": c, "ablation": a, "estimators": e, "table": m, "privileged": privileged_set(e)}
        results[group_name(cfg, g)] = res
    return results


def _target_checks(cfg: ReachBenchConfig, results: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """The nominal robot's target for every full-loop row: mean error ≤ 1.0 cm and ≤ 5°."""
    checks = []
    for name, r in results.items():
        if r["group"]["ablation"] != "full":
            continue
        t, rot = r["translation_cm"]["mean"], r["rotation_deg"]["mean"]
        met = bool(
            np.isfinite(t)
            and np.isfinite(rot)
            and t <= NOMINAL_REACH_MAX_CM
            and rot <= NOMINAL_REACH_MAX_DEG
            and r["n_missing"] == 0
        )
        checks.append(
            {
                "row": name,
                "target": f"≤ {NOMINAL_REACH_MAX_CM} cm and ≤ {NOMINAL_REACH_MAX_DEG:g}°",
                "translation_cm": t,
                "rotation_deg": rot,
                "met": met,
            }
        )
    return checks


def _height_table(results: dict[str, dict[str, Any]], heights: tuple[float, ...]) -> list[str]:
    cells = (f"h{round(h * 100):03d}: trans. (cm) / orient. (deg) / C3" for h in heights)
    head = "| method | " + " | ".join(cells) + " |"
    lines = [head, "|" + "---|" * (len(heights) + 1)]
    for name, r in results.items():
        cells = []
        for h in heights:
            b = r.get("by_height", {}).get(f"{h:.2f}")
            if not b or not b["n"]:
                cells.append("–")
                continue
            c3 = b["C3"]
            cells.append(f"{b['translation_cm']['mean']:.2f} / {b['rotation_deg']['mean']:.2f} / {c3['k']}/{c3['n']}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def write_outputs(
    cfg: ReachBenchConfig,
    out: Path,
    records: list[dict[str, Any]],
    targets: list[ReachTarget],
    selection: dict[str, Any],
    command: str,
) -> dict[str, Any]:
    protocol = cfg.protocol
    results = protocol_results(cfg, records, targets)
    n_targets = len(targets)
    where = (
        "the nominal simulation"
        if cfg.robot is None
        else f"the digital twin `{cfg.robot}` (hidden deviations; estimators from `{cfg.models}`)"
    )
    lo, hi = protocol.final_window
    lines = [
        "# Reach benchmark",
        "",
        f"Command: `{command}`",
        "",
        f"The authors' protocol `{protocol.name}` (seed {protocol.seed}): {n_targets} of {protocol.n_targets} targets "
        f"({', '.join(f'{h:.2f}' for h in protocol.table_heights)} m tables) on {where}. Errors: the true active palm "
        f"against the goal, the closed loop's mean over [{lo:g} s, {hi:g} s) after the first reach ends, over every "
        "target (fail-free ones in their own column); S7.5 / S5: the hold window "
        f"[0, {protocol.hold_s:g} s) of the same row's run without replanning; C3: the closed loop's window. A failure "
        f"is the pelvis below {protocol.fall_pelvis_z:.2f} m while the reference is above "
        f"{protocol.fall_reference_pelvis_z:.2f} m, or the pelvis more than {protocol.anchor_xy:g} m (xy) from the "
        "reference. Rows marked privileged read the simulator's truth or the MOCAP oracle.",
        "",
    ]
    checks: list[dict[str, Any]] = []
    if cfg.robot is None:
        # the learned tracker π_t is the paper's HERO: its row stands next to the paper's
        pair = (
            {group_name(cfg, ("policy", "full", cfg.estimators[0], cfg.tables[0])): "HERO"}
            if "policy" in cfg.controllers
            else {}
        )
        lines += [reach_table_markdown(results, PAPER_TABLE2_SIM, pair=pair), ""]
        checks = _target_checks(cfg, results)
        lines += ["| row | target | trans. (cm) | orient. (deg) | met |", "|---|---|---|---|---|"]
        lines += [
            f"| {k['row']} | {k['target']} | {k['translation_cm']:.2f} | {k['rotation_deg']:.2f} | "
            f"{'yes' if k['met'] else '**no**'} |"
            for k in checks
        ]
        lines.append("")
    else:
        twin_lines, checks = _twin_tables(cfg, results)
        lines += twin_lines
    lines += ["Per table height (closed loop):", ""] + _height_table(results, protocol.table_heights) + [""]
    lines += ["| method | replans | refused replans (plan kept) | episodes with NaN |", "|---|---|---|---|"]
    lines += [f"| {name} | {r['replans']} | {r['failed_replans']} | {r['not_finite']} |" for name, r in results.items()]
    lines.append("")
    sel = selection
    lines += [
        f"Targets: {sel['candidates_checked']} candidates checked by the IK, "
        f"{sel['candidates_rejected']} rejected; "
        + "; ".join(
            f"{h['table_height']:.2f} m: goal indices up to {h['candidates_drawn'] - 1}, accepted "
            f"{h['accepted']['right']} right / {h['accepted']['left']} left"
            for h in sel["heights"]
        )
        + (
            f"; the IK's pelvis within {sel['pelvis_height_offset_cm_mean_abs']:.2f} cm (mean) of the sampled height"
            if sel.get("pelvis_height_offset_cm_mean_abs") is not None
            else ""
        )
        + ".",
        "",
    ]
    for name, r in results.items():
        if r["errors"]:
            lines += [f"**{name}: {len(r['errors'])} episodes refused before motion**", ""]
            lines += [f"- {e}" for e in r["errors"][:20]] + [""]
    (out / "report.md").write_text("\n".join(lines))
    write_json(
        out / "results.json",
        {
            "command": command,
            "config": cfg,
            "protocol": protocol,
            "selection": selection,
            "results": results,
            "targets": checks,
        },
    )
    write_json(out / "targets.json", targets)  # every selected target: pose, table, base, the authors' file stem
    _plots(cfg, out, records)
    return results


def _twin_tables(cfg: ReachBenchConfig, results: dict[str, dict[str, Any]]) -> tuple[list[str], list[dict[str, Any]]]:
    """Paper Table 4 (estimator sets, full loop) and Table 5 (ablations with the learned estimators) beside
    ours, and the twin's targets: learned/learned ≤ 2.44 cm and within 10 % of the MOCAP oracle (also checked for
    our ξ variants)."""
    lines: list[str] = []
    checks: list[dict[str, Any]] = []
    for m in cfg.tables:
        for c in cfg.controllers:
            name = lambda a, e: group_name(cfg, (c, a, e, m))  # noqa: E731
            t4 = {name("full", e): results[name("full", e)] for e in cfg.estimators}
            paper4 = {n: PAPER_TABLE4_FORWARD_MODEL[n] for e, n in _PAPER_TABLE4_NAMES.items() if e in cfg.estimators}
            lines += [
                f"## Forward-model ablation ({c}, full loop, {m} table): EE estimate / base estimate (paper Table 4)",
                "",
                reach_table_markdown(t4, paper4, "paper Tab. 4 (real G1)"),
                "",
            ]
            for e in cfg.ablated_sets if len(cfg.ablations) > 1 and c == cfg.controllers[0] else ():
                t5 = {name(a, e): results[name(a, e)] for a in cfg.ablations}
                paper5 = {
                    _PAPER_TABLE5_NAMES[a]: PAPER_TABLE5_ABLATION[_PAPER_TABLE5_NAMES[a]]
                    for a in cfg.ablations
                    if a in _PAPER_TABLE5_NAMES
                }
                lines += [
                    f"## Closed-loop feedback ablation ({c}, {e}, {m} table) (paper Table 5)",
                    "",
                    reach_table_markdown(t5, paper5, "paper Tab. 5 (real G1)"),
                    "",
                ]
            oracle = results.get(name("full", "mocap/mocap"))
            mean = lambda r: (r or {}).get("translation_cm", {}).get("mean")  # noqa: E731
            # the paper's η / ξ, then ours with the ξ variants (not in the paper's Table 4)
            for e, label in (
                ("learned/learned", "learned/ξ both legs + IMU (ours)"),
                ("learned/learned_paper", "learned/the paper's ξ"),
                ("learned/learned_legs", "learned/ξ both legs (ours)"),
                ("learned/learned_imu", "learned/ξ+IMU (ours)"),
            ):
                learned = results.get(name("full", e))
                if mean(learned) is None:
                    continue
                checks.append(
                    {
                        "controller": c,
                        "table": m,
                        "target": f"{label} ≤ {TWIN_REACH_MAX_CM} cm",
                        "ours": mean(learned),
                        "met": mean(learned) <= TWIN_REACH_MAX_CM,
                    }
                )
                if mean(oracle) is not None:
                    limit = (1 + TWIN_REACH_ORACLE_MARGIN) * mean(oracle)
                    checks.append(
                        {
                            "controller": c,
                            "table": m,
                            "target": f"{label} within {TWIN_REACH_ORACLE_MARGIN:.0%} of the MOCAP oracle "
                            f"({mean(oracle):.2f} cm → ≤ {limit:.2f} cm)",
                            "ours": mean(learned),
                            "met": mean(learned) <= limit,
                        }
                    )
    if checks:
        lines += ["| controller | table | target | ours (cm) | met |", "|---|---|---|---|---|"]
        lines += [
            f"| {k['controller']} | {k['table']} | {k['target']} | {k['ours']:.2f} | "
            f"{'yes' if k['met'] else '**no**'} |"
            for k in checks
        ]
        lines.append("")
    return lines, checks


def _plots(cfg: ReachBenchConfig, out: Path, records: list[dict[str, Any]]) -> None:
    ok = [r for r in records if "metrics" in r]

    def by(c: str, a: str, e: str, m: str) -> list[dict[str, Any]]:
        return [r for r in ok if (r["controller"], r["ablation"], r.get("estimators"), r.get("table")) == (c, a, e, m)]

    main = cfg.controllers[0]
    m0, e0 = cfg.tables[0], cfg.estimators[0]
    name = lambda c, a, e, m: group_name(cfg, (c, a, e, m))  # noqa: E731
    sets: dict[str, dict[str, list[dict[str, Any]]]] = {}
    if "full" in cfg.ablations:
        sets["controllers"] = {name(c, "full", e0, m0): by(c, "full", e0, m0) for c in cfg.controllers}
        sets["estimators"] = {name(main, "full", e, m0): by(main, "full", e, m0) for e in cfg.estimators}
        sets["tables"] = {name(main, "full", e0, m): by(main, "full", e0, m) for m in cfg.tables}
    abl_set = cfg.ablated_sets[0] if cfg.ablated_sets else e0
    sets["ablations"] = {name(main, a, abl_set, m0): by(main, a, abl_set, m0) for a in cfg.ablations}
    for label, groups in sets.items():
        groups = {k: v for k, v in groups.items() if v}
        if not groups or (label in ("estimators", "tables") and len(groups) < 2):
            continue
        plot_cdf(
            {k: np.array([100 * r["metrics"]["final"][0] for r in v]) for k, v in groups.items()},
            "translation error (cm), closed loop",
            out / f"cdf_translation_{label}.png",
        )
        plot_cdf(
            {k: np.array([np.rad2deg(r["metrics"]["final"][1]) for r in v]) for k, v in groups.items()},
            "rotation error (deg), closed loop",
            out / f"cdf_rotation_{label}.png",
        )
        n = min(len(r["curve_t"]) for v in groups.values() for r in v)
        t = np.array(groups[next(iter(groups))][0]["curve_t"][:n])
        plot_error_vs_time(
            t,
            {k: np.array([r["curve_translation_cm"][:n] for r in v]) for k, v in groups.items()},
            out / f"error_vs_time_{label}.png",
        )
