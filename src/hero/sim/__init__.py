"""The MuJoCo plant the robot lives in: scenes, 500 Hz physics, 50 Hz control with the real G1's PD."""

from hero.sim.plant import Plant, PlantConfig, PushConfig
from hero.sim.scene import SceneConfig, TableConfig, build_scene

__all__ = ["Plant", "PlantConfig", "PushConfig", "SceneConfig", "TableConfig", "build_scene"]
