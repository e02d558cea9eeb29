"""End-effector pose and base odometry estimators behind small interfaces (analytical now, learned later)."""

from hero.estimation.ee import AnalyticalEndEffector, EndEffectorEstimator
from hero.estimation.odometry import BaseOdometry, GroundTruthOdometry, LegOdometry

__all__ = ["AnalyticalEndEffector", "BaseOdometry", "EndEffectorEstimator", "GroundTruthOdometry", "LegOdometry"]
