"""Judging against the simulator's truth: the one place tasks read what the robot cannot know.

A reach is judged by the true palm pose against the goal placed in the true heading frame of the start; a grasp by
the true object pose and the simulator's contacts. The robot-side parts of a task never call into this module's
readers for decisions: they only hand the judge what to compare against and log what it returns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hero.geometry import pose_error
from hero.robot.g1 import Hand
from hero.sim.objects import BODY_PREFIX, get_object


@dataclass(frozen=True)
class ReachSample:
    """The truth at one control step of a reach."""

    translation_error: float  # m, true palm vs goal
    rotation_error: float  # rad
    q: np.ndarray  # (29,) true joint angles
    palm_world: np.ndarray  # (3,)
    pelvis_world: np.ndarray  # (3,)
    fell: bool
    pelvis_height: float  # m


class ReachJudge:
    """The goal of a reach in the world, from where it was given (see :meth:`world_goal`), and the true palm's
    error against it."""

    def __init__(self, plant, hand: Hand):
        self.truth = truth = plant.privileged
        self.hand = hand
        self.T_world_heading0 = truth.heading_frame()
        self.T_world_pelvis0 = truth.pelvis_pose()
        self.T_world_goal: np.ndarray | None = None

    def world_goal(self, T_goal: np.ndarray, frame: str) -> np.ndarray:
        """The goal in the world: given in the true heading frame of the start ("heading", the paper's robot
        frame), the true pelvis frame of the start ("pelvis") or the world itself ("world")."""
        T = np.asarray(T_goal, float)
        self.T_world_goal = {"heading": self.T_world_heading0 @ T, "pelvis": self.T_world_pelvis0 @ T, "world": T}[
            frame
        ]
        return self.T_world_goal

    def world_point(self, p_heading: np.ndarray) -> np.ndarray:
        """A point given in the true heading frame of the start, in the world (a reference placed where the episode
        started)."""
        T = self.T_world_heading0
        return T[:3, :3] @ np.asarray(p_heading, float) + T[:3, 3]

    def heading_goal_of_world_goal(self, T_world_goal: np.ndarray) -> np.ndarray:
        """A world-frame goal in the start's heading frame: the simulator operator's conversion of a goal given in
        the simulator's world (a real robot is given its goals in its own frame)."""
        return np.linalg.inv(self.T_world_heading0) @ T_world_goal

    def sample(self) -> ReachSample:
        t = self.truth
        T_palm = t.palm_pose(self.hand)
        te, re = pose_error(T_palm, self.T_world_goal)
        pelvis = t.pelvis_pose()[:3, 3]
        return ReachSample(te, re, t.body_joints(), T_palm[:3, 3].copy(), pelvis.copy(), t.fell(), float(pelvis[2]))

    def max_velocity_ratio(self) -> float:
        return self.truth.max_velocity_ratio()


class SceneChecks:
    """The checks of a grasp against the scene as it was placed (``setup``: the ``hero.sim.grasp_scenes.GraspSetup``):
    whether perception chose the queried object, the perceived table's error, whether the object was knocked over.
    A judge supplies :meth:`object_pose`, from the live simulator or from the simulator server's truth log."""

    def __init__(self, setup):
        self.setup = setup
        self._round = all(p.kind in ("sphere", "ellipsoid") for p in get_object(setup.target).parts)

    def object_pose(self) -> np.ndarray:
        raise NotImplementedError

    def knocked(self, object0: np.ndarray, shift_limit: float, tilt_limit: float) -> str:
        """Why the object counts as knocked over against its pose ``object0`` before the hand closed, or ''."""
        T = self.object_pose()
        shift = float(np.linalg.norm(T[:2, 3] - object0[:2, 3]))
        tilt = 0.0 if self._round else float(np.arccos(np.clip(T[:3, 2] @ object0[:3, 2], -1.0, 1.0)))
        if shift > shift_limit or tilt > tilt_limit:  # a sphere that rolls has not fallen over
            return f"the object moved {100 * shift:.1f} cm and tilted {np.rad2deg(tilt):.0f}° before the hand closed"
        return ""

    def chose_target(self, T_base_grasp: np.ndarray, T_heading_pelvis: np.ndarray, T_world_heading: np.ndarray) -> bool:
        """Whether a grasp the robot chose (base frame, placed through its odometry) lies on the queried object as
        the scene placed it: within its footprint and height."""
        p = (T_world_heading @ T_heading_pelvis @ T_base_grasp)[:3, 3]
        target = self.setup.placement(self.setup.target)
        return bool(
            np.hypot(p[0] - target.x, p[1] - target.y) <= target.spec.footprint_radius
            and target.z - 0.01 <= p[2] <= target.z + target.spec.height + 0.01
        )

    def table_errors(self, height: float, edge_x: float) -> tuple[float, float]:
        """(m, m) of a perceived table's top height and near edge against the scene's table."""
        t = self.setup.table
        return height - t.height, edge_x - t.edge_x


class GraspJudge(SceneChecks):
    """The target object's truth during a grasp in the live simulator: its pose, whether it is in the hand, the
    palm, the robot's fall — and the scene checks."""

    judged = True

    def __init__(self, plant, setup):
        super().__init__(setup)
        self.truth = truth = plant.privileged
        model = truth.model
        self._object = truth.body_id(BODY_PREFIX + setup.target)
        self._hand_bodies = {
            h: np.array(
                [
                    b
                    for b in range(model.nbody)
                    if model.body(b).name.startswith(f"{h.value}_hand")
                    or model.body(b).name == f"{h.value}_wrist_yaw_link"
                ]
            )
            for h in Hand
        }

    def object_pose(self) -> np.ndarray:
        """T_world_object of the target."""
        return self.truth.body_pose(self._object)

    def palm_position(self, hand: Hand) -> np.ndarray:
        return self.truth.palm_pose(hand)[:3, 3].copy()

    def palm_error(self, hand: Hand, T_heading_grasp: np.ndarray, T_world_heading: np.ndarray) -> tuple[float, float]:
        """(m, rad) of the true palm against a grasp goal the robot held in its heading frame, placed in the world
        through the true heading frame of the start."""
        return pose_error(self.truth.palm_pose(hand), T_world_heading @ T_heading_grasp)

    def heading_frame(self) -> np.ndarray:
        return self.truth.heading_frame()

    def in_hand(self, hand: Hand) -> bool:
        """Whether the target touches the hand (palm, fingers) now."""
        return self.truth.touching(self._object, self._hand_bodies[hand])

    def fell(self) -> bool:
        return self.truth.fell()


class TruthRecorder:
    """The true pelvis and palm poses, for diagnostics beside recorded data (a real robot has no such record)."""

    def __init__(self, plant):
        self.truth = plant.privileged

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        """(T_world_pelvis, (2, 4, 4) left and right T_world_palm)."""
        t = self.truth
        return t.pelvis_pose(), np.array([t.palm_pose(Hand.LEFT), t.palm_pose(Hand.RIGHT)])

    def fell(self) -> bool:
        return self.truth.fell()


class CameraJudge:
    """Where the head camera truly is (a twin's hidden neck pitch included)."""

    def __init__(self, plant):
        self._camera = plant.head_camera

    def true_T_base_camera(self) -> np.ndarray:
        return self._camera.T_base_camera()
