"""One reach episode in simulation: the HERO loop drives the plant toward a palm goal fixed in the world.

Judging uses the simulator's true palm pose; the controllers see only encoders, IMU and the estimators.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from hero.control.loop import HeroLoop, LoopConfig
from hero.control.registry import make_tracker
from hero.errors import InvalidInputError
from hero.estimation import AnalyticalEndEffector, BaseOdometry, EndEffectorEstimator, GroundTruthOdometry, LegOdometry
from hero.estimation.learned import load_learned_end_effector, load_learned_odometry
from hero.estimation.oracle import MocapEndEffector, MocapOdometry
from hero.geometry import make_pose, pose_error
from hero.kinematics.fk import Kinematics
from hero.kinematics.ik import IkConfig, ReachIK, target_rotation
from hero.planning.collision import CollisionConfig, CollisionWorld
from hero.planning.planner import PlannerConfig, ReferencePlanner
from hero.robot.g1 import Hand, UPPER_BODY_SLICE
from hero.sim import Plant, PlantConfig, PushConfig, SceneConfig, TableConfig
from hero.sim.mocap import Mocap, MocapConfig
from hero.sim.twin import DigitalTwin, resolve_seed

FRAMES = ("heading", "pelvis", "world")
# Where the loop's palm estimate f_EE comes from: analytical FK, learned η (a `hero train` folder), or the
# MOCAP oracle (paper Table 4).
EE_ESTIMATORS = ("analytical", "learned", "mocap")
# Where its base odometry comes from: the simulator's state, analytical leg odometry, learned ξ (paper; ours with
# the IMU's gravity direction, with both legs, or with both), or the MOCAP oracle.
ODOMETRIES = ("ground_truth", "leg_fk", "learned", "learned_imu", "learned_legs", "learned_legs_imu", "mocap")
# the learned odometries and the ξ variant each loads (estimation.learned.load_learned_odometry keywords)
LEARNED_ODOMETRY_VARIANTS: dict[str, dict[str, bool]] = {
    "learned": {}, "learned_imu": {"imu": True}, "learned_legs": {"both_legs": True},
    "learned_legs_imu": {"both_legs": True, "imu": True},
}
HOLD_SECONDS = 3.0  # facts §5/§7: hold window of 3 s after the reach
HORIZON_PADDING_SECONDS = 6.0  # facts §7: horizon max(14 s, clip + 6 s)


@dataclass(frozen=True)
class ReachConfig:
    """One reach: a palm goal for one hand, a table, a controller, a duration."""

    hand: Hand = Hand.RIGHT
    position: tuple[float, float, float] = (0.40, -0.20, 0.85)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)  # roll, pitch, yaw (rad), facts §8 convention
    frame: str = "heading"
    table_height: float | None = 0.74
    table_edge_x: float = 0.30
    controller: str = "wbc"
    seconds: float = 14.0
    pad_horizon: bool = False  # benchmark horizon: max(seconds, reach + hold + 6 s) (facts §7 "Closed loop")
    loop: LoopConfig = field(default_factory=LoopConfig)
    odometry: str = "ground_truth"  # one of ODOMETRIES
    ee: str = "analytical"  # one of EE_ESTIMATORS
    models: str | None = None  # the `hero train` folder the learned estimators load
    robot: str | None = None  # None: the nominal simulation; a twin name ('twin-a', …, sim.twin): the digital twin
    control_delay_steps: int = 0
    sensor_noise: bool = False
    push: PushConfig | None = None
    seed: int = 0
    model_file: str | None = None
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
        if self.robot is not None:
            resolve_seed(self.robot)  # an unknown name is refused here
        if self.table_height is not None:
            TableConfig(height=self.table_height, edge_x=self.table_edge_x)  # validates ranges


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

    def save_npz(self, path) -> None:
        arrays = {k: np.asarray(v) for k, v in asdict(self).items() if v is not None}
        np.savez_compressed(path, **arrays)


def goal_in_world(cfg: ReachConfig, T_world_pelvis0: np.ndarray) -> np.ndarray:
    """The goal pose in the world (== heading frame at t = 0)."""
    R = target_rotation(cfg.hand, *cfg.rpy)
    T = make_pose(R, cfg.position)
    if cfg.frame == "pelvis":
        return T_world_pelvis0 @ T
    return T


SENSOR_NOISE = dict(joint_pos_noise=0.002, joint_vel_noise=0.02, gyro_noise=0.01, imu_tilt_noise=0.002)


def make_estimators(plant: Plant, ee: str, odometry: str, kinematics: Kinematics, models: str | None = None,
                    mocap_seed: int = 0) -> tuple[EndEffectorEstimator, BaseOdometry]:
    """The loop's palm estimate and base odometry by name (EE_ESTIMATORS, ODOMETRIES). Odometries start from
    the plant's pelvis pose at this moment (world == heading frame at the start of a run)."""
    T0 = plant.true_pelvis_pose()
    mocap = Mocap(plant, MocapConfig(seed=mocap_seed)) if "mocap" in (ee, odometry) else None
    if ee == "analytical":
        ee_est: EndEffectorEstimator = AnalyticalEndEffector(kinematics)
    elif ee == "learned":
        ee_est = load_learned_end_effector(_models(models), kinematics)
    elif ee == "mocap":
        ee_est = MocapEndEffector(mocap)
    else:
        raise InvalidInputError(f"the EE estimator must be one of {EE_ESTIMATORS}, got {ee!r}")
    if odometry == "ground_truth":
        odo: BaseOdometry = GroundTruthOdometry(plant)
    elif odometry == "leg_fk":
        odo = LegOdometry(kinematics, T0)
    elif odometry in LEARNED_ODOMETRY_VARIANTS:
        odo = load_learned_odometry(_models(models), kinematics, T_heading_pelvis0=T0,
                                    **LEARNED_ODOMETRY_VARIANTS[odometry])
    elif odometry == "mocap":
        odo = MocapOdometry(mocap, T0)
    else:
        raise InvalidInputError(f"odometry must be one of {ODOMETRIES}, got {odometry!r}")
    return ee_est, odo


