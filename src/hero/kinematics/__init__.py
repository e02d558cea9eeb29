"""Analytical FK and Jacobians of the palms and soles, IK to (base height, 17 upper-body joints)."""

from hero.kinematics.fk import Kinematics, WholeBodyPose
from hero.kinematics.ik import (
    IkConfig,
    IkSolution,
    ReachIK,
    neutral_palm_rotation,
    target_pose,
    target_rotation,
)

__all__ = [
    "IkConfig",
    "IkSolution",
    "Kinematics",
    "ReachIK",
    "WholeBodyPose",
    "neutral_palm_rotation",
    "target_pose",
    "target_rotation",
]
