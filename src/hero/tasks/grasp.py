"""One open-vocabulary grasp episode in simulation (paper §4, appendix): perceive → reach → close → lift → hold.

The robot looks at the table with its head camera; perception turns the language query and the RGB-D frame (with
the robot's belief of where the camera is) into a Dex-3 palm target, a pre-grasp, and the table as an obstacle; the
HERO loop reaches the pre-grasp and then the grasp, perceiving again at every replan so the goal follows an object
that moved (one seen moved during the approach is approached again from its new pre-grasp); the hand closes once the
palm is within δ of the grasp, the palm lifts straight up and holds. The robot side sees only the camera's colour
and depth, the encoders and the IMU; the judge (``tasks.judging``) reads the simulator's object pose and contacts.
Every failure gets one reason from :data:`FAILURES`.

The episode runs in named stages — :meth:`GraspEpisode.perceive`, :meth:`~GraspEpisode.choose`,
:meth:`~GraspEpisode.pregrasp` and :meth:`~GraspEpisode.approach` (played by :meth:`~GraspEpisode.reach_grasp`),
:meth:`~GraspEpisode.close`,
:meth:`~GraspEpisode.lift`, :meth:`~GraspEpisode.hold` — each returning a typed result or raising
:class:`StageFailed` with its reason.
"""

from __future__ import annotations

import itertools
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from hero.control.fingers import FingerCloseConfig, FingerCloser
from hero.control.loop import GoalUpdate, HeroLoop, LoopConfig, LoopStep
from hero.control.registry import TRACKERS
from hero.errors import HeroError, InvalidInputError, NoGraspError, NoMatchError, PerceptionError
from hero.estimation.camera import CameraExtrinsicBelief
from hero.kinematics.batched_ik import quick_reachability
from hero.kinematics.fk import Kinematics
from hero.kinematics.ik import IkConfig, IkSolution
from hero.perception.detector import check_query
from hero.perception.pipeline import PerceptionPipeline, PerceptionResult
from hero.perception.retarget import Dex3Grasp, retarget_to_dex3
from hero.perception.selection import narrowing, select_grasp
from hero.planning.collision import CollisionConfig, CollisionWorld, column_boxes
from hero.planning.planner import PlannerConfig, ReferencePlanner
from hero.robot.camera import RGBDFrame
from hero.robot.g1 import Hand
from hero.robot.interface import Proprioception
from hero.sim import Plant, PlantConfig
from hero.sim.camera import HeadCameraConfig
from hero.sim.grasp_scenes import GraspSetup, make_setup
from hero.sim.object_motion import ObjectMover
from hero.sim.twin import DigitalTwin, resolve_seed
from hero.tasks.judging import GraspJudge
from hero.tasks.perceive import PerceptionChoice, capture_frame, make_pipeline
from hero.tasks.reach import EE_ESTIMATORS, ODOMETRIES, ORACLE_ESTIMATORS, SENSOR_NOISE, make_hero_loop

FAILURES = ("no_match", "no_grasp", "unreachable", "not_reached", "knocked_over", "slipped", "robot_fell")
BEFORE_MOTION = ("no_match", "no_grasp", "unreachable")
PHASES = ("perceive", "pregrasp", "approach", "close", "lift", "hold", "done")
# what only a judge can say (left None on a robot without a truth to judge by)
_TRUTH_FIELDS = (
    "detected_target",
    "table_height_error_cm",
    "table_edge_error_cm",
    "translation_error_cm",
    "rotation_error_deg",
    "object_lift_m",
    "min_hold_lift_m",
    "hold_in_hand_fraction",
)


@dataclass(frozen=True)
class GraspStrategy:
    """How a selected grasp is made reachable and approached (ours, beyond the paper; each measured on the grasp
    benchmark's tuning seeds, docs/decisions.md)."""

    max_candidates: int = 6  # ranked grasps tried per hand before "unreachable"
    # the other hand is tried when no grasp is reachable with the hand on the object's side (appendix: the hand is
    # chosen by the side); a spam can on the 0.87 m kitchen table put every right-hand solution's upper arm
    # against the torso
    other_hand_fallback: bool = True
    pregrasp_fractions: tuple[float, ...] = (1.0, 0.5)  # of the retargeted pre-grasp back-off, tried in turn
    # when no ranked grasp of either hand has a collision-free pre-grasp, try them again without one
    direct_approach_fallback: bool = True
    hand_clearance: float = 0.002  # m between the hand and the table while grasping (reaching keeps 2 cm)
    raise_margin: float = 0.003  # m added when a grasp is raised off the table
    max_raise_fraction: float = 0.5  # of the object's height: a grasp that needs more is skipped
    # a raise that puts the contacts where depth shows the object narrower along the closing axis than at the grasp
    # by more than this fraction is not made (a round object gripped above its widest part is pressed down and
    # out of the hand): the next grasp is tried instead
    max_raise_narrowing: float = 0.05
    # a grasp whose hand would come nearer the table than its clearance is first approached more steeply (the
    # same jaw contacts, the palm higher behind them); when none of these clears, the one that needs the least
    # raise is raised
    pitches_deg: tuple[float, ...] = (15.0, 45.0)
    palm_line_steps: int = 8  # the reach planner tries a straight palm line before its lift detours
    shoulder_abduction: float = 0.08  # rad each shoulder stays rolled outwards (IkConfig.min_shoulder_abduction)
    # the way to the pre-grasp avoids the object as perception sees it: its depth points as columns standing on the
    # table, grown sideways and upwards by the margin (the final approach from the pre-grasp does not)
    pregrasp_avoids_object: bool = True
    object_column_cell: float = 0.03  # m
    object_column_margin: float = 0.015  # m
    lift_fractions: tuple[float, ...] = (1.0, 0.75, 0.6)  # of the lift height, tried in turn
    lift_outward: tuple[float, ...] = (0.0, 0.04)  # m sideways away from the body, tried in turn
    # visual replanning: at each replan perception runs again, and the goal follows the object when its visible
    # points moved this far (m) from where the current goal was chosen
    replan_perception: bool = True
    moved_threshold: float = 0.03
    # when the object is seen to have moved during the final approach, the hand retreats to the pre-grasp it came
    # from, then goes to the new grasp's pre-grasp around the object where it is now and approaches again (at most
    # this many times), instead of sweeping sideways into it; 0: straight on to the new grasp
    max_back_offs: int = 2

    def __post_init__(self) -> None:
        if not 1 <= self.max_candidates <= 50:
            raise InvalidInputError(f"max_candidates must lie in [1, 50], got {self.max_candidates}")
        for name in ("hand_clearance", "raise_margin", "object_column_margin"):
            if not 0.0 <= getattr(self, name) <= 0.05:
                raise InvalidInputError(f"{name} must lie in [0, 0.05] m, got {getattr(self, name)}")
        if not (0.0 <= self.max_raise_fraction <= 1.0 and 0.0 <= self.max_raise_narrowing <= 1.0):
            raise InvalidInputError(
                f"max_raise_fraction and max_raise_narrowing must lie in [0, 1], got {self.max_raise_fraction}, "
                f"{self.max_raise_narrowing}"
            )
        if not 0.005 <= self.object_column_cell <= 0.2 or not 0.005 <= self.moved_threshold <= 0.5:
            raise InvalidInputError(
                "object_column_cell must lie in [0.005, 0.2] m and moved_threshold in [0.005, 0.5] m"
            )
        if not all(0.0 < f <= 1.0 for f in self.pregrasp_fractions + self.lift_fractions):
            raise InvalidInputError("pre-grasp and lift fractions must lie in (0, 1]")
        if not 0 <= self.max_back_offs <= 10:
            raise InvalidInputError(f"max_back_offs must lie in [0, 10], got {self.max_back_offs}")

    @property
    def pitches(self) -> tuple[float, ...]:
        return tuple(np.deg2rad(a) for a in self.pitches_deg)


