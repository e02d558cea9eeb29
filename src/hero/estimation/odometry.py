"""Base odometry: the pelvis pose in the heading frame of the run's start (paper §3.2, "leg odometry").

The HERO loop keeps its goal fixed in that frame and reads the base displacement from one of these.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from hero.geometry import compose, inverse, make_pose, matrix_from_quat
from hero.kinematics.fk import Kinematics
from hero.robot.g1 import Hand
from hero.robot.interface import Proprioception


class BaseOdometry(Protocol):
    name: str

    def reset(self, obs: Proprioception) -> None: ...

    def T_heading_pelvis(self, obs: Proprioception) -> np.ndarray: ...


class GroundTruthOdometry:
    """The simulator's true pelvis pose: the MOCAP-oracle stand-in (world == heading at the start)."""

    name = "ground_truth"

    def __init__(self, plant):
        self._plant = plant

    def reset(self, obs: Proprioception) -> None:
        pass

    def T_heading_pelvis(self, obs: Proprioception) -> np.ndarray:
        return self._plant.true_pelvis_pose()


class LegOdometry:
    """Analytical leg odometry: the soles are assumed fixed, so the pelvis follows from leg FK.

    O_FK(y_t, y_0) is the pelvis motion since reset; both legs are averaged in translation and the
    IMU gives roll and pitch (its yaw is not used, paper §3.1).
    """

    name = "leg_fk"

    def __init__(self, kinematics: Kinematics, T_heading_pelvis0: np.ndarray | None = None):
        self.kinematics = kinematics
        self._T_heading_pelvis0 = np.eye(4) if T_heading_pelvis0 is None else np.asarray(T_heading_pelvis0)
        self._T_heading_sole: dict[Hand, np.ndarray] = {}

    def reset(self, obs: Proprioception, T_heading_pelvis0: np.ndarray | None = None) -> None:
        """Anchor the soles at ``T_heading_pelvis0``; without one, a later reset keeps the current estimate
        (the HERO loop resets at every new goal, the robot has not moved)."""
        if T_heading_pelvis0 is not None:
            self._T_heading_pelvis0 = np.asarray(T_heading_pelvis0)
        elif self._T_heading_sole:
            self._T_heading_pelvis0 = self.T_heading_pelvis(obs)
        for h in Hand:
            self._T_heading_sole[h] = compose(self._T_heading_pelvis0, self.kinematics.T_pelvis_sole(h, obs.q))

    def T_heading_pelvis(self, obs: Proprioception) -> np.ndarray:
        if not self._T_heading_sole:
            raise RuntimeError("LegOdometry.reset() must be called before use")
        estimates = [compose(self._T_heading_sole[h], inverse(self.kinematics.T_pelvis_sole(h, obs.q))) for h in Hand]
        p = np.mean([T[:3, 3] for T in estimates], axis=0)
        R_legs = estimates[0][:3, :3]
        yaw = np.arctan2(R_legs[1, 0], R_legs[0, 0])
        R_imu = matrix_from_quat(obs.quat_imu)
        yaw_imu = np.arctan2(R_imu[1, 0], R_imu[0, 0])
        c, s = np.cos(yaw - yaw_imu), np.sin(yaw - yaw_imu)
        Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        return make_pose(Rz @ R_imu, p)
