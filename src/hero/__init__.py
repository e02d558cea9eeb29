"""HERO: humanoid end-effector control for whole-body open-vocabulary grasping (Unitree G1 + Dex-3)."""

import os

# Offscreen rendering without a display: EGL (Mesa's llvmpipe on a CPU) unless the user chose otherwise.
# Set before anything imports mujoco, which reads it once.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