@dataclass(frozen=True)
class GraspConfig:
    """One grasp trial: the scene and query, the robot and what it senses with, the controller, and the timing of
    each phase (SI units)."""

    scene: str = "standard"
    query: str | None = None  # None: the scene's own query
    object: str | None = None  # the object on the standard / short table (default: the coke can)
    table_height: float | None = None  # None: the scene's table
    controller: str = "wbc"
    seed: int = 0
    robot: str | None = None  # None: the nominal simulation; a twin name ('twin-a', …): the digital twin
    perception: PerceptionChoice = field(default_factory=PerceptionChoice)
    odometry: str = "leg_fk"  # tasks.reach.ODOMETRIES
    ee: str = "analytical"  # tasks.reach.EE_ESTIMATORS
    models: str | None = None  # `hero train` folder of the learned η / ξ
    camera_calibration: str | None = None  # `hero calibrate camera` output: the believed camera mount
    strategy: GraspStrategy = field(default_factory=GraspStrategy)
    # the loop (its default skips a due replan while the settled palm is within δ of its goal: a replan at the grasp
    # trigger or at the end of the lift would restart a reference under the closing or loaded hand)
    loop: LoopConfig = field(default_factory=LoopConfig)
    pregrasp_timeout: float = 8.0  # s to settle at the pre-grasp
    pregrasp_tolerance: float = 0.02  # m, estimated palm error that counts as "at the pre-grasp"
    approach_timeout: float = 10.0  # s for the palm to come within δ of the grasp (the grasp trigger)
    # a stalled approach also triggers the grasp (ours): the reference has ended, the estimated palm is within
    # this distance of the grasp and has come no more than ``stall_progress`` nearer in ``stall_seconds`` — a
    # finger or the palm rests on the object it is about to grasp. None: only the paper's δ trigger.
    stall_trigger_distance: float | None = 0.03
    stall_seconds: float = 1.0
    stall_progress: float = 0.002
    close_seconds: float = 0.8  # s of finger closing while the palm holds the grasp
    fingers: FingerCloseConfig = field(default_factory=FingerCloseConfig)  # closing stops at contact
    lift_height: float = 0.12  # m, straight up in the heading frame
    lift_settle_seconds: float = 0.5  # s after the lift reference ends, before the hold starts
    hold_seconds: float = 2.5  # s the object must stay lifted and in the hand
    success_lift: float = 0.05  # m: success, the object ends ≥ 5 cm above its start, in the hand
    knock_over_shift: float = 0.04  # m: object moved this far (or tilted as far) before the hand closed
    knock_over_tilt: float = float(np.deg2rad(30.0))
    sensor_noise: bool = False
    control_delay_steps: int = 0

    def __post_init__(self) -> None:
        if self.query is not None:
            check_query(self.query)
        if self.stall_trigger_distance is not None and not (
            self.loop.grasp_threshold < self.stall_trigger_distance <= 0.1
        ):
            raise InvalidInputError(
                f"stall trigger distance must lie in (δ = {self.loop.grasp_threshold} m, 0.1] m "
                f"or be None, got {self.stall_trigger_distance}"
            )
        if not (0.0 < self.stall_seconds <= 10.0 and 0.0 <= self.stall_progress <= 0.05):
            raise InvalidInputError("stall seconds must lie in (0, 10] s and stall progress in [0, 0.05] m")
        for name in ("pregrasp_timeout", "approach_timeout", "close_seconds", "lift_settle_seconds", "hold_seconds"):
            v = getattr(self, name)
            if not (np.isfinite(v) and 0.0 <= v <= 120.0):
                raise InvalidInputError(f"{name} must lie in [0, 120] s, got {v}")
        if not (np.isfinite(self.lift_height) and 0.05 <= self.lift_height <= 0.4):
            raise InvalidInputError(f"lift height must lie in [0.05, 0.4] m, got {self.lift_height}")
        if not 0.0 < self.success_lift < self.lift_height:
            raise InvalidInputError(f"success lift must lie in (0, lift height), got {self.success_lift}")
        if self.controller not in TRACKERS:
            raise InvalidInputError(f"controller must be one of {TRACKERS}, got {self.controller!r}")
        if not 0 <= self.control_delay_steps <= 2:
            raise InvalidInputError(f"control delay must be 0, 1 or 2 steps, got {self.control_delay_steps}")
        if self.odometry not in ODOMETRIES:
            raise InvalidInputError(f"odometry must be one of {ODOMETRIES}, got {self.odometry!r}")
        if self.ee not in EE_ESTIMATORS:
            raise InvalidInputError(f"the EE estimator must be one of {EE_ESTIMATORS}, got {self.ee!r}")
        if self.models is None and (self.ee == "learned" or self.odometry.startswith("learned")):
            raise InvalidInputError("learned estimators need a models folder (`hero train` output): --models DIR")
        if self.robot is not None:
            resolve_seed(self.robot)

    @property
    def oracles(self) -> list[str]:
        """The oracle options this trial uses (each result that used one says so)."""
        out = [f"odometry={self.odometry}"] if self.odometry in ORACLE_ESTIMATORS else []
        out += [f"ee={self.ee}"] if self.ee in ORACLE_ESTIMATORS else []
        return out + (["perception=oracle"] if self.perception.perception == "oracle" else [])


