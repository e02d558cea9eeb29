"""Base odometry: the pelvis pose in the heading frame of the run's start (paper §3.2, "leg odometry").

The HERO loop keeps its goal fixed in that frame and reads the base displacement from one of these. Every odometry
here is anchored from the encoders: at the first reset the robot stands with both soles flat on the floor, so leg
FK alone gives the pelvis pose in the heading frame (:func:`standing_pelvis_estimate`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from hero.geometry import compose, floor_pose, inverse, make_pose, matrix_from_quat, remove_yaw, yaw_of, yaw_rotation
from hero.kinematics.fk import Kinematics
from hero.robot.g1 import Side
from hero.robot.interface import Proprioception


class BaseOdometry(Protocol):
    name: str

    def reset(self, obs: Proprioception) -> None: ...

    def T_heading_pelvis(self, obs: Proprioception) -> np.ndarray: ...


def standing_pelvis_estimate(kinematics: Kinematics, obs: Proprioception) -> np.ndarray:
    """T_heading_pelvis of a robot standing with both soles flat on the floor, from the encoders alone: the heading
    frame is gravity-aligned with its origin midway between the ankles and x along the pelvis heading."""
    return kinematics.standing_pelvis_pose(obs.q)


class OdometryAnchor:
    """Where an odometry's pose in the heading frame starts: a given pose, else the standing estimate at the first
    reset, and at a later reset (a new goal: the feet have not moved) the odometry's own current estimate."""

    def __init__(self, kinematics: Kinematics, T_heading_pelvis0: np.ndarray | None = None):
        self.kinematics = kinematics
        self.T_heading_pelvis0 = None if T_heading_pelvis0 is None else np.asarray(T_heading_pelvis0, float)
        self.anchored = False

    def reset(
        self, obs: Proprioception, T_heading_pelvis0: np.ndarray | None, current: Callable[[Proprioception], np.ndarray]
    ) -> np.ndarray:
        """The start pose for this reset (``current`` is the odometry's estimate, used once it has been anchored)."""
        if T_heading_pelvis0 is not None:
            self.T_heading_pelvis0 = np.asarray(T_heading_pelvis0, float)
        elif self.anchored:
            self.T_heading_pelvis0 = current(obs)
        elif self.T_heading_pelvis0 is None:
            self.T_heading_pelvis0 = standing_pelvis_estimate(self.kinematics, obs)
        self.anchored = True
        return self.T_heading_pelvis0


class LegOdometry:
    """Analytical leg odometry: the soles stay where they were at reset, flat on the floor, so the pelvis follows
    from leg FK; both legs are averaged, the IMU gives roll and pitch (its yaw is not used, paper §3.1) and the
    legs the heading.

    The pelvis position is placed with the IMU's tilt, not the legs': a sole that rocks on the floor by a fraction
    of a degree would otherwise move the estimate by that angle times the leg's length."""

    name = "leg_fk"

    def __init__(self, kinematics: Kinematics, T_heading_pelvis0: np.ndarray | None = None):
        self.kinematics = kinematics
        self._anchor = OdometryAnchor(kinematics, T_heading_pelvis0)
        self._T_heading_sole: dict[Side, np.ndarray] = {}

    def reset(self, obs: Proprioception, T_heading_pelvis0: np.ndarray | None = None) -> None:
        """Anchor the soles, flat on the floor, at the start pose (:class:`OdometryAnchor`)."""
        T0 = self._anchor.reset(obs, T_heading_pelvis0, self.T_heading_pelvis)
        for s in Side:
            self._T_heading_sole[s] = floor_pose(compose(T0, self.kinematics.T_pelvis_sole(s, obs.q)))

    def T_heading_pelvis(self, obs: Proprioception) -> np.ndarray:
        if not self._T_heading_sole:
            raise RuntimeError("LegOdometry.reset() must be called before use")
        T_pelvis_sole = {s: self.kinematics.T_pelvis_sole(s, obs.q) for s in Side}
        yaws = [yaw_of(self._T_heading_sole[s][:3, :3] @ T_pelvis_sole[s][:3, :3].T) for s in Side]
        yaw = float(np.arctan2(np.mean(np.sin(yaws)), np.mean(np.cos(yaws))))
        R = yaw_rotation(yaw) @ remove_yaw(matrix_from_quat(obs.quat_imu))
        p = np.mean([self._T_heading_sole[s][:3, 3] - R @ T_pelvis_sole[s][:3, 3] for s in Side], axis=0)
        return make_pose(R, p)


def leg_fk_pelvis_motion(kinematics: Kinematics, q0: np.ndarray, q: np.ndarray, leg: Side = Side.LEFT) -> np.ndarray:
    """O_FK(y_t, y_0): the pelvis motion between two configurations with one sole fixed (paper eq. 4)."""
    return compose(kinematics.T_pelvis_sole(leg, q0), inverse(kinematics.T_pelvis_sole(leg, q)))
