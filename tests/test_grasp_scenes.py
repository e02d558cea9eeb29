"""Grasping scenes: the paper's tables and ten testing scenes, clutter layouts, the apple pair, seeded placement."""

import math

import pytest

from hero.errors import InvalidInputError
from hero.sim.grasp_scenes import (
    CLUTTER_LAYOUTS,
    LANGUAGE_PAIRS,
    ROBOT_TABLE_GAP,
    TESTING_SCENES,
    TOE_LINE,
    make_setup,
    scene_names,
)
from hero.sim.objects import get_object
from hero.sim.scene import SceneConfig

# the paper's "Testing scenes, table heights, language queries" table
PAPER_SCENES = {
    "corridor": (0.43, "kettle"),
    "office_lounge": (0.48, "toy dog"),
    "building_cafe": (0.72, "Starbucks coffee"),
    "office": (0.74, "orange mug"),
    "building_lounge": (0.74, "water bottle"),
    "office_kitchenette": (0.74, "green apple"),
    "building_den": (0.74, "purple book"),
    "robotics_lab": (0.86, "helicopter"),
    "office_kitchen": (0.87, "spam"),
    "classroom": (0.92, "cleaner bottle"),
}


def test_the_ten_testing_scenes_have_the_papers_heights_and_queries():
    assert {s.name: (s.table_height, s.query) for s in TESTING_SCENES} == PAPER_SCENES
    for s in TESTING_SCENES:
        assert get_object(s.target).query == s.query


def test_clutter_layouts_and_the_apple_pair():
    assert len(CLUTTER_LAYOUTS) == 5 and all(len(c.distractors) >= 3 for c in CLUTTER_LAYOUTS)
    assert LANGUAGE_PAIRS["apple_pair_red"][1] == "red_apple" and LANGUAGE_PAIRS["apple_pair_green"][1] == "green_apple"


@pytest.mark.parametrize("seed", range(4))
def test_every_setup_places_objects_on_the_table_apart_and_within_reach(seed):
    for name in scene_names():
        s = make_setup(name, seed=seed)
        gap = s.table.edge_x - TOE_LINE
        assert ROBOT_TABLE_GAP[0] <= gap <= ROBOT_TABLE_GAP[1], name  # paper §5.1: 10–20 cm from the table
        assert s.placements[0].name == s.target and s.query
        t = s.placement(s.target)
        assert 0.25 <= t.x <= 0.55 and 0.05 <= abs(t.y) <= 0.25, name
        for i, a in enumerate(s.placements):
            ra = get_object(a.name).footprint_radius
            assert a.z == s.table.height
            assert a.x - ra >= s.table.edge_x and a.x + ra <= s.table.edge_x + s.table.depth, (name, a.name)
            for b in s.placements[i + 1 :]:
                assert math.hypot(a.x - b.x, a.y - b.y) >= ra + get_object(b.name).footprint_radius, (
                    name,
                    a.name,
                    b.name,
                )


def test_table_setups_take_any_object_and_seeds_change_placement():
    a = make_setup("short", seed=1, target="red_apple")
    assert a.table.height == 0.56 and a.target == "red_apple" and a.query == "red apple"
    assert make_setup("standard", seed=1).table.height == 0.74
    assert make_setup("short", seed=1, target="red_apple") == a  # deterministic
    b = make_setup("short", seed=2, target="red_apple")
    assert (a.placements[0].x, a.placements[0].y) != (b.placements[0].x, b.placements[0].y)
    assert make_setup("office", table_height=0.6).table.height == 0.6


def test_bad_scene_requests_name_the_valid_choices():
    with pytest.raises(InvalidInputError, match="valid scenes: standard, short, corridor"):
        make_setup("kitchen_sink")
    with pytest.raises(InvalidInputError, match="valid objects"):
        make_setup("standard", target="banana")
    with pytest.raises(InvalidInputError, match="fixes its own object"):
        make_setup("office", target="coke_can")
    with pytest.raises(InvalidInputError, match="table height"):
        make_setup("standard", table_height=2.0)


@pytest.mark.parametrize("scene", ["standard", "short", "office_kitchen", "corridor"])
def test_trials_start_with_the_hands_clear_of_the_table(scene):
    """The default pose holds the fingers ahead of the toes; no table may start around them."""
    from hero.kinematics.fk import Kinematics
    from hero.planning.collision import CollisionWorld
    from hero.robot import g1

    q = g1.default_body_pose()
    T = Kinematics().standing_pelvis_pose(q)
    for seed in range(3):
        s = make_setup(scene, seed=seed)
        hits = CollisionWorld(tables=(s.table,)).contacts(q, T, within=0.01)
        assert not [h for h in hits if "obstacle" in h.geom1 + h.geom2], (scene, seed, hits)


def test_grasp_scenes_use_the_grasp_contact_model():
    import mujoco

    from hero.sim.objects import GRASP_IMPRATIO
    from hero.sim.scene import build_scene

    model = build_scene(make_setup("standard", seed=0).scene_config()).compile()
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and model.opt.impratio == GRASP_IMPRATIO
    plain = build_scene(SceneConfig()).compile()  # the reach scenes keep MuJoCo's defaults
    assert plain.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL and plain.opt.impratio == 1.0
