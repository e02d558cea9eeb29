"""End-effector estimators f_EE(x_t): the palm pose in the pelvis frame from the encoders (paper §3.2)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from hero.kinematics.fk import Kinematics
from hero.robot.g1 import Hand
from hero.robot.interface import Proprioception


class EndEffectorEstimator(Protocol):
    name: str

    def T_pelvis_palm(self, hand: Hand, obs: Proprioception) -> np.ndarray: ...


class AnalyticalEndEffector:
    """Analytical FK of the nominal model; exact in simulation, off by centimetres on a real G1 (Table 6)."""

    name = "analytical"

    def __init__(self, kinematics: Kinematics):
        self.kinematics = kinematics

    def T_pelvis_palm(self, hand: Hand, obs: Proprioception) -> np.ndarray:
        return self.kinematics.T_pelvis_palm(hand, obs.q)