@dataclass
class GraspResult:
    """What happened, for the summary and the benchmark."""

    scene: str
    query: str
    target: str  # the object the query names (ground truth, for the judge)
    success: bool = False
    judged: bool = True  # False: a robot without a truth to judge by (success, truth errors unknown)
    failure_reason: str | None = None  # one of FAILURES
    failure_detail: str = ""
    perception: str = ""  # which chain ran ('embedded', 'oracle', 'grounding-dino + sam', …)
    odometry: str = ""
    ee: str = ""
    oracles: list[str] = field(default_factory=list)  # the privileged (oracle) options used, if any
    detected: str | None = None  # the label perception gave the chosen object
    detected_target: bool | None = None  # judge: the chosen object is the queried one
    hand: str | None = None
    grasp_pose_base: list | None = None  # T_base_palm the loop reached for (retargeted, raised clear of the table)
    pregrasp_required: bool = False
    grasp_raised_m: float = 0.0  # the palm target raised this much to clear the table top
    grasp_pitch_deg: float = 0.0  # the grasp approached this much more steeply to clear the table top
    grasp_candidates_tried: int = 0  # ranked grasps checked until one was reachable without collision
    table_height_error_cm: float | None = None  # perceived table top against the truth (judge)
    table_edge_error_cm: float | None = None
    retargets: int = 0  # times visual replanning moved the goal
    translation_error_cm: float | None = None  # true palm vs grasp goal when the hand started closing
    grasp_trigger: str | None = None  # "delta" (|ΔE| ≤ δ, the paper's) or "stall" (GraspConfig.stall_trigger_distance)
    rotation_error_deg: float | None = None
    lift_planned_m: float | None = None  # the palm lift that was planned
    object_lift_m: float | None = None  # object height gain at the end of the hold
    min_hold_lift_m: float | None = None  # lowest height gain during the hold
    hold_in_hand_fraction: float | None = None  # share of the hold's steps with the object touching the hand
    fell: bool = False
    timings_s: dict[str, float] = field(default_factory=dict)  # perception stages, planning, phases, wall
    setup: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class GraspLog:
    """Per control step (50 Hz): time, phase index (PHASES), true palm and object positions, estimated goal
    error, finger closure."""

    time: list[float] = field(default_factory=list)
    phase: list[int] = field(default_factory=list)
    palm_world: list[np.ndarray] = field(default_factory=list)
    object_world: list[np.ndarray] = field(default_factory=list)
    goal_error_estimated: list[float] = field(default_factory=list)
    closure: list[float] = field(default_factory=list)

    def save_npz(self, path) -> None:
        np.savez_compressed(
            path,
            time=np.array(self.time),
            phase=np.array(self.phase, dtype=np.int8),
            palm_world=np.array(self.palm_world).reshape(-1, 3),
            object_world=np.array(self.object_world).reshape(-1, 3),
            goal_error_estimated=np.array(self.goal_error_estimated),
            closure=np.array(self.closure),
            phases=np.array(PHASES),
        )


class StageFailed(Exception):
    """A stage ended the trial: ``reason`` is one of FAILURES."""

    def __init__(self, reason: str, detail: str):
        if reason not in FAILURES:
            raise ValueError(f"unknown failure reason {reason!r}")
        super().__init__(detail)
        self.reason, self.detail = reason, detail


@dataclass(frozen=True)
class Perceived:
    """What the first look gave: the frame, perception's result and the odometry's pelvis pose at the capture."""

    frame: RGBDFrame
    result: PerceptionResult
    T_heading_pelvis: np.ndarray


@dataclass(frozen=True, eq=False)
class GraspPlan:
    """The chosen grasp, made reachable: goals in the heading frame and how they were found."""

    dex3: Dex3Grasp
    T_grasp: np.ndarray
    T_pregrasp: np.ndarray
    raised: float
    pitch: float
    candidates_tried: int
    object_centroid: np.ndarray  # heading frame, of the points the grasp was chosen on

    @property
    def hand(self) -> Hand:
        return self.dex3.hand


@dataclass(frozen=True)
class ApproachResult:
    trigger: str  # "delta" or "stall"
    translation_error_cm: float
    rotation_error_deg: float


@dataclass(frozen=True)
class HoldResult:
    object_lift: float
    min_lift: float
    in_hand_fraction: float


