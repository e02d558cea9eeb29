"""One open-vocabulary grasp episode in simulation (paper §4, appendix): perceive → reach → close → lift → hold.

The robot looks at the table with its head camera, the perception pipeline turns the language query into a
Dex-3 palm target (and a pre-grasp where the hand would otherwise sweep through the object), the HERO loop
reaches it, the hand closes once the palm is within δ of the grasp, the palm lifts straight up and holds.
Perception and control see only the rendered image, the encoders and the IMU; the judge reads the
simulator's true object and robot poses. Every failure gets one reason from :data:`FAILURES`.
"""

from __future__ import annotations

import itertools
import time
from collections import deque
from dataclasses import asdict, dataclass, field, replace
from typing import Callable

import numpy as np

from hero.control.fingers import FingerCloseConfig, FingerCloser
from hero.control.loop import HeroLoop, LoopConfig, LoopStep
from hero.errors import HeroError, InvalidInputError, NoGraspError, NoMatchError, PerceptionError
from hero.geometry import make_pose, rotation_angle
from hero.kinematics.batched_ik import quick_reachability
from hero.kinematics.fk import Kinematics
from hero.kinematics.ik import IkConfig
from hero.perception.detector import check_query
from hero.perception.pipeline import PerceptionPipeline, PerceptionResult
from hero.perception.retarget import retarget_to_dex3
from hero.perception.selection import select_grasp
from hero.planning.collision import CollisionConfig, CollisionWorld, column_boxes
from hero.planning.planner import PlannerConfig, ReferencePlanner
from hero.robot.g1 import Hand
from hero.sim import Plant, PlantConfig
from hero.sim.camera import HeadCamera, HeadCameraConfig, RGBDFrame
from hero.sim.grasp_scenes import GraspSetup, make_setup
from hero.sim.objects import BODY_PREFIX, get_object
from hero.geometry.rotations import matrix_from_quat
from hero.tasks.reach import SENSOR_NOISE, make_hero_loop

FAILURES = ("no_match", "no_grasp", "unreachable", "not_reached", "knocked_over", "slipped", "robot_fell")
LIFT_FRACTIONS = (1.0, 0.75, 0.6)  # of the lift height, tried in turn (each still above the success lift)
LIFT_OUTWARD = (0.0, 0.04)  # m, sideways away from the body, tried in turn
MAX_GRASP_CANDIDATES = 6  # ranked grasps tried before "unreachable" (ours)
# when no grasp is reachable with the hand on the object's side (appendix: the hand is chosen by the side),
# the other hand is tried (ours: on the 0.87 m kitchen table every right-hand solution for the spam can put the
# upper arm against the torso)
OTHER_HAND_FALLBACK = True
PREGRASP_FRACTIONS = (1.0, 0.5)  # of the retargeted pre-grasp back-off, tried in turn (ours)
# when no ranked grasp of either hand has a collision-free pre-grasp, they are tried again straight from where
# the hand is, without one (ours: the pre-grasp is always visited, RetargetConfig.pregrasp_angle_deg)
DIRECT_APPROACH_FALLBACK = True
# m between the hand and the table while grasping, and above that when a grasp is raised off the table
# (tracking error). Ours; reaching keeps 2 cm. With 5 mm + 5 mm, 41 of 222 wbc bench trials (seeds 0–5) raised
# the grasp, by up to 2.4 cm, and 7 of them failed; with 2 mm + 3 mm, 36 were raised and 2 failed (201 → 203)
GRASP_HAND_CLEARANCE = 0.002
GRASP_RAISE_MARGIN = 0.003
# a grasp whose hand would come nearer the table than its clearance is first approached more steeply — the
# same jaw contacts, the palm higher behind them — at these extra downward pitches, and raised only when none
# clears (ours: raising a level grasp on an apple put the fingers above its equator, which pressed it out).
# A 30° step was dropped: the trials that took it failed in every bench run (0 of 5; 15° and 45°: 22 of 22)
GRASP_PITCHES = tuple(np.deg2rad(a) for a in (15.0, 45.0))
# the reach planner also tries a straight palm line (PlannerConfig.palm_line_steps) before its lift detours:
# from the pre-grasp, the joint-space segment to the grasp bowed the fingers into the table top (ours; the
# wbc grasp bench: 99 → 102 of 111)
GRASP_PALM_LINE_STEPS = 8
# rad: the grasp IK keeps each shoulder rolled at least this far outwards (IkConfig.min_shoulder_abduction);
# without it most "unreachable" grasps had every IK solution's upper arm within 1 cm of the torso (ours)
GRASP_SHOULDER_ABDUCTION = 0.08
# the way to the pre-grasp also avoids the object, as perception sees it (its depth points as columns standing
# on the table, planning.collision.column_boxes); the final approach from the pre-grasp does not (ours: the
# hand came to rest on a helicopter's rotor on its way to the pre-grasp)
PREGRASP_AVOIDS_OBJECT = True
OBJECT_COLUMN_CELL = 0.03  # m
# m the columns grow sideways and upwards: the hand's 2 mm obstacle clearance holds for the plan, not for the
# tracked hand (ours: a middle finger planned 2 mm over a standing book's top caught it and toppled it)
OBJECT_COLUMN_MARGIN = 0.015
PHASES = ("perceive", "pregrasp", "approach", "close", "lift", "hold", "done")


