"""The Unitree G1 + Dex-3 description: model file, joint groups and order, limits, gains, palms, default pose."""

from hero.robot.g1 import (
    ARM_JOINTS,
    BODY_JOINTS,
    HAND_JOINTS,
    LEG_JOINTS,
    UPPER_BODY_JOINTS,
    WAIST_JOINTS,
    Hand,
)
from hero.robot.model import RobotModel, locate_model_file

__all__ = [
    "ARM_JOINTS",
    "BODY_JOINTS",
    "HAND_JOINTS",
    "LEG_JOINTS",
    "UPPER_BODY_JOINTS",
    "WAIST_JOINTS",
    "Hand",
    "RobotModel",
    "locate_model_file",
]
