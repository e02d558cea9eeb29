"""End-effector pose and base odometry estimators behind small interfaces: analytical, learned, calibrated."""

from hero.estimation.ee import AnalyticalEndEffector, EndEffectorEstimator
from hero.estimation.odometry import BaseOdometry, LegOdometry, standing_pelvis_estimate

__all__ = ["AnalyticalEndEffector", "BaseOdometry", "EndEffectorEstimator", "LegOdometry", "standing_pelvis_estimate"]