@dataclass(frozen=True)
class GraspConfig:
    """One grasp trial: the scene and query, the controller, and the timing of each phase (SI units)."""

    scene: str = "standard"
    query: str | None = None  # None: the scene's own query
    object: str | None = None  # the object on the standard / short table (default: the coke can)
    table_height: float | None = None  # None: the scene's table
    controller: str = "wbc"
    seed: int = 0
    # the paper's loop, except that a due replan is skipped while the settled palm is within δ of its goal
    # (LoopConfig.replan_only_beyond, ours): the replans at the grasp trigger and at the end of the lift
    # restarted a reference under the closing / loaded hand (bench: the orange mug of office seed 2 is now held)
    loop: LoopConfig = field(default_factory=lambda: LoopConfig(replan_only_beyond=LoopConfig.grasp_threshold))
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
    hold_seconds: float = 2.5  # issue 3: hold for more than 2 s
    success_lift: float = 0.05  # m: issue 3 success, the object ends ≥ 5 cm above its start, in the hand
    knock_over_shift: float = 0.04  # m: object moved this far (or tilted as far) before the hand closed
    knock_over_tilt: float = float(np.deg2rad(30.0))
    sensor_noise: bool = False
    control_delay_steps: int = 0

    def __post_init__(self) -> None:
        if self.query is not None:
            check_query(self.query)
        if self.stall_trigger_distance is not None and not (
                self.loop.grasp_threshold < self.stall_trigger_distance <= 0.1):
            raise InvalidInputError(f"stall trigger distance must lie in (δ = {self.loop.grasp_threshold} m, 0.1] m "
                                    f"or be None, got {self.stall_trigger_distance}")
        if not (0.0 < self.stall_seconds <= 10.0 and 0.0 <= self.stall_progress <= 0.05):
            raise InvalidInputError("stall seconds must lie in (0, 10] s and stall progress in [0, 0.05] m")
        for name in ("pregrasp_timeout", "approach_timeout", "close_seconds", "lift_settle_seconds",
                     "hold_seconds"):
            v = getattr(self, name)
            if not (np.isfinite(v) and 0.0 <= v <= 120.0):
                raise InvalidInputError(f"{name} must lie in [0, 120] s, got {v}")
        if not (np.isfinite(self.lift_height) and 0.05 <= self.lift_height <= 0.4):
            raise InvalidInputError(f"lift height must lie in [0.05, 0.4] m, got {self.lift_height}")
        if not 0.0 < self.success_lift < self.lift_height:
            raise InvalidInputError(f"success lift must lie in (0, lift height), got {self.success_lift}")
        from hero.control.registry import TRACKERS

        if self.controller not in TRACKERS:
            raise InvalidInputError(f"controller must be one of {TRACKERS}, got {self.controller!r}")
        if not 0 <= self.control_delay_steps <= 2:
            raise InvalidInputError(f"control delay must be 0, 1 or 2 steps, got {self.control_delay_steps}")