def _models(models: str | None) -> str:
    if models is None:
        raise InvalidInputError("learned estimators need a models folder (`hero train` output)")
    return models


def make_hero_loop(plant: Plant, controller: str, tables: tuple[TableConfig, ...], loop: LoopConfig,
                   odometry: str = "ground_truth", kinematics: Kinematics | None = None,
                   collision: CollisionConfig | None = None, ee: str = "analytical", models: str | None = None,
                   mocap_seed: int = 0, planner: PlannerConfig | None = None, ik: IkConfig | None = None) -> HeroLoop:
    """The HERO loop on a plant: the named EE estimator and odometry, reach IK (``ik``'s settings), a planner
    (``planner``'s limits) whose collision world holds ``tables``, and the named tracker."""
    kinematics = kinematics or Kinematics()
    ik = ReachIK(kinematics, ik or IkConfig())
    planner = ReferencePlanner(CollisionWorld(tables=tables, config=collision), planner or PlannerConfig())
    ee_est, odo = make_estimators(plant, ee, odometry, kinematics, models, mocap_seed)
    return HeroLoop(plant, make_tracker(controller), ee_est, odo, ik, planner, loop)


class ReachEpisode:
    """Builds plant, estimators, IK, planner, tracker and the HERO loop for one ReachConfig."""

    def __init__(self, cfg: ReachConfig, kinematics: Kinematics | None = None):
        self.cfg = cfg
        tables = () if cfg.table_height is None else (TableConfig(height=cfg.table_height, edge_x=cfg.table_edge_x),)
        noise = SENSOR_NOISE if cfg.sensor_noise else {}
        twin = None if cfg.robot is None else DigitalTwin(cfg.robot)
        self.plant = Plant(PlantConfig(
            scene=SceneConfig(tables=tables, model_file=cfg.model_file, builders=tuple(cfg.scene_builders)),
            control_delay_steps=cfg.control_delay_steps, push=cfg.push, seed=cfg.seed, twin=twin, **noise,
        ))
        self.loop = make_hero_loop(self.plant, cfg.controller, tables, cfg.loop, cfg.odometry, kinematics,
                                   ee=cfg.ee, models=cfg.models, mocap_seed=cfg.seed)
        self.kinematics = self.loop.ik.kin
        self.ik, self.planner, self.tracker = self.loop.ik, self.loop.planner, self.loop.tracker
        self.collision = self.planner.world
        self.T_world_goal = goal_in_world(cfg, self.plant.true_pelvis_pose())

    def run(self, progress: Callable[[float], None] | None = None, frame_callback: Callable[[Plant], None] | None = None) -> ReachLog:
        cfg, plant = self.cfg, self.plant
        sol = self.loop.start(self.T_world_goal, cfg.hand)
        reach_end = plant.time + self.loop.trajectory.duration
        seconds = cfg.seconds
        if cfg.pad_horizon:
            seconds = max(seconds, reach_end + HOLD_SECONDS + HORIZON_PADDING_SECONDS)
        n_steps = int(round(seconds / plant.control_dt))
        rec: dict[str, list] = {k: [] for k in ("time", "te", "re", "je", "palm", "pelvis", "ge", "q", "qref", "tau", "fell")}
        fell_latched = False
        for i in range(n_steps):
            st = self.loop.step()
            T_palm = plant.true_palm_pose(cfg.hand)
            te, re = pose_error(T_palm, self.T_world_goal)
            q_true = plant.data.qpos[plant.robot.body.qpos]
            ref = st.ref
            fell_latched = fell_latched or plant.fell()
            rec["time"].append(plant.time)
            rec["te"].append(te)
            rec["re"].append(re)
            rec["je"].append(float(np.mean(np.abs(ref.q_body[UPPER_BODY_SLICE] - q_true[UPPER_BODY_SLICE]))))
            rec["palm"].append(T_palm[:3, 3].copy())
            rec["pelvis"].append(plant.true_pelvis_pose()[:3, 3].copy())
            rec["ge"].append(st.goal_error_est)
            rec["q"].append(q_true.copy())
            rec["qref"].append(ref.q_body.copy())
            rec["tau"].append(st.command.tau_ff.copy())
            rec["fell"].append(fell_latched)
            if frame_callback is not None:
                frame_callback(plant)
            if progress is not None:
                progress((i + 1) / n_steps)
            if fell_latched and plant.data.xpos[plant.robot.pelvis_body][2] < 0.2:
                break
        ev = self.loop.events
        return ReachLog(
            time=np.array(rec["time"]), translation_error=np.array(rec["te"]), rotation_error=np.array(rec["re"]),
            joint_error=np.array(rec["je"]), palm_world=np.array(rec["palm"]), pelvis_world=np.array(rec["pelvis"]),
            goal_error_estimated=np.array(rec["ge"]), q=np.array(rec["q"]), q_ref=np.array(rec["qref"]),
            tau_ff=np.array(rec["tau"]), fell=np.array(rec["fell"]), reach_end_time=float(reach_end),
            replan_times=list(ev.replans), failed_replans=[f"t={t:.2f} s: {why}" for t, why in ev.failed_replans],
            goal_adjust_times=[t for t, _ in ev.goal_adjustments],
            grasp_trigger_time=ev.grasp_trigger, T_world_goal=self.T_world_goal,
            ik_translation_residual=sol.translation_residual, ik_rotation_residual=sol.rotation_residual,
            max_velocity_ratio=plant.max_velocity_ratio,
        )
