"""One reach episode in simulation: the HERO loop drives the plant toward a palm goal fixed in the world.

The robot side — estimators, IK, planner, tracker, loop — sees only the encoders and the IMU; by default its
palm estimate is analytical FK and its base odometry analytical leg odometry with the IMU's tilt, anchored from the
encoders at the start. The judge (``tasks.judging``) places the goal in the true heading frame and measures the
true palm against it.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from hero.control.loop import HeroLoop, LoopConfig
from hero.control.registry import make_tracker
from hero.errors import InvalidInputError
from hero.estimation import AnalyticalEndEffector, BaseOdometry, EndEffectorEstimator, LegOdometry
from hero.estimation.learned import load_learned_end_effector, load_learned_odometry
from hero.estimation.odometry import standing_pelvis_estimate
from hero.estimation.oracle import ORACLES, oracle_end_effector, oracle_odometry
from hero.geometry import make_pose
from hero.kinematics.fk import Kinematics
from hero.kinematics.ik import BaseTarget, IkConfig, ReachIK, target_rotation
from hero.planning.collision import CollisionConfig, CollisionWorld
from hero.planning.planner import PlannerConfig, ReferencePlanner
from hero.robot.g1 import ARM_SLICE, UPPER_BODY_SLICE, Hand
from hero.sim import Plant, PlantConfig, PushConfig, SceneConfig, TableConfig
from hero.sim.imu import ImuConfig
from hero.sim.twin import DigitalTwin, resolve_seed
from hero.tasks.judging import ReachJudge

FRAMES = ("heading", "pelvis", "world")
# Where the loop's palm estimate f_EE comes from: analytical FK, learned η (a `hero train` folder), or the
# MOCAP oracle (paper Table 4).
EE_ESTIMATORS = ("analytical", "learned", "mocap")
# Where its base odometry comes from: analytical leg odometry; learned ξ — by default ours, with both legs' encoders
# and the IMU's gravity direction, the most accurate on the twins (docs/twin.md); the paper's ξ (one leg, no IMU)
# and the two halves of ours for the ablation rows —; or an oracle: the MOCAP system or the simulator's true pelvis.
ODOMETRIES = ("leg_fk", "learned", "learned_paper", "learned_imu", "learned_legs", "mocap", "ground_truth")
ORACLE_ESTIMATORS = ORACLES  # privileged: every result that uses one says so
# the learned odometries and the ξ variant each loads (estimation.learned.load_learned_odometry keywords)
LEARNED_ODOMETRY_VARIANTS: dict[str, dict[str, bool]] = {
    "learned": {"both_legs": True, "imu": True},
    "learned_paper": {},
    "learned_imu": {"imu": True},
    "learned_legs": {"both_legs": True},
}
HOLD_SECONDS = 3.0  # s, the hold after the reach (the authors' data_tools/reach_specs.py bench_hold_s)
DDS_ROBOT = "dds"  # ReachConfig.robot: a G1 over DDS; hero.deploy.reach runs that episode, not ReachEpisode
HORIZON_PADDING_SECONDS = 6.0  # s, horizon max(14 s, clip + 6 s) (the authors' scripts/hero_bench.py)


@dataclass(frozen=True)
class ReachConfig:
    """One reach: a palm goal for one hand, a table, a controller, a duration."""

    hand: Hand = Hand.RIGHT
    position: tuple[float, float, float] = (0.40, -0.20, 0.85)
    rpy: tuple[float, float, float] = (
        0.0,
        0.0,
        0.0,
    )  # roll, pitch, yaw (rad), the authors' convention (data_tools/reach_specs.py)
    frame: str = "heading"
    table_height: float | None = 0.74
    table_edge_x: float = 0.30
    controller: str = "wbc"
    seconds: float = 14.0
    pad_horizon: bool = (
        False  # benchmark horizon: max(seconds, reach + hold + 6 s) (the authors' sim2sim/bench/replan.py)
    )
    loop: LoopConfig = field(default_factory=LoopConfig)
    odometry: str = "leg_fk"  # one of ODOMETRIES
    ee: str = "analytical"  # one of EE_ESTIMATORS
    models: str | None = None  # the `hero train` folder the learned estimators load
    robot: str | None = None  # None: the nominal simulation; a twin name ('twin-a', …, sim.twin): the digital twin
    control_delay_steps: int = 0
    sensor_noise: bool = False
    push: PushConfig | None = None
    seed: int = 0
    model_file: str | None = None
    base: BaseTarget | None = None  # the base posture the IK is pulled towards; None: the IK chooses it
    table_collides: bool = True  # False: a visual table (plant and planner), the authors' reach scorer
    stop_after_fall: bool = True  # False: run the whole horizon after a fall (the authors' scorer never resets)
    # s after the end of the first reach the episode ends (overrides ``seconds`` / ``pad_horizon``); None: not used
    run_after_reach: float | None = None
    # hooks on the plant's MjSpec (SceneConfig.builders), e.g. a sim.randomization.Randomization
    scene_builders: tuple[Callable, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.hand, Hand):
            raise InvalidInputError(f"hand must be 'left' or 'right', got {self.hand!r}")
        for name, v in (("position", self.position), ("rpy", self.rpy)):
            arr = np.asarray(v, dtype=float)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise InvalidInputError(f"{name} must be three finite numbers, got {v!r}")
        if np.any(np.abs(self.rpy) > np.pi):
            raise InvalidInputError(f"roll, pitch, yaw must lie in [−π, π] rad, got {self.rpy}")
        if np.linalg.norm(self.position) > 3.0:
            raise InvalidInputError(f"target lies {np.linalg.norm(self.position):.2f} m away; the valid range is ≤ 3 m")
        if self.frame not in FRAMES:
            raise InvalidInputError(f"frame must be one of {FRAMES}, got {self.frame!r}")
        if not (np.isfinite(self.seconds) and 1.0 <= self.seconds <= 600.0):
            raise InvalidInputError(f"seconds must lie in [1, 600], got {self.seconds}")
        if self.odometry not in ODOMETRIES:
            raise InvalidInputError(f"odometry must be one of {ODOMETRIES}, got {self.odometry!r}")
        if self.ee not in EE_ESTIMATORS:
            raise InvalidInputError(f"the EE estimator must be one of {EE_ESTIMATORS}, got {self.ee!r}")
        if self.models is None and (self.ee == "learned" or self.odometry.startswith("learned")):
            raise InvalidInputError("learned estimators need a models folder (`hero train` output)")
        if self.robot is not None and self.robot != DDS_ROBOT:
            resolve_seed(self.robot)  # an unknown name is refused here
        if self.table_height is not None:
            TableConfig(height=self.table_height, edge_x=self.table_edge_x)  # validates ranges
        if self.base is not None and not isinstance(self.base, BaseTarget):
            raise InvalidInputError(f"base must be a BaseTarget, got {self.base!r}")
        after = self.run_after_reach
        if after is not None and not (np.isfinite(after) and 0.5 <= after <= 600):
            raise InvalidInputError(f"run_after_reach must lie in [0.5, 600] s, got {self.run_after_reach}")


@dataclass
class ReachLog:
    """Per-step arrays of one episode (50 Hz) plus events; saved as NPZ."""

    time: np.ndarray
    translation_error: np.ndarray  # true world palm vs goal (m)
    rotation_error: np.ndarray  # rad
    joint_error: np.ndarray  # mean |q_ref − q| over the 17 upper-body joints (rad)
    palm_world: np.ndarray  # (T, 3)
    pelvis_world: np.ndarray  # (T, 3)
    goal_error_estimated: np.ndarray  # what the loop believed (m)
    q: np.ndarray  # (T, 29)
    q_ref: np.ndarray  # (T, 29)
    tau_ff: np.ndarray  # (T, 29)
    fell: np.ndarray  # (T,) bool
    reach_end_time: float
    replan_times: list[float]
    failed_replans: list[str]  # "t=…: reason" for each replan the IK or the planner refused (plan kept)
    goal_adjust_times: list[float]
    grasp_trigger_time: float | None
    T_world_goal: np.ndarray
    ik_translation_residual: float
    ik_rotation_residual: float
    max_velocity_ratio: float
    # what the robot measured and believed, for replays (`hero view`): encoder readings, finger angles
    # (left 7, right 7) and the loop's odometry estimate T_heading_pelvis (== world at the start)
    # the authors' protocol's inputs (hero bench reach); a reach over DDS records neither
    arm_joint_error: np.ndarray | None = None  # mean |q_ref0 − q| over the 14 arm joints against the first plan (rad)
    reference_pelvis_world: np.ndarray | None = None  # (T, 3), the first plan's pelvis in the true start heading frame
    q_measured: np.ndarray | None = None  # (T, 29)
    q_hands: np.ndarray | None = None  # (T, 14)
    pelvis_estimated: np.ndarray | None = None  # (T, 4, 4)

    def save_npz(self, path) -> None:
        arrays = {k: np.asarray(v) for k, v in asdict(self).items() if v is not None}
        np.savez_compressed(path, **arrays)


def goal_pose(cfg: ReachConfig) -> np.ndarray:
    """The goal as given: position and roll/pitch/yaw in ``cfg.frame``."""
    return make_pose(target_rotation(cfg.hand, *cfg.rpy), cfg.position)


def robot_goal(cfg: ReachConfig, T_heading_pelvis0: np.ndarray, judge: ReachJudge | None = None) -> np.ndarray:
    """The goal in the robot's heading frame: as given ("heading"), from its own estimate of the start pelvis
    ("pelvis"), or — for a goal in the simulator's world — converted by the simulator's operator (``judge``)."""
    T = goal_pose(cfg)
    if cfg.frame == "pelvis":
        return T_heading_pelvis0 @ T
    if cfg.frame == "world":
        if judge is None:
            raise InvalidInputError("a goal in the simulator's world frame needs the simulator to convert it")
        return judge.heading_goal_of_world_goal(T)
    return T


# --noise: encoder noise and the realistic IMU (sim.imu) on top of whatever robot is simulated
SENSOR_NOISE = dict(joint_pos_noise=0.002, joint_vel_noise=0.02, imu=ImuConfig())


def make_estimators(
    robot, ee: str, odometry: str, kinematics: Kinematics, models: str | None = None, mocap_seed: int = 0
) -> tuple[EndEffectorEstimator, BaseOdometry]:
    """The loop's palm estimate and base odometry by name (EE_ESTIMATORS, ODOMETRIES). Every odometry is anchored
    at the standing estimate from the encoders now; the oracles (``mocap``, ``ground_truth``) need a simulated
    plant (``estimation.oracle``)."""
    if ee == "analytical":
        ee_est: EndEffectorEstimator = AnalyticalEndEffector(kinematics)
    elif ee == "learned":
        ee_est = load_learned_end_effector(_models(models), kinematics)
    elif ee in ORACLE_ESTIMATORS:
        ee_est = oracle_end_effector(ee, robot, mocap_seed)
    else:
        raise InvalidInputError(f"the EE estimator must be one of {EE_ESTIMATORS}, got {ee!r}")
    T0 = standing_pelvis_estimate(kinematics, robot.read())
    if odometry == "leg_fk":
        odo: BaseOdometry = LegOdometry(kinematics, T0)
    elif odometry in LEARNED_ODOMETRY_VARIANTS:
        odo = load_learned_odometry(
            _models(models), kinematics, T_heading_pelvis0=T0, **LEARNED_ODOMETRY_VARIANTS[odometry]
        )
    elif odometry in ORACLE_ESTIMATORS:
        odo = oracle_odometry(odometry, robot, kinematics, T0, mocap_seed)
    else:
        raise InvalidInputError(f"odometry must be one of {ODOMETRIES}, got {odometry!r}")
    return ee_est, odo


def required_checkpoints(ee: str, odometry: str, models: str | os.PathLike) -> list[Path]:
    """The checkpoint files a `hero train` folder must hold for these estimators."""
    from hero.estimation.learned import end_effector_checkpoints, odometry_checkpoint

    need = list(end_effector_checkpoints(models).values()) if ee == "learned" else []
    if odometry in LEARNED_ODOMETRY_VARIANTS:
        need.append(odometry_checkpoint(models, **LEARNED_ODOMETRY_VARIANTS[odometry]))
    return need


def check_models(ee: str, odometry: str, models: str | os.PathLike | None) -> None:
    """Refuse, before anything runs, learned estimators whose checkpoints are not in ``models``."""
    if ee != "learned" and odometry not in LEARNED_ODOMETRY_VARIANTS:
        return
    if models is None:
        raise InvalidInputError("learned estimators need a models folder (`hero train` output): --models DIR")
    missing = sorted(p.name for p in required_checkpoints(ee, odometry, models) if not p.is_file())
    if missing:
        raise InvalidInputError(
            f"{models} lacks {', '.join(missing)}; train them with `hero train fk` and "
            "`hero train odometry` (--both-legs --imu for the default ξ)"
        )


def _models(models: str | None) -> str:
    if models is None:
        raise InvalidInputError("learned estimators need a models folder (`hero train` output)")
    return models


def make_hero_loop(
    robot,
    controller: str,
    tables: tuple[TableConfig, ...],
    loop: LoopConfig,
    odometry: str = "leg_fk",
    kinematics: Kinematics | None = None,
    collision: CollisionConfig | None = None,
    ee: str = "analytical",
    models: str | None = None,
    mocap_seed: int = 0,
    planner: PlannerConfig | None = None,
    ik: IkConfig | None = None,
) -> HeroLoop:
    """The HERO loop on a robot: the named EE estimator and odometry, reach IK (``ik``'s settings), a planner
    (``planner``'s limits) whose collision world holds ``tables``, and the named tracker. On a simulated plant
    the oracle estimators (``mocap``, ``ground_truth``) are available too."""
    kinematics = kinematics or Kinematics()
    ik = ReachIK(kinematics, ik or IkConfig())
    planner = ReferencePlanner(CollisionWorld(tables=tables, config=collision), planner or PlannerConfig())
    ee_est, odo = make_estimators(robot, ee, odometry, kinematics, models, mocap_seed)
    return HeroLoop(robot, make_tracker(controller), ee_est, odo, ik, planner, loop)


class ReachEpisode:
    """Builds plant, estimators, IK, planner, tracker and the HERO loop for one ReachConfig, and its judge."""

    def __init__(self, cfg: ReachConfig, kinematics: Kinematics | None = None):
        if cfg.robot == DDS_ROBOT:
            raise InvalidInputError("a reach on a G1 over DDS runs in hero.deploy.reach (hero reach --robot dds)")
        self.cfg = cfg
        tables = (
            ()
            if cfg.table_height is None
            else (TableConfig(height=cfg.table_height, edge_x=cfg.table_edge_x, collides=cfg.table_collides),)
        )
        noise = SENSOR_NOISE if cfg.sensor_noise else {}
        twin = None if cfg.robot is None else DigitalTwin(cfg.robot)
        self.plant = Plant(
            PlantConfig(
                scene=SceneConfig(tables=tables, model_file=cfg.model_file, builders=tuple(cfg.scene_builders)),
                control_delay_steps=cfg.control_delay_steps,
                push=cfg.push,
                seed=cfg.seed,
                twin=twin,
                **noise,
            )
        )
        self.judge = ReachJudge(self.plant, cfg.hand)
        self.loop = make_hero_loop(
            self.plant,
            cfg.controller,
            tables,
            cfg.loop,
            cfg.odometry,
            kinematics,
            ee=cfg.ee,
            models=cfg.models,
            mocap_seed=cfg.seed,
        )
        self.kinematics = self.loop.ik.kin
        self.ik, self.planner, self.tracker = self.loop.ik, self.loop.planner, self.loop.tracker
        self.collision = self.planner.world
        T0 = standing_pelvis_estimate(self.kinematics, self.plant.read())
        self.T_heading_goal = robot_goal(cfg, T0, self.judge)
        # the judge's goal: where the user put it, in the true frames of the start
        self.T_world_goal = self.judge.world_goal(goal_pose(cfg), cfg.frame)

    def run(
        self, progress: Callable[[float], None] | None = None, frame_callback: Callable[[Plant], None] | None = None
    ) -> ReachLog:
        cfg, plant, judge = self.cfg, self.plant, self.judge
        sol = self.loop.start(self.T_heading_goal, cfg.hand, base=cfg.base)
        first_plan = self.loop.trajectory
        reach_end = plant.time + first_plan.duration
        seconds = cfg.seconds
        if cfg.pad_horizon:
            seconds = max(seconds, reach_end + HOLD_SECONDS + HORIZON_PADDING_SECONDS)
        if cfg.run_after_reach is not None:
            seconds = reach_end + cfg.run_after_reach
        n_steps = int(round(seconds / plant.control_dt))
        per_step = (
            "time",
            "translation_error",
            "rotation_error",
            "joint_error",
            "arm_joint_error",
            "palm_world",
            "pelvis_world",
            "reference_pelvis_world",
            "goal_error_estimated",
            "q",
            "q_ref",
            "tau_ff",
            "fell",
            "q_measured",
            "q_hands",
            "pelvis_estimated",
        )
        rec: dict[str, list] = {k: [] for k in per_step}  # ReachLog's per-step fields
        fell_latched = False
        for i in range(n_steps):
            st = self.loop.step()
            truth = judge.sample()
            ref = st.ref
            fell_latched = fell_latched or truth.fell
            rec["time"].append(plant.time)
            rec["translation_error"].append(truth.translation_error)
            rec["rotation_error"].append(truth.rotation_error)
            rec["joint_error"].append(float(np.mean(np.abs(ref.q_body[UPPER_BODY_SLICE] - truth.q[UPPER_BODY_SLICE]))))
            ref0 = first_plan.at(i)
            arms = np.r_[
                ref0.q_body[ARM_SLICE[Hand.LEFT]] - truth.q[ARM_SLICE[Hand.LEFT]],
                ref0.q_body[ARM_SLICE[Hand.RIGHT]] - truth.q[ARM_SLICE[Hand.RIGHT]],
            ]
            rec["arm_joint_error"].append(float(np.mean(np.abs(arms))))
            rec["palm_world"].append(truth.palm_world)
            rec["pelvis_world"].append(truth.pelvis_world)
            rec["reference_pelvis_world"].append(judge.world_point(ref0.T_heading_pelvis[:3, 3]))
            rec["goal_error_estimated"].append(st.goal_error_est)
            rec["q"].append(truth.q)
            rec["q_ref"].append(ref.q_body.copy())
            rec["tau_ff"].append(st.command.tau_ff.copy())
            rec["fell"].append(fell_latched)
            rec["q_measured"].append(st.obs.q.copy())
            rec["q_hands"].append(np.concatenate([st.obs.q_hands[Hand.LEFT], st.obs.q_hands[Hand.RIGHT]]))
            rec["pelvis_estimated"].append(st.T_heading_pelvis_est.copy())
            if frame_callback is not None:
                frame_callback(plant)
            if progress is not None:
                progress((i + 1) / n_steps)
            if cfg.stop_after_fall and fell_latched and truth.pelvis_height < 0.2:
                break
        ev = self.loop.events
        return ReachLog(
            **{k: np.array(v) for k, v in rec.items()},
            reach_end_time=float(reach_end),
            replan_times=list(ev.replans),
            failed_replans=[f"t={t:.2f} s: {why}" for t, why in ev.failed_replans],
            goal_adjust_times=[t for t, _ in ev.goal_adjustments],
            grasp_trigger_time=ev.grasp_trigger,
            T_world_goal=self.T_world_goal,
            ik_translation_residual=sol.translation_residual,
            ik_rotation_residual=sol.rotation_residual,
            max_velocity_ratio=judge.max_velocity_ratio(),
        )