@dataclass
class GraspResult:
    """What happened, for the summary and the benchmark."""

    scene: str
    query: str
    target: str  # the object the query names (ground truth)
    success: bool = False
    failure_reason: str | None = None  # one of FAILURES
    failure_detail: str = ""
    detected: str | None = None  # the object perception chose
    hand: str | None = None
    grasp_pose_base: list | None = None  # T_base_palm the loop reached for (retargeted, raised clear of the table)
    pregrasp_required: bool = False
    grasp_raised_m: float = 0.0  # the palm target raised this much to clear the table top
    grasp_pitch_deg: float = 0.0  # the grasp approached this much more steeply to clear the table top
    grasp_candidates_tried: int = 0  # ranked grasps checked until one was reachable without collision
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
        np.savez_compressed(path, time=np.array(self.time), phase=np.array(self.phase, dtype=np.int8),
                            palm_world=np.array(self.palm_world).reshape(-1, 3),
                            object_world=np.array(self.object_world).reshape(-1, 3),
                            goal_error_estimated=np.array(self.goal_error_estimated),
                            closure=np.array(self.closure), phases=np.array(PHASES))


class GraspEpisode:
    """Builds the scene (table, objects, head camera), the plant, the perception pipeline and the HERO loop."""

    def __init__(self, cfg: GraspConfig, pipeline: PerceptionPipeline | None = None, setup: GraspSetup | None = None):
        self.cfg = cfg
        self.setup = setup or make_setup(cfg.scene, seed=cfg.seed, target=cfg.object, table_height=cfg.table_height)
        self.query = check_query(cfg.query or self.setup.query)
        self.camera_cfg = HeadCameraConfig()
        noise = SENSOR_NOISE if cfg.sensor_noise else {}
        self.plant = Plant(PlantConfig(scene=self.setup.scene_config(self.camera_cfg), seed=cfg.seed,
                                       control_delay_steps=cfg.control_delay_steps, **noise))
        self.kinematics = Kinematics()
        tables = (self.setup.table,)
        self.loop: HeroLoop = make_hero_loop(self.plant, cfg.controller, tables, cfg.loop, kinematics=self.kinematics,
                                             collision=CollisionConfig(hand_obstacle_clearance=GRASP_HAND_CLEARANCE),
                                             planner=PlannerConfig(palm_line_steps=GRASP_PALM_LINE_STEPS),
                                             ik=IkConfig(min_shoulder_abduction=GRASP_SHOULDER_ABDUCTION))
        self.reach_planner = self.loop.planner
        self.pregrasp_planner = self.reach_planner  # with the perceived object, once it is seen (run)
        # Lifting starts with the fingers around an object on the table top, inside the table clearance the
        # reach planner keeps; the straight-up lift is planned against self-collision only.
        self.lift_planner = ReferencePlanner(CollisionWorld(), PlannerConfig())
        self.pipeline = pipeline or PerceptionPipeline.simulator_default(self.plant.model)
        t = time.perf_counter()
        self.pipeline.warm_up()  # model loading is not part of the per-query perception time
        self.model_load_seconds = time.perf_counter() - t
        self._object_body = self.plant.model.body(BODY_PREFIX + self.setup.target).id
        m = self.plant.model
        self._hand_bodies = {h: np.array([b for b in range(m.nbody) if m.body(b).name.startswith(f"{h.value}_hand")
                                          or m.body(b).name == f"{h.value}_wrist_yaw_link"]) for h in Hand}
        self._round = all(p.kind in ("sphere", "ellipsoid") for p in get_object(self.setup.target).parts)

    # ------------------------------------------------------------------ sensing
    def capture(self, camera: HeadCamera) -> RGBDFrame:
        """An RGB-D frame whose extrinsic comes from the encoders (nominal FK to the torso, then the mount)
        and whose up direction comes from the IMU: what a real G1 would know."""
        obs = self.plant.read()
        T_base_camera = self.kinematics.T_pelvis_body(self.camera_cfg.parent_body, obs.q) @ self.camera_cfg.T
        up_base = matrix_from_quat(obs.quat_imu).T @ np.array([0.0, 0.0, 1.0])
        return camera.capture(self.plant.data, T_base_camera=T_base_camera, up_base=up_base)

    def object_pose(self) -> np.ndarray:
        """T_world_object of the target (judging only)."""
        d = self.plant.data
        return make_pose(d.xmat[self._object_body].reshape(3, 3), d.xpos[self._object_body].copy())

    # ------------------------------------------------------------------ episode
    def run(self, on_step: Callable[[Plant], None] | None = None,
            on_phase: Callable[[str, dict], None] | None = None) -> tuple[GraspResult, GraspLog, PerceptionResult | None, RGBDFrame]:
        """The whole trial. ``on_step`` is called after every control step (video), ``on_phase`` when a phase
        ends with what it measured (the CLI prints it)."""
        cfg, plant, loop = self.cfg, self.plant, self.loop
        wall0 = time.perf_counter()
        res = GraspResult(scene=self.setup.name, query=self.query, target=self.setup.target,
                          setup=self.setup.describe())
        log = GraspLog()
        res.timings_s["model_load"] = self.model_load_seconds
        note = on_phase or (lambda name, info: None)

        with HeadCamera(plant.model, self.camera_cfg) as camera:
            frame = self.capture(camera)
        try:
            obs = plant.read()
            palms = {h: self.kinematics.T_pelvis_palm(h, obs.q)[:3, 3] for h in Hand}
            perception = self.pipeline.run(frame, self.query, palm_positions_base=palms)
        except NoMatchError as exc:
            return self._fail(res, "no_match", str(exc), wall0), log, None, frame
        except NoGraspError as exc:
            return self._fail(res, "no_grasp", str(exc), wall0), log, None, frame
        except PerceptionError as exc:
            return self._fail(res, "no_grasp", str(exc), wall0), log, None, frame
        res.timings_s.update({f"perception_{k}": v for k, v in perception.timings.items()})
        res.timings_s["perception_total"] = perception.perception_time
        dex3 = perception.dex3
        hand = dex3.hand
        res.detected, res.hand = perception.detection.label, hand.value
        note("perceive", {"object": res.detected, "hand": hand.value, "seconds": perception.perception_time,
                          "timings": perception.timings})

        # goals in the heading frame (fixed in the world while the robot balances); the selected grasp is
        # checked before anything moves, and the next-best one is taken when its grasp or pre-grasp has no
        # collision-free whole-body solution
        obs = plant.read()
        loop.odometry.reset(obs)
        T_heading_pelvis = loop.odometry.T_heading_pelvis(obs)
        t = time.perf_counter()
        if PREGRASP_AVOIDS_OBJECT:
            self.pregrasp_planner = self._object_aware_planner(perception, T_heading_pelvis)
        choice = self._feasible_grasp(perception, palms, obs, T_heading_pelvis)
        res.timings_s["ik_check"] = time.perf_counter() - t
        if isinstance(choice, str):
            return self._fail(res, "unreachable", choice + "; the robot did not move", wall0), log, perception, frame
        dex3, T_grasp, T_pre, raised, pitch, res.grasp_candidates_tried = choice
        hand = dex3.hand
        res.hand = hand.value
        res.pregrasp_required = bool(dex3.pregrasp_required)
        res.grasp_raised_m = raised
        res.grasp_pitch_deg = float(np.rad2deg(pitch))
        res.grasp_pose_base = np.round(np.linalg.inv(T_heading_pelvis) @ T_grasp, 6).tolist()
        object0 = self.object_pose()

        def step(phase: str) -> LoopStep:
            st = loop.step()
            log.time.append(plant.time)
            log.phase.append(PHASES.index(phase))
            log.palm_world.append(plant.true_palm_pose(hand)[:3, 3].copy())
            log.object_world.append(self.object_pose()[:3, 3].copy())
            log.goal_error_estimated.append(st.goal_error_est)
            log.closure.append(loop.hand_closure[hand])
            if on_step is not None:
                on_step(plant)
            return st

        def start(goal: np.ndarray, phase: str) -> bool:
            t0 = time.perf_counter()
            try:
                loop.start(goal, hand)
            except HeroError as exc:
                self._fail(res, "unreachable", f"{phase}: {exc}", wall0)
                return False
            finally:
                res.timings_s[f"plan_{phase}"] = time.perf_counter() - t0
            return True

        dt = plant.control_dt
        # 1. pre-grasp, when the hand would otherwise sweep through the object
        if dex3.pregrasp_required:
            loop.planner = self.pregrasp_planner
            try:
                if not start(T_pre, "pregrasp"):
                    return self._finish(res, wall0), log, perception, frame
                for _ in range(int(cfg.pregrasp_timeout / dt)):
                    st = step("pregrasp")
                    if plant.fell():
                        break
                    if loop.reference_ended and st.goal_error_est <= cfg.pregrasp_tolerance:
                        break
            finally:
                loop.planner = self.reach_planner
            note("pregrasp", {"seconds": plant.time})
        # 2. approach until the grasp trigger (|ΔE| ≤ δ at the end of the reference)
        if not plant.fell():
            if not start(T_grasp, "approach"):
                return self._finish(res, wall0), log, perception, frame
            triggered = False
            n_stall = max(1, int(round(cfg.stall_seconds / dt)))
            errors: deque[float] = deque(maxlen=n_stall + 1)  # the estimated goal error over the stall window
            for _ in range(int(cfg.approach_timeout / dt)):
                st = step("approach")
                if plant.fell():
                    break
                if st.grasp_triggered:
                    triggered, res.grasp_trigger = True, "delta"
                    break
                errors.append(st.goal_error_est)
                if (cfg.stall_trigger_distance is not None and loop.reference_ended
                        and len(errors) > n_stall and errors[-1] <= cfg.stall_trigger_distance
                        and errors[0] - errors[-1] < cfg.stall_progress):
                    triggered, res.grasp_trigger = True, "stall"
                    break
            if not triggered and not plant.fell():
                err = float(log.goal_error_estimated[-1]) if log.goal_error_estimated else float("nan")
                self._fail(res, "not_reached", f"the palm never came within δ = {100 * cfg.loop.grasp_threshold:.1f} cm "
                                               f"of the grasp in {cfg.approach_timeout:.0f} s (last estimate {100 * err:.1f} cm)", wall0)
        if res.failure_reason is None and not plant.fell():
            T_palm = plant.true_palm_pose(hand)
            res.translation_error_cm = 100.0 * float(np.linalg.norm(T_palm[:3, 3] - T_grasp[:3, 3]))
            res.rotation_error_deg = float(np.rad2deg(rotation_angle(T_grasp[:3, :3].T @ T_palm[:3, :3])))
            note("approach", {"seconds": plant.time, "translation_error_cm": res.translation_error_cm,
                              "trigger": res.grasp_trigger})
            knocked = self._knocked(object0)
            # 3. close the fingers while holding the grasp
            n_close = max(1, int(cfg.close_seconds / dt))
            closer = FingerCloser(hand, dex3.closure, max(1, int(0.75 * n_close)), cfg.fingers)
            q_fingers = st.obs.q_hands[hand]
            for _ in range(n_close):
                loop.hand_closure[hand] = closer.next(q_fingers)
                q_fingers = step("close").obs.q_hands[hand]
                if plant.fell():
                    break
            # 4. lift straight up, against self-collision only (the reach planner is back after the hold)
            if not plant.fell():
                loop.planner = self.lift_planner
                ok = False
                # the full lift first; a lower one when the arm cannot rise that far without collision
                # (or one moved outwards, which takes the upper arm off the torso)
                for outward, fraction in itertools.product(LIFT_OUTWARD, LIFT_FRACTIONS):
                    T_lift = T_grasp.copy()
                    T_lift[2, 3] += fraction * cfg.lift_height
                    T_lift[1, 3] += outward * hand.sign
                    ok = start(T_lift, "lift")
                    if ok:
                        res.failure_reason, res.failure_detail = None, ""  # a lower lift succeeded
                        res.lift_planned_m = fraction * cfg.lift_height
                        break
                if ok:
                    n_lift = len(loop.trajectory) + int(cfg.lift_settle_seconds / dt)
                    for _ in range(n_lift):
                        loop.hand_closure[hand] = closer.next(q_fingers, follow=True)
                        q_fingers = step("lift").obs.q_hands[hand]
                        if plant.fell():
                            break
                    # 5. hold
                    z0 = object0[2, 3]
                    lifts, touching = [], []
                    for _ in range(int(cfg.hold_seconds / dt)):
                        loop.hand_closure[hand] = closer.next(q_fingers, follow=True)
                        q_fingers = step("hold").obs.q_hands[hand]
                        lifts.append(self.object_pose()[2, 3] - z0)
                        touching.append(self._in_hand(hand))
                        if plant.fell():
                            break
                    if lifts:
                        res.object_lift_m = float(lifts[-1])
                        res.min_hold_lift_m = float(min(lifts))
                        res.hold_in_hand_fraction = float(np.mean(touching))
                    note("hold", {"seconds": plant.time, "object_lift_m": res.object_lift_m})
                    if not plant.fell():
                        # success (issue 3): ends ≥ 5 cm up, and in the hand (touching it) through the hold
                        held = bool(touching) and all(touching)
                        if held and res.object_lift_m >= cfg.success_lift:
                            res.success = True
                        elif knocked:
                            self._fail(res, "knocked_over", knocked, wall0)
                        else:
                            self._fail(res, "slipped", f"the object ended {100 * (res.object_lift_m or 0):.1f} cm above "
                                                       f"its start and touched the hand in "
                                                       f"{100 * (res.hold_in_hand_fraction or 0):.0f} % of the hold "
                                                       f"(success: ≥ {100 * cfg.success_lift:.0f} cm at the end, in "
                                                       f"the hand throughout)", wall0)
        loop.planner = self.reach_planner
        if plant.fell():
            res.success = False
            self._fail(res, "robot_fell", f"the robot fell at t = {plant.time:.2f} s", wall0, override=True)
        return self._finish(res, wall0), log, perception, frame

    def _feasible_grasp(self, perception: PerceptionResult, palms: dict, obs, T_heading_pelvis: np.ndarray):
        """(Dex-3 grasp, T_heading_grasp, T_heading_pregrasp, raise, extra pitch, candidates tried) of the
        best-ranked grasp whose grasp and pre-grasp have collision-free IK solutions, or why none has. The hand
        on the object's side is tried first, then the other one (``OTHER_HAND_FALLBACK``), then both without a
        pre-grasp (``DIRECT_APPROACH_FALLBACK``)."""
        why: list[str] = []
        first = perception.dex3.hand
        hands = (first, first.other) if OTHER_HAND_FALLBACK else (first,)
        tried = 0
        for direct, hand in itertools.product((False, True) if DIRECT_APPROACH_FALLBACK else (False,), hands):
            if hand is first:
                dex3 = perception.dex3
            else:
                try:
                    sel = select_grasp(list(perception.grasps), perception.geometry, hand, palms[hand],
                                       self.pipeline.selection)
                except NoGraspError as exc:
                    why.append(f"{hand.value} hand: {exc}")
                    continue
                dex3 = retarget_to_dex3(sel.grasp, hand, palms[hand], self.pipeline.retarget)
            found = self._feasible_for_hand(perception, dex3, palms, obs, T_heading_pelvis, why, direct)
            if not isinstance(found, int):
                dex3, T_grasp, T_pre, raised, pitch, k = found
                return dex3, T_grasp, T_pre, raised, pitch, tried + k
            tried += found
        return "no selected grasp is reachable without collision (" + "; ".join(why) + ")"

    def _feasible_for_hand(self, perception: PerceptionResult, dex3, palms: dict, obs, T_heading_pelvis: np.ndarray,
                           why: list[str], direct: bool = False):
        """The first feasible grasp for ``dex3``'s hand, starting with ``dex3`` and going down the selection's
        ranking, as in :meth:`_feasible_grasp`; else the number of candidates tried (reasons added to ``why``).
        ``direct``: without a pre-grasp."""
        pipe, grasps, geometry = self.pipeline, list(perception.grasps), perception.geometry
        tag = f"{dex3.hand.value} hand{' (no pre-grasp)' if direct else ''}, grasp"
        k, selected = 0, dex3.grasp
        for k in range(MAX_GRASP_CANDIDATES):
            if k > 0:
                grasps = [g for g in grasps if g is not selected]
                try:
                    sel = select_grasp(grasps, geometry, dex3.hand, palms[dex3.hand], pipe.selection)
                except NoGraspError:
                    return k  # the ranking is exhausted: k candidates were tried
                dex3 = retarget_to_dex3(sel.grasp, dex3.hand, palms[dex3.hand], pipe.retarget)
            selected = dex3.grasp  # as proposed (a steeper approach to it is a new Grasp)
            T_grasp = T_heading_pelvis @ dex3.T_base_palm
            T_pre = T_heading_pelvis @ dex3.T_base_pregrasp
            quick = quick_reachability(dex3.hand, T_grasp)  # batched relaxed solve: a fast, sure "no"
            if not quick.reachable:
                why.append(f"{tag} {k + 1}: {quick.reason}")
                continue
            dex3, T_grasp, pitch, sol = self._steeper_if_near_table(dex3, T_grasp, palms, obs, T_heading_pelvis,
                                                                    geometry.up)
            sol, raised = self._clear_of_table(T_grasp, dex3.hand, obs, T_heading_pelvis, 0.5 * geometry.height, sol)
            if not sol.success or self._in_collision(sol):
                why.append(f"{tag} {k + 1}: " + ("no IK solution within tolerance (residual "
                           f"{100 * sol.translation_residual:.1f} cm)" if not sol.success else "every IK solution collides"))
                continue
            T_pre = T_heading_pelvis @ dex3.T_base_pregrasp
            T_grasp[2, 3] += raised
            T_pre[2, 3] += raised
            if direct:
                dex3 = replace(dex3, pregrasp_required=False)
            if dex3.pregrasp_required:
                # the full back-off first, then nearer the grasp (a table edge or the body can be in the way)
                world = self.pregrasp_planner.world
                for fraction in PREGRASP_FRACTIONS:
                    T_try = T_pre.copy()
                    T_try[:3, 3] = T_grasp[:3, 3] + fraction * (T_pre[:3, 3] - T_grasp[:3, 3])
                    pre = self._solve(T_try, dex3.hand, obs, T_heading_pelvis, world)
                    if pre.success and not self._in_collision(pre, world):
                        T_pre = T_try
                        break
                else:
                    why.append(f"{tag} {k + 1}: the pre-grasp has no collision-free IK solution")
                    continue
            return dex3, T_grasp, T_pre, raised, pitch, k + 1
        return k + 1

    def _object_aware_planner(self, perception: PerceptionResult, T_heading_pelvis: np.ndarray) -> ReferencePlanner:
        """The reach planner's world plus the perceived object (its depth points as columns on the table)."""
        pts = perception.object_cloud.points @ T_heading_pelvis[:3, :3].T + T_heading_pelvis[:3, 3]
        boxes = column_boxes(pts, self.setup.table.height, OBJECT_COLUMN_CELL, margin=OBJECT_COLUMN_MARGIN)
        world = CollisionWorld(tables=(self.setup.table,), boxes=boxes, config=self.reach_planner.world.config)
        return ReferencePlanner(world, self.reach_planner.config)

    def _in_collision(self, sol, world: CollisionWorld | None = None) -> bool:
        return (world or self.reach_planner.world).in_collision(sol.q_body, sol.T_heading_pelvis)

    def _solve(self, T_grasp: np.ndarray, hand: Hand, obs, T_heading_pelvis: np.ndarray,
               world: CollisionWorld | None = None):
        """Whole-body IK for a palm goal, free of collision in ``world`` (default: the reach planner's)."""
        return self.loop.ik.solve(T_grasp, hand, obs.q, T_heading_pelvis, waist=self.cfg.loop.waist,
                                  accept=lambda s: not self._in_collision(s, world))

    def _table_rise(self, sol) -> float:
        """How far (m) the hand of an IK solution must rise to keep its clearance from the obstacles (0: clear)."""
        hits = [h for h in self.reach_planner.world.contacts(sol.q_body, sol.T_heading_pelvis)
                if h.geom1.startswith("obstacle") or h.geom2.startswith("obstacle")]
        return max(h.clearance - h.distance for h in hits) + GRASP_RAISE_MARGIN if hits else 0.0

    def _steeper_if_near_table(self, dex3, T_grasp: np.ndarray, palms: dict, obs, T_heading_pelvis: np.ndarray,
                               up_base: np.ndarray):
        """(Dex-3 grasp, T_heading_grasp, extra pitch in rad, its IK solution): the grasp as selected when its
        hand clears the table, else the first of ``GRASP_PITCHES`` steeper approaches to the same contacts whose
        does."""
        sol = self._solve(T_grasp, dex3.hand, obs, T_heading_pelvis)
        if not sol.success or self._table_rise(sol) == 0.0:
            return dex3, T_grasp, 0.0, sol
        for pitch in GRASP_PITCHES:
            d = retarget_to_dex3(dex3.grasp.pitched_down(pitch, up_base), dex3.hand, palms[dex3.hand],
                                 self.pipeline.retarget)
            T = T_heading_pelvis @ d.T_base_palm
            s = self._solve(T, d.hand, obs, T_heading_pelvis)
            if s.success and not self._in_collision(s) and self._table_rise(s) == 0.0:
                return d, T, pitch, s
        return dex3, T_grasp, 0.0, sol

    def _clear_of_table(self, T_grasp: np.ndarray, hand: Hand, obs, T_heading_pelvis: np.ndarray, max_raise: float,
                        first=None):
        """(IK solution, height in m to raise the palm by) so that the hand keeps its clearance from the
        obstacles at the grasp; the raise is capped at ``max_raise``. ``first``: the solution at ``T_grasp``
        when the caller has it (the IK is deterministic)."""
        raised = 0.0
        T = T_grasp.copy()
        for i in range(5):
            sol = first if i == 0 and first is not None else self._solve(T, hand, obs, T_heading_pelvis)
            if not sol.success:
                return sol, raised
            need = self._table_rise(sol)
            if need == 0.0:
                return sol, raised
            if raised + need > max_raise:
                return sol, raised
            raised += need
            T[2, 3] += need
        return sol, raised

    # ------------------------------------------------------------------ judging
    def _in_hand(self, hand: Hand) -> bool:
        """Whether the target touches the hand (palm, fingers) now (judging only: simulator contacts)."""
        d = self.plant.data
        bodies = d.contact.geom[: d.ncon]
        if not len(bodies):
            return False
        b = self.plant.model.geom_bodyid[bodies]
        other = np.where(b[:, 0] == self._object_body, b[:, 1], np.where(b[:, 1] == self._object_body, b[:, 0], -1))
        return bool(np.isin(other, self._hand_bodies[hand]).any())

    def _knocked(self, object0: np.ndarray) -> str:
        """Why the object counts as knocked over before the hand closed, or ''."""
        T = self.object_pose()
        shift = float(np.linalg.norm(T[:2, 3] - object0[:2, 3]))
        tilt = float(np.arccos(np.clip(T[:3, 2] @ object0[:3, 2], -1.0, 1.0)))  # of its up axis
        if self._round:
            tilt = 0.0  # a sphere that rolls has not fallen over
        if shift > self.cfg.knock_over_shift or tilt > self.cfg.knock_over_tilt:
            return (f"the object moved {100 * shift:.1f} cm and tilted {np.rad2deg(tilt):.0f}° before the hand "
                    f"closed")
        return ""

    def _fail(self, res: GraspResult, reason: str, detail: str, wall0: float, override: bool = False) -> GraspResult:
        if reason not in FAILURES:
            raise ValueError(f"unknown failure reason {reason!r}")
        if res.failure_reason is None or override:
            res.failure_reason, res.failure_detail = reason, detail
        res.success = False
        return self._finish(res, wall0)

    def _finish(self, res: GraspResult, wall0: float) -> GraspResult:
        res.fell = self.plant.fell()
        res.timings_s["episode_wall"] = time.perf_counter() - wall0
        res.timings_s["simulated"] = self.plant.time
        return res
