"""Shared fixtures: the nominal robot, the controllers' stance model, and the reference whole-body reach
(bend, twist, right arm forward, base lowered by 8 cm) the tracker tests run."""

from __future__ import annotations

import numpy as np
import pytest

from hero.control.ramp import interpolated_reference
from hero.control.stance import StanceModel
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.model import RobotModel


def reach_goal() -> np.ndarray:
    """Bend (waist pitch 0.3), twist (waist yaw −0.3), right arm forward (shoulder pitch −1.0, elbow 0.4)."""
    q = g1.default_body_pose()
    q[12], q[14] = -0.3, 0.3
    q[22], q[25] = -1.0, 0.4
    return q


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.load()


@pytest.fixture(scope="module")
def stance(robot) -> StanceModel:
    return StanceModel(robot)


@pytest.fixture(scope="module")
def reach_ref(stance):
    return interpolated_reference(stance, reach_goal(), base_drop=0.08, hand=Hand.RIGHT, duration=2.0, hold=3.0)
