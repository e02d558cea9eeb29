"""HERO: humanoid end-effector control for whole-body open-vocabulary grasping (Unitree G1 + Dex-3)."""

__version__ = "0.1.0"