class GraspEpisode:
    """Builds the scene (table, objects, head camera), the plant, the robot-side perception and HERO loop, and the
    judge; :meth:`run` plays the stages.

    ``robot`` and ``judge`` replace the in-process plant and its judge: a G1 over DDS (``hero.deploy.grasp``) with a
    head camera, judged from the simulator server's truth log (or not at all on a real robot: ``judge.judged`` is
    False)."""

    def __init__(
        self,
        cfg: GraspConfig,
        pipeline: PerceptionPipeline | None = None,
        setup: GraspSetup | None = None,
        robot=None,
        judge=None,
    ):
        self.cfg = cfg
        s = cfg.strategy
        if robot is not None and judge is not None and not judge.judged:
            if cfg.query is None:
                raise InvalidInputError("a robot without a scene to take a query from needs one: what to pick up")
            self.setup = None  # a real robot's table: no scene to read
        else:
            self.setup = setup or make_setup(cfg.scene, seed=cfg.seed, target=cfg.object, table_height=cfg.table_height)
        self.query = check_query(cfg.query or self.setup.query)
        if robot is None:
            noise = SENSOR_NOISE if cfg.sensor_noise else {}
            twin = None if cfg.robot is None else DigitalTwin(cfg.robot)
            self.plant: Plant | None = Plant(
                PlantConfig(
                    scene=self.setup.scene_config(HeadCameraConfig()),
                    seed=cfg.seed,
                    twin=twin,
                    control_delay_steps=cfg.control_delay_steps,
                    **noise,
                )
            )
            self.robot = self.plant
            self.judge = GraspJudge(self.plant, self.setup)
        else:
            if judge is None:
                raise InvalidInputError("a grasp on a robot of its own needs a judge (or an unjudged one)")
            if self.setup is not None and self.setup.motion is not None:
                raise InvalidInputError(f"{self.setup.name}: objects are moved by the in-process simulator only")
            self.plant, self.robot, self.judge = None, robot, judge
        self.T_world_heading = self.judge.heading_frame()  # the judge's frame for the robot's goals
        self.mover = ObjectMover(self.plant, self.setup.motion) if self.plant and self.setup.motion else None
        # the robot side
        self.kinematics = Kinematics()
        self.camera_belief = (
            CameraExtrinsicBelief.from_calibration(self.kinematics, cfg.camera_calibration)
            if cfg.camera_calibration
            else CameraExtrinsicBelief(self.kinematics)
        )
        self.collision_config = CollisionConfig(hand_obstacle_clearance=s.hand_clearance)
        self.planner_config = PlannerConfig(palm_line_steps=s.palm_line_steps)
        self.loop: HeroLoop = make_hero_loop(
            self.robot,
            cfg.controller,
            (),
            cfg.loop,
            cfg.odometry,
            self.kinematics,
            collision=self.collision_config,
            ee=cfg.ee,
            models=cfg.models,
            mocap_seed=cfg.seed,
            planner=self.planner_config,
            ik=IkConfig(min_shoulder_abduction=s.shoulder_abduction),
        )
        # Lifting starts with the fingers around an object on the table top, inside the table clearance the
        # reach planner keeps; the straight-up lift is planned against self-collision only.
        self.lift_planner = ReferencePlanner(CollisionWorld(), PlannerConfig())
        self.reach_planner = self.pregrasp_planner = self.loop.planner  # with the perceived table once seen
        self.pipeline = pipeline or make_pipeline(cfg.perception, self.plant)
        t = time.perf_counter()
        self.pipeline.warm_up()  # model loading is not part of the per-query perception time
        self.model_load_seconds = time.perf_counter() - t
        self.log = GraspLog()
        self.on_step: Callable[[Plant], None] | None = None
        self._plan: GraspPlan | None = None
        self.frame: RGBDFrame | None = None  # the first look
        self._timings: dict[str, float] = {}
        self._retargets = 0
        self._backing_off = False  # the loop heads back to the former pre-grasp: the object moved during the approach

    # ------------------------------------------------------------------ the trial
    def run(
        self, on_step: Callable[[Plant], None] | None = None, on_phase: Callable[[str, dict], None] | None = None
    ) -> tuple[GraspResult, GraspLog, PerceptionResult | None, RGBDFrame | None]:
        """The whole trial. ``on_step`` is called after every control step (video, viewer), ``on_phase`` when a
        phase ends with what it measured (the CLI prints it)."""
        cfg = self.cfg
        self.on_step = on_step
        note = on_phase or (lambda name, info: None)
        wall0 = time.perf_counter()
        res = GraspResult(
            scene="robot" if self.setup is None else self.setup.name,
            query=self.query,
            target="" if self.setup is None else self.setup.target,
            setup={} if self.setup is None else self.setup.describe(),
            perception=cfg.perception.label,
            odometry=cfg.odometry,
            ee=cfg.ee,
            oracles=cfg.oracles,
        )
        res.timings_s["model_load"] = self.model_load_seconds
        perceived = None
        try:
            perceived = self.perceive(res)
            note(
                "perceive",
                {
                    "object": res.detected,
                    "hand": res.hand,
                    "seconds": perceived.result.perception_time,
                    "timings": perceived.result.timings,
                    "perception": perceived.result,
                    "frame": perceived.frame,
                    "T_heading_pelvis": perceived.T_heading_pelvis,
                },
            )
            self.choose(perceived, res)
            object0 = self.judge.object_pose()
            if self.mover is not None:
                self.mover.start()
            approach = self.reach_grasp(res, note)
            res.grasp_trigger = approach.trigger
            res.translation_error_cm, res.rotation_error_deg = (
                approach.translation_error_cm,
                approach.rotation_error_deg,
            )
            note(
                "approach",
                {
                    "seconds": self.robot.time,
                    "translation_error_cm": approach.translation_error_cm,
                    "trigger": approach.trigger,
                },
            )
            knocked = self.judge.knocked(self._placed_pose(object0), cfg.knock_over_shift, cfg.knock_over_tilt)
            closer = self.close()
            res.lift_planned_m = self.lift(closer)
            hold = self.hold(closer, object0)
            res.object_lift_m, res.min_hold_lift_m = hold.object_lift, hold.min_lift
            res.hold_in_hand_fraction = hold.in_hand_fraction
            note("hold", {"seconds": self.robot.time, "object_lift_m": hold.object_lift})
            self._judge_hold(res, hold, knocked)
        except StageFailed as f:
            res.success, res.failure_reason, res.failure_detail = False, f.reason, f.detail
        finally:
            self.loop.planner = self.reach_planner
        if self.judge.fell():
            res.success, res.failure_reason = False, "robot_fell"
            res.failure_detail = f"the robot fell at t = {self.robot.time:.2f} s"
        if not self.judge.judged:
            res.judged = False
            for name in _TRUTH_FIELDS:
                setattr(res, name, None)
        res.retargets = self._retargets
        res.timings_s.update(self._timings)
        res.fell = self.judge.fell()
        res.timings_s["episode_wall"] = time.perf_counter() - wall0
        res.timings_s["simulated"] = self.robot.time
        return res, self.log, None if perceived is None else perceived.result, self.frame

    # ------------------------------------------------------------------ stages
    def perceive(self, res: GraspResult) -> Perceived:
        """Look at the table: detection, mask, table, grasps, selection, retargeting."""
        obs = self.robot.read()
        frame = self.frame = capture_frame(self.robot, self.camera_belief)
        self.loop.odometry.reset(obs)
        T_heading_pelvis = self.loop.odometry.T_heading_pelvis(obs)
        try:
            result = self.pipeline.run(
                frame, self.query, palm_positions_base=self._palms(obs), floor_height=-float(T_heading_pelvis[2, 3])
            )
        except NoMatchError as exc:
            raise StageFailed("no_match", str(exc)) from None
        except PerceptionError as exc:  # NoGraspError included
            raise StageFailed("no_grasp", str(exc)) from None
        res.timings_s.update({f"perception_{k}": v for k, v in result.timings.items()})
        res.timings_s["perception_total"] = result.perception_time
        res.detected, res.hand = result.detection.label, result.dex3.hand.value
        res.detected_target = self.judge.chose_target(
            result.selection.grasp.T_base_grasp, T_heading_pelvis, self.T_world_heading
        )
        table = result.table.in_heading(T_heading_pelvis)
        dh, de = self.judge.table_errors(table.height, table.edge_x)
        res.table_height_error_cm, res.table_edge_error_cm = 100.0 * dh, 100.0 * de
        self._set_table(result, T_heading_pelvis)
        return Perceived(frame, result, T_heading_pelvis)

    def choose(self, perceived: Perceived, res: GraspResult) -> GraspPlan:
        """The best-ranked grasp whose grasp and pre-grasp have collision-free whole-body solutions, checked before
        anything moves; the next-best one when not."""
        obs = self.robot.read()
        t = time.perf_counter()
        plan = self._feasible_grasp(perceived.result, obs, perceived.T_heading_pelvis)
        res.timings_s["ik_check"] = time.perf_counter() - t
        if isinstance(plan, str):
            raise StageFailed("unreachable", plan + "; the robot did not move")
        res.hand = plan.hand.value
        res.pregrasp_required = bool(plan.dex3.pregrasp_required)
        res.grasp_raised_m, res.grasp_pitch_deg = plan.raised, float(np.rad2deg(plan.pitch))
        res.grasp_candidates_tried = plan.candidates_tried
        res.grasp_pose_base = np.round(np.linalg.inv(perceived.T_heading_pelvis) @ plan.T_grasp, 6).tolist()
        self._plan = plan
        return plan

    def reach_grasp(self, res: GraspResult, note: Callable[[str, dict], None]) -> ApproachResult:
        """The pre-grasp (when the grasp has one), a second look, the approach. When the object is seen to have moved
        during the approach, the hand retreats to the pre-grasp it came from and starts again from the new grasp's
        pre-grasp (``GraspStrategy.max_back_offs`` times at most)."""
        back_offs = self.cfg.strategy.max_back_offs
        while True:
            plan = self._plan
            if plan.dex3.pregrasp_required:
                self.pregrasp(plan)
                note("pregrasp", {"seconds": self.robot.time})
                self.look_again()
            approach = self.approach(res, back_off=back_offs > 0)
            if approach is not None:
                return approach
            back_offs -= 1
            note("back_off", {"seconds": self.robot.time})
            self._settle("pregrasp")  # the loop already heads back to the former pre-grasp

    def pregrasp(self, plan: GraspPlan) -> None:
        """Reach the pre-grasp, around the perceived object, until the palm settles there."""
        self.loop.planner = self.pregrasp_planner
        try:
            self._start(plan.T_pregrasp, "pregrasp", plan.hand)
            self.loop.goal_source = self._goal_source("pregrasp")
            self._settle("pregrasp")
        finally:
            self.loop.planner = self.reach_planner
            self.loop.goal_source = None

    def _settle(self, phase: str) -> None:
        """Step the loop until its reference has ended and the palm is within the pre-grasp tolerance of the goal
        (or the pre-grasp timeout)."""
        cfg, dt = self.cfg, self.robot.control_dt
        for _ in range(int(cfg.pregrasp_timeout / dt)):
            st = self._step(phase)
            if self.judge.fell():
                raise StageFailed("robot_fell", f"the robot fell at t = {self.robot.time:.2f} s")
            if self.loop.reference_ended and st.goal_error_est <= cfg.pregrasp_tolerance:
                break

    def look_again(self) -> None:
        """At the pre-grasp, before the final approach: perceive again and choose the grasp anew if the object moved
        (visual replanning; the approach's own replans look again too). The approach plans toward it, or fails."""
        source = self._goal_source("approach")
        update = None if source is None else source(self.robot.read())
        if update is not None and update.on_adopted is not None:
            update.on_adopted()

    def approach(self, res: GraspResult, back_off: bool = False) -> ApproachResult | None:
        """From the pre-grasp (or from where the hand is) to the grasp, until the grasp trigger: |ΔE| ≤ δ at the end
        of the reference (the paper's), or a stalled approach near the grasp (ours). ``back_off``: when the object
        is seen to have moved and the new grasp has a pre-grasp, head back to this grasp's pre-grasp, along the way
        the hand came, and return None."""
        cfg, dt, plan = self.cfg, self.robot.control_dt, self._plan
        self._start(plan.T_grasp, "approach", plan.hand)
        self._backing_off = False
        self.loop.goal_source = self._goal_source("approach", back_off)
        n_stall = max(1, int(round(cfg.stall_seconds / dt)))
        errors: deque[float] = deque(maxlen=n_stall + 1)  # the estimated goal error over the stall window
        trigger = None
        try:
            for _ in range(int(cfg.approach_timeout / dt)):
                st = self._step("approach")
                if self.judge.fell():
                    raise StageFailed("robot_fell", f"the robot fell at t = {self.robot.time:.2f} s")
                if self._backing_off:
                    return None
                if st.grasp_triggered:
                    trigger = "delta"
                    break
                errors.append(st.goal_error_est)
                if (
                    cfg.stall_trigger_distance is not None
                    and self.loop.reference_ended
                    and len(errors) > n_stall
                    and errors[-1] <= cfg.stall_trigger_distance
                    and errors[0] - errors[-1] < cfg.stall_progress
                ):
                    trigger = "stall"
                    break
        finally:
            self.loop.goal_source = None
        if trigger is None:
            err = self.log.goal_error_estimated[-1] if self.log.goal_error_estimated else float("nan")
            raise StageFailed(
                "not_reached",
                f"the palm never came within δ = {100 * cfg.loop.grasp_threshold:.1f} cm "
                f"of the grasp in {cfg.approach_timeout:.0f} s (last estimate {100 * err:.1f} cm)",
            )
        plan = self._plan  # visual replanning may have moved the goal
        te, re = self.judge.palm_error(plan.hand, self.loop.T_heading_target, self.T_world_heading)
        return ApproachResult(trigger, 100.0 * te, float(np.rad2deg(re)))

    def close(self) -> FingerCloser:
        """Close the fingers (stopping at contact) while the palm holds the grasp."""
        cfg, plan = self.cfg, self._plan
        n_close = max(1, int(cfg.close_seconds / self.robot.control_dt))
        closer = FingerCloser(plan.hand, plan.dex3.closure, max(1, int(0.75 * n_close)), cfg.fingers)
        q_fingers = self.robot.read().q_hands[plan.hand]
        for _ in range(n_close):
            self.loop.hand_closure[plan.hand] = closer.next(q_fingers)
            q_fingers = self._step("close").obs.q_hands[plan.hand]
            if self.judge.fell():
                raise StageFailed("robot_fell", f"the robot fell at t = {self.robot.time:.2f} s")
        return closer

    def lift(self, closer: FingerCloser) -> float:
        """Lift the palm straight up (planned against self-collision only): the full lift first, a lower one or one
        moved outwards (which takes the upper arm off the torso) when the arm cannot rise that far. Returns the
        planned lift (m)."""
        cfg, s, plan = self.cfg, self.cfg.strategy, self._plan
        self.loop.planner = self.lift_planner
        T_held = self.loop.T_heading_target
        lifted = None
        why = ""
        for outward, fraction in itertools.product(s.lift_outward, s.lift_fractions):
            T_lift = T_held.copy()
            T_lift[2, 3] += fraction * cfg.lift_height
            T_lift[1, 3] += outward * plan.hand.sign
            try:
                self._start(T_lift, "lift", plan.hand)
            except StageFailed as f:
                why = f.detail
                continue
            lifted = fraction * cfg.lift_height
            break
        if lifted is None:
            raise StageFailed("unreachable", why)
        q_fingers = self.robot.read().q_hands[plan.hand]
        for _ in range(len(self.loop.trajectory) + int(cfg.lift_settle_seconds / self.robot.control_dt)):
            self.loop.hand_closure[plan.hand] = closer.next(q_fingers, follow=True)
            q_fingers = self._step("lift").obs.q_hands[plan.hand]
            if self.judge.fell():
                raise StageFailed("robot_fell", f"the robot fell at t = {self.robot.time:.2f} s")
        return lifted

    def _placed_pose(self, object0: np.ndarray) -> np.ndarray:
        """Where the object was left for the robot (judge side): its start, moved along the slide of a moving
        scene — the slide itself is not the robot knocking it over."""
        if self.setup is None or self.setup.motion is None:
            return object0
        T = object0.copy()
        T[:2, 3] += np.asarray(self.setup.motion.displacement, float)
        return T

    def hold(self, closer: FingerCloser, object0: np.ndarray) -> HoldResult:
        """Hold the object up while the judge watches its height and whether it touches the hand."""
        cfg, plan = self.cfg, self._plan
        z0 = object0[2, 3]
        lifts, touching = [], []
        q_fingers = self.robot.read().q_hands[plan.hand]
        for _ in range(max(1, int(cfg.hold_seconds / self.robot.control_dt))):
            self.loop.hand_closure[plan.hand] = closer.next(q_fingers, follow=True)
            q_fingers = self._step("hold").obs.q_hands[plan.hand]
            lifts.append(self.judge.object_pose()[2, 3] - z0)
            touching.append(self.judge.in_hand(plan.hand))
            if self.judge.fell():
                raise StageFailed("robot_fell", f"the robot fell at t = {self.robot.time:.2f} s")
        return HoldResult(float(lifts[-1]), float(min(lifts)), float(np.mean(touching)))

    def _judge_hold(self, res: GraspResult, hold: HoldResult, knocked: str) -> None:
        """Success: the object ends ≥ ``success_lift`` up, and in the hand (touching it) through the hold."""
        cfg = self.cfg
        if not self.judge.judged:
            return  # a robot without a truth to judge by: the trial ran to its end, success unknown
        if hold.in_hand_fraction == 1.0 and hold.object_lift >= cfg.success_lift:
            res.success = True
        elif knocked:
            raise StageFailed("knocked_over", knocked)
        else:
            raise StageFailed(
                "slipped",
                f"the object ended {100 * hold.object_lift:.1f} cm above its start and touched "
                f"the hand in {100 * hold.in_hand_fraction:.0f} % of the hold (success: "
                f"≥ {100 * cfg.success_lift:.0f} cm at the end, in the hand throughout)",
            )

    # ------------------------------------------------------------------ control steps
    def _step(self, phase: str) -> LoopStep:
        st = self.loop.step()
        if self.mover is not None:
            self.mover.step()
        log, hand = self.log, self._plan.hand
        log.time.append(self.robot.time)
        log.phase.append(PHASES.index(phase))
        log.palm_world.append(self.judge.palm_position(hand))
        log.object_world.append(self.judge.object_pose()[:3, 3].copy())
        log.goal_error_estimated.append(st.goal_error_est)
        log.closure.append(self.loop.hand_closure[hand])
        if self.on_step is not None:
            self.on_step(self.robot)
        return st

    def _start(self, goal: np.ndarray, phase: str, hand: Hand) -> None:
        t0 = time.perf_counter()
        try:
            self.loop.start(goal, hand)
        except HeroError as exc:
            raise StageFailed("unreachable", f"{phase}: {exc}") from None
        finally:
            key = f"plan_{phase}"
            self._timings[key] = self._timings.get(key, 0.0) + time.perf_counter() - t0

    def _palms(self, obs: Proprioception) -> dict[Hand, np.ndarray]:
        return {h: self.kinematics.T_pelvis_palm(h, obs.q)[:3, 3] for h in Hand}

    # ------------------------------------------------------------------ the world as perceived
    def _set_table(self, result: PerceptionResult, T_heading_pelvis: np.ndarray) -> None:
        """The planners' collision worlds from perception: the table box from depth, and for the way to the
        pre-grasp the object's depth points as columns on the table."""
        table = result.table.in_heading(T_heading_pelvis)
        self._table_box, self._table_height = table.box(), table.height
        self.reach_planner = ReferencePlanner(
            CollisionWorld(boxes=(self._table_box,), config=self.collision_config), self.planner_config
        )
        self.loop.planner = self.reach_planner
        self.pregrasp_planner = self._pregrasp_planner(result, T_heading_pelvis)

    def _pregrasp_planner(self, result: PerceptionResult, T_heading_pelvis: np.ndarray) -> ReferencePlanner:
        """The way to the pre-grasp avoids the object where this view sees it (the table stays as first seen)."""
        s = self.cfg.strategy
        if not s.pregrasp_avoids_object:
            return self.reach_planner
        pts = result.object_cloud.points @ T_heading_pelvis[:3, :3].T + T_heading_pelvis[:3, 3]
        columns = column_boxes(pts, self._table_height, s.object_column_cell, margin=s.object_column_margin)
        return ReferencePlanner(
            CollisionWorld(boxes=(self._table_box, *columns), config=self.collision_config), self.planner_config
        )

    def _goal_source(self, phase: str, back_off: bool = False) -> Callable[[Proprioception], GoalUpdate | None] | None:
        """Visual replanning: perceive again; when the object's points moved, choose the grasp anew for the same hand
        and give the loop the new goal of this phase (the pre-grasp or the grasp; with ``back_off``, during the
        approach, the pre-grasp the hand came from when the new grasp has one). The new grasp becomes the episode's
        only once the loop has planned toward it."""
        if not self.cfg.strategy.replan_perception:
            return None

        def source(obs: Proprioception) -> GoalUpdate | None:
            plan = self._plan
            frame = capture_frame(self.robot, self.camera_belief)
            T_heading_pelvis = self.loop.odometry.T_heading_pelvis(obs)
            try:
                result = self.pipeline.run(
                    frame, self.query, palm_positions_base=self._palms(obs), floor_height=-float(T_heading_pelvis[2, 3])
                )
            except PerceptionError:
                return None  # nothing better seen (the hand may hide the object): keep the goal
            centroid = T_heading_pelvis[:3, :3] @ result.geometry.centroid + T_heading_pelvis[:3, 3]
            if np.linalg.norm(centroid[:2] - plan.object_centroid[:2]) < self.cfg.strategy.moved_threshold:
                return None
            try:
                dex3 = self._retarget(result, plan.hand, obs)
            except NoGraspError:
                return None  # no grasp for this hand in the new view: keep the goal
            pregrasp_planner = self._pregrasp_planner(result, T_heading_pelvis)  # the object where it is now
            world = pregrasp_planner.world
            found = self._feasible_for_hand(
                result, dex3, obs, T_heading_pelvis, [], direct=not plan.dex3.pregrasp_required, pregrasp_world=world
            )
            if isinstance(found, int) and plan.dex3.pregrasp_required and self.cfg.strategy.direct_approach_fallback:
                found = self._feasible_for_hand(
                    result, dex3, obs, T_heading_pelvis, [], direct=True, pregrasp_world=world
                )
            if isinstance(found, int):
                return None

            backing_off = back_off and found.dex3.pregrasp_required and plan.dex3.pregrasp_required

            def adopted() -> None:
                self.pregrasp_planner = pregrasp_planner
                self._plan = replace(found, candidates_tried=plan.candidates_tried)
                self._retargets += 1
                self._backing_off = backing_off

            if phase == "pregrasp":
                return GoalUpdate(found.T_pregrasp, pregrasp_planner, adopted)
            # backing off, the way the hand came is clear; the object's new columns may hold the hand itself
            return GoalUpdate(plan.T_pregrasp if backing_off else found.T_grasp, None, adopted)

        return source

    # ------------------------------------------------------------------ making a grasp reachable
    def _retarget(self, result: PerceptionResult, hand: Hand, obs: Proprioception) -> Dex3Grasp:
        if hand is result.dex3.hand:
            return result.dex3
        sel = select_grasp(list(result.grasps), result.geometry, hand, self._palms(obs)[hand], self.pipeline.selection)
        return retarget_to_dex3(sel.grasp, hand, self._palms(obs)[hand], self.pipeline.retarget)

    def _feasible_grasp(
        self, result: PerceptionResult, obs: Proprioception, T_heading_pelvis: np.ndarray
    ) -> GraspPlan | str:
        """The first feasible grasp: the hand on the object's side first, then the other one
        (``other_hand_fallback``), then both without a pre-grasp (``direct_approach_fallback``); or why none is."""
        s = self.cfg.strategy
        why: list[str] = []
        first = result.dex3.hand
        hands = (first, first.other) if s.other_hand_fallback else (first,)
        tried = 0
        for direct, hand in itertools.product((False, True) if s.direct_approach_fallback else (False,), hands):
            try:
                dex3 = self._retarget(result, hand, obs)
            except NoGraspError as exc:
                why.append(f"{hand.value} hand: {exc}")
                continue
            found = self._feasible_for_hand(result, dex3, obs, T_heading_pelvis, why, direct)
            if not isinstance(found, int):
                return replace(found, candidates_tried=tried + found.candidates_tried)
            tried += found
        return "no selected grasp is reachable without collision (" + "; ".join(why) + ")"

    def _feasible_for_hand(
        self,
        result: PerceptionResult,
        dex3: Dex3Grasp,
        obs: Proprioception,
        T_heading_pelvis: np.ndarray,
        why: list[str],
        direct: bool = False,
        pregrasp_world: CollisionWorld | None = None,
    ) -> GraspPlan | int:
        """The first feasible grasp for ``dex3``'s hand, starting with ``dex3`` and going down the selection's ranking;
        else the number of candidates tried (reasons added to ``why``). ``direct``: without a pre-grasp;
        ``pregrasp_world``: the pre-grasp's collision world (default: the pre-grasp planner's)."""
        s, pipe = self.cfg.strategy, self.pipeline
        grasps, geometry = list(result.grasps), result.geometry
        palm = self._palms(obs)[dex3.hand]
        centroid = T_heading_pelvis[:3, :3] @ geometry.centroid + T_heading_pelvis[:3, 3]
        tag = f"{dex3.hand.value} hand{' (no pre-grasp)' if direct else ''}, grasp"
        k, selected = 0, dex3.grasp
        for k in range(s.max_candidates):
            if k > 0:
                grasps = [g for g in grasps if g is not selected]
                try:
                    sel = select_grasp(grasps, geometry, dex3.hand, palm, pipe.selection)
                except NoGraspError:
                    return k  # the ranking is exhausted: k candidates were tried
                dex3 = retarget_to_dex3(sel.grasp, dex3.hand, palm, pipe.retarget)
            selected = dex3.grasp  # as proposed (a steeper approach to it is a new Grasp)
            T_grasp = T_heading_pelvis @ dex3.T_base_palm
            quick = quick_reachability(dex3.hand, T_grasp)  # batched relaxed solve: a fast, sure "no"
            if not quick.reachable:
                why.append(f"{tag} {k + 1}: {quick.reason}")
                continue
            dex3, T_grasp, pitch, sol, raised = self._clear_approach(
                dex3, T_grasp, palm, obs, T_heading_pelvis, geometry.up, s.max_raise_fraction * geometry.height
            )
            if raised > 0.0:
                narrower = narrowing(
                    result.object_cloud.points,
                    dex3.grasp.closing_axis,
                    geometry.up,
                    dex3.grasp.position @ geometry.up,
                    raised,
                )
                if narrower > s.max_raise_narrowing:
                    why.append(
                        f"{tag} {k + 1}: raised {100 * raised:.1f} cm off the table its contacts would lie where the "
                        f"object is {100 * narrower:.0f} % narrower"
                    )
                    continue
            if not sol.success or self._in_collision(sol):
                why.append(
                    f"{tag} {k + 1}: "
                    + (
                        f"no IK solution within tolerance (residual {100 * sol.translation_residual:.1f} cm)"
                        if not sol.success
                        else "every IK solution collides"
                    )
                )
                continue
            T_pre = T_heading_pelvis @ dex3.T_base_pregrasp
            T_grasp[2, 3] += raised
            T_pre[2, 3] += raised
            if direct:
                dex3 = replace(dex3, pregrasp_required=False)
            if dex3.pregrasp_required:
                # the full back-off first, then nearer the grasp (a table edge or the body can be in the way)
                world = pregrasp_world or self.pregrasp_planner.world
                for fraction in s.pregrasp_fractions:
                    T_try = T_pre.copy()
                    T_try[:3, 3] = T_grasp[:3, 3] + fraction * (T_pre[:3, 3] - T_grasp[:3, 3])
                    pre = self._solve(T_try, dex3.hand, obs, T_heading_pelvis, world)
                    if pre.success and not self._in_collision(pre, world):
                        T_pre = T_try
                        break
                else:
                    why.append(f"{tag} {k + 1}: the pre-grasp has no collision-free IK solution")
                    continue
            return GraspPlan(dex3, T_grasp, T_pre, raised, pitch, k + 1, centroid)
        return k + 1

    def _in_collision(self, sol: IkSolution, world: CollisionWorld | None = None) -> bool:
        return (world or self.reach_planner.world).in_collision(sol.q_body, sol.T_heading_pelvis)

    def _solve(
        self,
        T_grasp: np.ndarray,
        hand: Hand,
        obs: Proprioception,
        T_heading_pelvis: np.ndarray,
        world: CollisionWorld | None = None,
    ) -> IkSolution:
        """Whole-body IK for a palm goal, free of collision in ``world`` (default: the reach planner's)."""
        return self.loop.ik.solve(
            T_grasp,
            hand,
            obs.q,
            T_heading_pelvis,
            waist=self.cfg.loop.waist,
            accept=lambda s: not self._in_collision(s, world),
        )

    def _table_rise(self, sol: IkSolution) -> float:
        """How far (m) the hand of an IK solution must rise to keep its clearance from the obstacles (0: clear)."""
        hits = [
            h
            for h in self.reach_planner.world.contacts(sol.q_body, sol.T_heading_pelvis)
            if h.geom1.startswith("obstacle") or h.geom2.startswith("obstacle")
        ]
        return max(h.clearance - h.distance for h in hits) + self.cfg.strategy.raise_margin if hits else 0.0

    def _clear_approach(
        self,
        dex3: Dex3Grasp,
        T_grasp: np.ndarray,
        palm: np.ndarray,
        obs: Proprioception,
        T_heading_pelvis: np.ndarray,
        up_base: np.ndarray,
        max_raise: float,
    ) -> tuple[Dex3Grasp, np.ndarray, float, IkSolution, float]:
        """(Dex-3 grasp, T_heading_grasp, extra pitch in rad, its IK solution, raise in m) of a grasp whose hand keeps
        its clearance from the table: the grasp as selected when it does, else the first steeper approach to the same
        contacts that does, else whichever of them needs the least raise (the contacts stay nearest where perception
        put them; a round object gripped above its equator is pressed down and out of the hand)."""
        s = self._solve(T_grasp, dex3.hand, obs, T_heading_pelvis)
        if not s.success or self._table_rise(s) == 0.0:
            return dex3, T_grasp, 0.0, s, 0.0
        tries = [(dex3, T_grasp, 0.0, s)]
        for pitch in self.cfg.strategy.pitches:
            d = retarget_to_dex3(dex3.grasp.pitched_down(pitch, up_base), dex3.hand, palm, self.pipeline.retarget)
            T = T_heading_pelvis @ d.T_base_palm
            s = self._solve(T, d.hand, obs, T_heading_pelvis)
            if s.success and not self._in_collision(s) and self._table_rise(s) == 0.0:
                return d, T, pitch, s, 0.0
            if s.success:
                tries.append((d, T, pitch, s))
        raised = [
            (d, T, pitch, *self._clear_of_table(T, d.hand, obs, T_heading_pelvis, max_raise, s))
            for d, T, pitch, s in tries
        ]
        cleared = [r for r in raised if r[3].success and not self._in_collision(r[3])]
        return min(cleared, key=lambda r: r[4]) if cleared else raised[0]

    def _clear_of_table(
        self,
        T_grasp: np.ndarray,
        hand: Hand,
        obs: Proprioception,
        T_heading_pelvis: np.ndarray,
        max_raise: float,
        first: IkSolution | None = None,
    ) -> tuple[IkSolution, float]:
        """(IK solution, height in m to raise the palm by) so that the hand keeps its clearance from the obstacles at
        the grasp; the raise is capped at ``max_raise``. ``first``: the solution at ``T_grasp`` when the caller has
        it (the IK is deterministic)."""
        raised = 0.0
        T = T_grasp.copy()
        for i in range(5):
            sol = first if i == 0 and first is not None else self._solve(T, hand, obs, T_heading_pelvis)
            if not sol.success:
                return sol, raised
            need = self._table_rise(sol)
            if need == 0.0 or raised + need > max_raise:
                return sol, raised
            raised += need
            T[2, 3] += need
        return sol, raised
