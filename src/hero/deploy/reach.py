"""A reach over DDS: the HERO loop on a :class:`RealG1`, inside the bring-up, judged afterwards from the simulator
server's truth log.

The robot side sees what a robot sees: the heading frame of the start comes from leg kinematics
(:func:`~hero.estimation.odometry.standing_pelvis_estimate`), the odometry and the palm estimate are the robot's own
(``leg_fk`` or the learned ones; ``ground_truth`` and ``mocap`` have no meaning on a robot and are refused). The
judge (:func:`judge_reach`) reads the server's truth log — the simulator's true palm poses — and builds the same
:class:`~hero.tasks.reach.ReachLog` an in-process episode gives, so the same summary, plots and benchmark
metrics apply.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hero.errors import InvalidInputError
from hero.robot.g1 import UPPER_BODY_SLICE

ROBOT_ODOMETRIES = ("leg_fk", "learned", "learned_paper", "learned_imu", "learned_legs")
ROBOT_EE_ESTIMATORS = ("analytical", "learned")


@dataclass
class RobotReachRecord:
    """What the robot side recorded at each control step of the reach (its own view, no truth)."""

    lockstep: bool = False
    seq: list[int] = field(default_factory=list)  # number of the step's command (the lock-step number)
    tick: list[int] = field(default_factory=list)  # LowState tick (ms) the step read
    goal_error_estimated: list[float] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    q_ref: list[np.ndarray] = field(default_factory=list)
    tau_ff: list[np.ndarray] = field(default_factory=list)
    max_velocity_ratio: float = 0.0
    reach_end_tick: int = 0
    start_tick: int = 0
    T_heading_goal: np.ndarray | None = None
    ik_translation_residual: float = 0.0
    ik_rotation_residual: float = 0.0
    replan_ticks: list[int] = field(default_factory=list)
    failed_replans: list[str] = field(default_factory=list)
    goal_adjust_ticks: list[int] = field(default_factory=list)
    grasp_trigger_tick: int | None = None


def check_robot_estimators(ee: str, odometry: str) -> None:
    if odometry not in ROBOT_ODOMETRIES:
        raise InvalidInputError(
            f"a robot over DDS has no {odometry!r} odometry (it needs the simulator's state or a "
            f"MOCAP room); choose one of {ROBOT_ODOMETRIES}"
        )
    if ee not in ROBOT_EE_ESTIMATORS:
        raise InvalidInputError(f"a robot over DDS has no {ee!r} palm estimate; choose one of {ROBOT_EE_ESTIMATORS}")


def reach_task(cfg, progress: Callable[[float], None] | None = None) -> Callable:
    """The task the bring-up runs: ``task(robot) -> RobotReachRecord`` for a ReachConfig ``cfg``."""
    check_robot_estimators(cfg.ee, cfg.odometry)

    def task(robot) -> RobotReachRecord:
        from hero.estimation.odometry import standing_pelvis_estimate
        from hero.kinematics.fk import Kinematics
        from hero.sim.scene import TableConfig
        from hero.tasks.reach import make_hero_loop, robot_goal

        kin = Kinematics()
        T0 = standing_pelvis_estimate(kin, robot.read())
        tables = () if cfg.table_height is None else (TableConfig(height=cfg.table_height, edge_x=cfg.table_edge_x),)
        loop = make_hero_loop(robot, cfg.controller, tables, cfg.loop, cfg.odometry, kin, ee=cfg.ee, models=cfg.models)
        T_goal = robot_goal(cfg, T0)  # the heading frame of the start plays the world's part
        sol = loop.start(T_goal, cfg.hand)
        rec = RobotReachRecord(
            lockstep=robot.cfg.lockstep,
            T_heading_goal=T_goal,
            ik_translation_residual=sol.translation_residual,
            ik_rotation_residual=sol.rotation_residual,
        )
        state = robot.latest_state()
        rec.start_tick = state.tick
        rec.reach_end_tick = state.tick + round(1000 * loop.trajectory.duration)
        vel_limit = robot.limits.velocity
        n = round(cfg.seconds / robot.control_dt)
        for i in range(n):
            st = loop.step()
            s = robot.latest_state()
            rec.seq.append(robot.last_seq)
            rec.tick.append(s.tick)
            rec.goal_error_estimated.append(st.goal_error_est)
            rec.q.append(st.obs.q.copy())
            rec.q_ref.append(st.ref.q_body.copy())
            rec.tau_ff.append(st.command.tau_ff.copy())
            rec.max_velocity_ratio = max(rec.max_velocity_ratio, float(np.max(np.abs(s.dq) / vel_limit)))
            if progress is not None:
                progress((i + 1) / n)
        ev = loop.events
        to_tick = lambda t: round(1000 * t)  # noqa: E731 - obs.time is tick / 1000
        rec.replan_ticks = [to_tick(t) for t in ev.replans]
        rec.failed_replans = [f"t={t:.2f} s: {why}" for t, why in ev.failed_replans]
        rec.goal_adjust_ticks = [to_tick(t) for t, _ in ev.goal_adjustments]
        rec.grasp_trigger_tick = None if ev.grasp_trigger is None else to_tick(ev.grasp_trigger)
        return rec

    return task


def read_truth_log(path: str | Path) -> list[dict]:
    p = Path(path)
    if not p.is_file():
        raise InvalidInputError(f"truth log not found: {p} (start `hero sim-server` with --truth-log)")
    lines = []
    with p.open() as f:
        for raw in f:
            raw = raw.strip()
            if raw:
                try:
                    lines.append(json.loads(raw))
                except json.JSONDecodeError:
                    break  # a line still being written
    return [x for x in lines if "event" not in x]


def _pose(v: list[float]) -> np.ndarray:
    from hero.geometry import make_pose, matrix_from_quat

    return make_pose(matrix_from_quat(np.asarray(v[3:7])), np.asarray(v[:3]))


def judge_reach(cfg, rec: RobotReachRecord, truth_path: str | Path):
    """The reach judged against the simulator's truth: a ReachLog as ``ReachEpisode.run`` returns it.

    Lock-step: each robot step is matched to the truth line of its command's number; free-running: to the first
    truth line at or after the tick it read plus one control period."""
    from hero.geometry import pose_error
    from hero.tasks.reach import ReachLog

    truth = read_truth_log(truth_path)
    by_seq = {x["seq"]: x for x in truth if x.get("seq")}
    lockstep = rec.lockstep
    rows = []
    ticks = np.array([x["tick"] for x in truth]) if truth else np.zeros(0)
    for seq, tick in zip(rec.seq, rec.tick, strict=True):
        if lockstep:
            row = by_seq.get(seq)
        else:
            k = int(np.searchsorted(ticks, tick + 20))
            row = truth[k] if k < len(truth) else None
        if row is None:
            raise InvalidInputError(
                f"the truth log {truth_path} has no line for step seq={seq} tick={tick}; was it "
                "written by the server this reach ran against?"
            )
        rows.append(row)
    T_goal = rec.T_heading_goal
    if cfg.frame == "pelvis":  # as ReachEpisode: the goal rides on the true pelvis pose of the start
        from hero.tasks.reach import goal_in_world

        before = [x for x in truth if x["tick"] <= rec.start_tick] or truth[:1]
        T_goal = goal_in_world(cfg, _pose(before[-1]["pelvis"]))
    te, re, palm, pelvis, fell = [], [], [], [], []
    fell_latched = False
    for row in rows:
        T_palm = _pose(row[f"palm_{cfg.hand.value}"])
        t_err, r_err = pose_error(T_palm, T_goal)
        te.append(t_err)
        re.append(r_err)
        palm.append(T_palm[:3, 3])
        pelvis.append(np.asarray(row["pelvis"][:3]))
        fell_latched = fell_latched or bool(row["fell"])
        fell.append(fell_latched)
    q = np.array(rec.q)
    q_ref = np.array(rec.q_ref)
    t = np.array([r["t"] for r in rows])
    t0 = rec.start_tick / 1000.0
    return ReachLog(
        time=t - t0,
        translation_error=np.array(te),
        rotation_error=np.array(re),
        joint_error=np.mean(np.abs(q_ref[:, UPPER_BODY_SLICE] - q[:, UPPER_BODY_SLICE]), axis=1),
        palm_world=np.array(palm),
        pelvis_world=np.array(pelvis),
        goal_error_estimated=np.array(rec.goal_error_estimated),
        q=q,
        q_ref=q_ref,
        tau_ff=np.array(rec.tau_ff),
        fell=np.array(fell),
        reach_end_time=(rec.reach_end_tick - rec.start_tick) / 1000.0,
        replan_times=[(k - rec.start_tick) / 1000.0 for k in rec.replan_ticks],
        failed_replans=rec.failed_replans,
        goal_adjust_times=[(k - rec.start_tick) / 1000.0 for k in rec.goal_adjust_ticks],
        grasp_trigger_time=None if rec.grasp_trigger_tick is None else (rec.grasp_trigger_tick - rec.start_tick) / 1000,
        T_world_goal=T_goal,
        ik_translation_residual=rec.ik_translation_residual,
        ik_rotation_residual=rec.ik_rotation_residual,
        max_velocity_ratio=rec.max_velocity_ratio,
    )


def run_reach(
    cfg, robot_cfg, bringup_cfg, progress: Callable[[float], None] | None = None, on_phase=None
) -> RobotReachRecord:
    """Connect, bring up, reach, return, damp; the robot side's record (judge it with :func:`judge_reach`)."""
    from hero.deploy.bringup import BringUp
    from hero.deploy.real_g1 import RealG1

    check_robot_estimators(cfg.ee, cfg.odometry)
    with RealG1(robot_cfg) as robot:
        return BringUp(robot, cfg.controller, bringup_cfg, on_phase=on_phase).run(reach_task(cfg, progress))
