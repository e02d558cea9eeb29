"""Collision world and collision-free, limit-respecting reference trajectories (joints + EE + base height)."""

from hero.planning.collision import CollisionConfig, CollisionWorld, ContactReport, table_box
from hero.planning.planner import PlannerConfig, ReferencePlanner
from hero.planning.trajectory import ReferencePoint, ReferenceTrajectory

__all__ = [
    "CollisionConfig",
    "CollisionWorld",
    "ContactReport",
    "PlannerConfig",
    "ReferencePlanner",
    "ReferencePoint",
    "ReferenceTrajectory",
    "table_box",
]
