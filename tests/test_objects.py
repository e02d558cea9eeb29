"""The 25 testing objects: the paper's sizes and masses, graspable friction, free bodies that rest on a table."""

import math

import mujoco
import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.sim.objects import (
    OBJECTS,
    TABLE1_OBJECTS,
    ObjectPlacement,
    ObjectsBuilder,
    add_object,
    body_name,
    get_object,
    object_of_body,
)
from hero.sim.plant import Plant, PlantConfig
from hero.sim.scene import SceneConfig, TableConfig

# (paper mass g, height cm, largest horizontal extent cm) as the objects' docstrings read the paper's sizes
PAPER = {
    "orange_cube": (58.06, 4.9, 4.9),
    "coke_can": (14.97, 12, 6),
    "red_apple": (15.88, 8.5, 7.5),
    "estop_button": (137.89, 9, 5),
    "robot_hand": (239.95, 15, 6),
    "game_cartridge": (185.07, 16.5, 10.5),
    "olive_oil_bottle": (79.83, 27.5, 9.5),
    "hand_soap": (392.81, 16, 8.5),
    "chip_can": (43.09, 23, 7.9),
    "piranha_plant": (73.94, 17, 11),
    "kettle": (215.91, 21, 21.6),
    "toy_dog": (213.19, 21, 16.5),
    "starbucks_coffee": (24.95, 17.2, 9),
    "orange_mug": (526.17, 11.5, 9.4),
    "water_bottle": (286.22, 18.5, 6.3),
    "green_apple": (14.97, 7, 7.7),
    "purple_book": (301.19, 13.3, 18.8),
    "helicopter": (234.96, 8.4, 39),
    "spam": (367.41, 10, 8),
    "cleaner_bottle": (86.18, 19, 5),
    "carrot": (135.17, 6.5, 24.5),
    "broccoli": (307.08, 8, 23),
    "orange": (19.05, 7.5, 7.5),
    "book": (376.03, 13.8, 21),
    "black_can": (18.14, 15.3, 6.5),
}


def test_catalogue_has_the_papers_25_objects_and_queries():
    assert len(OBJECTS) == 25 and set(PAPER) == {o.name for o in OBJECTS}
    assert len(TABLE1_OBJECTS) == 10 and all(get_object(n).group == "daily" for n in TABLE1_OBJECTS)
    assert sum(o.group == "scene" for o in OBJECTS) == 10
    assert get_object("coke_can").query == "coke can" and get_object("estop_button").query == "emergency stop button"


def _all_objects_model():
    spec = mujoco.MjSpec()
    for i, o in enumerate(OBJECTS):
        add_object(spec, ObjectPlacement(o.name, (i % 5) * 0.5, (i // 5) * 0.5, 0.0))
    return spec.compile()


def test_masses_match_the_paper_and_shapes_its_sizes():
    model = _all_objects_model()
    for o in OBJECTS:
        mass_g, height_cm, extent_cm = PAPER[o.name]
        assert model.body(body_name(o.name)).mass[0] == pytest.approx(mass_g / 1000, rel=1e-6), o.name
        lo, hi = o.aabb()
        assert lo[2] == pytest.approx(0.0, abs=1e-9), f"{o.name} must stand on its frame's origin"
        assert hi[2] == pytest.approx(height_cm / 100, abs=0.006), o.name
        assert max(hi[0] - lo[0], hi[1] - lo[1]) == pytest.approx(extent_cm / 100, abs=0.011), o.name
    can = get_object("coke_can").parts[0]
    assert can.kind == "cylinder" and can.size[0] == pytest.approx(0.03)  # 6 cm across
    assert get_object("red_apple").parts[0].kind == "ellipsoid"


def test_objects_have_graspable_friction_and_collide_with_world_and_robot():
    model = _all_objects_model()
    for g in range(model.ngeom):
        assert model.geom_friction[g, 0] >= 1.0 and model.geom_condim[g] == 4
        assert model.geom_contype[g] & 1 and model.geom_conaffinity[g] & 1 and model.geom_conaffinity[g] & 2


def test_every_object_rests_upright_on_a_table():
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX, size=[2, 2, 0.37], pos=[0, 0, 0.37], friction=[1, 0.005, 0.0001]
    )
    places = [
        ObjectPlacement(o.name, (i % 5) * 0.45 - 0.9, (i // 5) * 0.45 - 0.9, 0.74, 0.3 * i)
        for i, o in enumerate(OBJECTS)
    ]
    for p in places:
        add_object(spec, p)
    model = spec.compile()
    data = mujoco.MjData(model)
    for _ in range(400):  # 0.8 s
        mujoco.mj_step(model, data)
    for p in places:
        b = model.body(body_name(p.name)).id
        assert np.linalg.norm(data.xpos[b][:2] - [p.x, p.y]) < 0.01, p.name
        assert abs(data.xpos[b][2] - 0.74) < 0.005, p.name
        assert data.xmat[b].reshape(3, 3)[2, 2] > math.cos(math.radians(3)), f"{p.name} tipped over"


def test_plant_with_objects_keeps_the_robot_and_places_the_objects():
    places = (ObjectPlacement("coke_can", 0.45, -0.1, 0.74), ObjectPlacement("red_apple", 0.45, 0.1, 0.74, 1.0))
    plant = Plant(PlantConfig(scene=SceneConfig(tables=(TableConfig(),), builders=(ObjectsBuilder(places),))))
    plant.reset()
    b = plant.privileged.model.body(body_name("coke_can")).id
    assert np.allclose(plant.privileged.data.xpos[b], [0.45, -0.1, 0.74], atol=1e-3)
    assert (
        object_of_body(plant.privileged.model, b) == "coke_can"
        and object_of_body(plant.privileged.model, plant.privileged.robot.pelvis_body) is None
    )
    assert plant.privileged.data.qpos[plant.privileged.robot.free_qpos + 2] == pytest.approx(
        0.756, abs=0.01
    )  # the robot stands as before


def test_bad_names_and_duplicates_are_refused():
    with pytest.raises(InvalidInputError, match="valid objects: .*coke_can"):
        get_object("banana")
    with pytest.raises(InvalidInputError, match="once per scene"):
        ObjectsBuilder((ObjectPlacement("orange", 0, 0, 0), ObjectPlacement("orange", 1, 0, 0)))
    with pytest.raises(InvalidInputError, match="finite"):
        ObjectPlacement("orange", float("nan"), 0, 0)
