"""Rendered grasping scenes shared by the perception tests (built once per test process)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from hero.sim.camera import HeadCamera
from hero.sim.grasp_scenes import make_setup
from hero.sim.plant import Plant, PlantConfig


@lru_cache(maxsize=3)
def rendered(scene: str, seed: int = 0, target: str | None = None):
    """(setup, plant, frame) for a scene at its start. A plant costs ~0.3 GB (mesh buffers), so only the
    last three are kept, without their MjSpec (the tests do not use it)."""
    setup = make_setup(scene, seed=seed, target=target)
    plant = Plant(PlantConfig(scene=setup.scene_config()))
    plant.spec = None
    with HeadCamera(plant.model) as cam:
        frame = cam.capture(plant.data)
    return setup, plant, frame


def to_world(plant, p_base: np.ndarray) -> np.ndarray:
    T = plant.true_pelvis_pose()
    return np.asarray(p_base) @ T[:3, :3].T + T[:3, 3]


@lru_cache(maxsize=3)
def pipeline_for(scene: str, seed: int = 0):
    from hero.perception.pipeline import PerceptionPipeline

    _, plant, _ = rendered(scene, seed)
    pipe = PerceptionPipeline.simulator_default(plant.model)
    pipe.warm_up()
    return pipe
