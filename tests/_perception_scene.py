"""Rendered grasping scenes shared by the perception tests (built once per test process).

``rendered`` builds a named scene from its seed; ``placed`` a table with objects exactly where a test puts them (the
behaviour under test, not a benchmark seed). Frames are what the robot gets: the head camera's image with the
believed extrinsic. ``truth`` is the rendered segmentation as catalogue-object masks (judging only)."""

from __future__ import annotations

import weakref
from functools import lru_cache

import numpy as np

from hero.estimation.camera import CameraExtrinsicBelief
from hero.kinematics.fk import Kinematics
from hero.perception.oracle import SceneLabels
from hero.sim.grasp_scenes import TABLE_STANDARD, GraspSetup, make_setup
from hero.sim.objects import ObjectPlacement
from hero.sim.plant import Plant, PlantConfig
from hero.sim.scene import TableConfig
from hero.tasks.perceive import capture_frame


@lru_cache(maxsize=1)
def kinematics() -> Kinematics:
    return Kinematics()


_TRUTH: weakref.WeakKeyDictionary[Plant, dict[str, np.ndarray]] = weakref.WeakKeyDictionary()


def _render(setup: GraspSetup, boxes=()):
    plant = Plant(PlantConfig(scene=setup.scene_config(boxes=tuple(boxes))))
    frame = capture_frame(plant, CameraExtrinsicBelief(kinematics()))
    # the truth masks of this very frame, kept beside it
    labels = SceneLabels.from_model(plant.privileged.model)
    obj = labels.object_image(plant.head_camera.segmentation())
    _TRUTH[plant] = {o.name: obj == i for i, o in enumerate(labels.objects)}
    return setup, plant, frame


@lru_cache(maxsize=3)
def rendered(scene: str, seed: int = 0, target: str | None = None):
    """(setup, plant, frame) for a scene at its start. A plant costs ~0.3 GB (mesh buffers): the last three are kept."""
    return _render(make_setup(scene, seed=seed, target=target))


@lru_cache(maxsize=3)
def placed(
    objects: tuple[tuple[str, float, float, float], ...], table_height: float = TABLE_STANDARD, boxes: tuple = ()
):
    """(setup, plant, frame) with each (name, x, y, yaw) on a table whose near edge is 0.33 m ahead (the heading
    frame = the world at the start); ``boxes`` adds static (centre, half-size) boxes to the scene."""
    table = TableConfig(height=table_height, edge_x=0.33)
    ps = tuple(ObjectPlacement(n, x, y, table_height, yaw) for n, x, y, yaw in objects)
    setup = GraspSetup("placed", objects[0][0].replace("_", " "), objects[0][0], table, ps)
    return _render(setup, boxes)


def truth(plant) -> dict[str, np.ndarray]:
    """The visible pixels of each catalogue object in the frame (the simulator's segmentation)."""
    return _TRUTH[plant]


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


def floor_height(plant) -> float:
    """The floor along up in the base frame, as the robot knows it: minus the standing pelvis height from leg FK."""
    return -float(kinematics().standing_pelvis_pose(plant.read().q)[2, 3])


def to_world(plant, p_base: np.ndarray) -> np.ndarray:
    T = plant.privileged.pelvis_pose()
    return np.asarray(p_base) @ T[:3, :3].T + T[:3, 3]


@lru_cache(maxsize=3)
def pipeline_for(scene: str, seed: int = 0):
    """The oracle chain on the rendered scene (the simulator's segmentation: an upper bound)."""
    from hero.perception.oracle import oracle_pipeline

    _, plant, _ = rendered(scene, seed)
    pipe = oracle_pipeline(plant)
    pipe.warm_up()
    return pipe
