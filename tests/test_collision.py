"""CollisionWorld: self-collision and obstacle checks of whole-body configurations."""

from __future__ import annotations

import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.geometry.se3 import make_pose
from hero.kinematics.fk import Kinematics
from hero.planning.collision import CollisionConfig, CollisionWorld, table_box
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.sim.scene import SceneConfig, TableConfig

R_SHOULDER_PITCH, R_SHOULDER_ROLL, R_ELBOW = 22, 23, 25


@pytest.fixture(scope="module")
def table_world() -> CollisionWorld:
    return CollisionWorld([TableConfig(height=0.74, edge_x=0.34)])


@pytest.fixture(scope="module")
def kin(table_world: CollisionWorld) -> Kinematics:
    return Kinematics(table_world.robot)


@pytest.fixture(scope="module")
def standing(kin: Kinematics) -> tuple[np.ndarray, np.ndarray]:
    q = g1.default_body_pose()
    return q, kin.standing_pelvis_pose(q)


def test_default_standing_pose_is_free(table_world, standing):
    q, T = standing
    assert not table_world.in_collision(q, T)
    assert table_world.contacts(q, T) == []
    assert table_world.min_distance(q, T) > 0.0
    assert table_world.min_clearance(q, T) > 0.0


def test_arm_swung_into_torso_is_flagged(table_world, standing):
    q, T = standing
    q = q.copy()
    q[R_SHOULDER_ROLL] = 0.5  # right upper arm swung inwards through the torso
    assert table_world.in_collision(q, T)
    hits = table_world.contacts(q, T)
    assert any("torso_link" in (h.geom1 + h.geom2) and "right_" in (h.geom1 + h.geom2) for h in hits)
    assert table_world.min_distance(q, T) < 0.0


def test_right_hand_inside_pelvis_is_flagged(table_world, kin, standing):
    q, T = standing
    q = q.copy()
    # Arm hanging, elbow bent back in: the hand folds into the pelvis/hip region.
    q[R_SHOULDER_PITCH], q[R_SHOULDER_ROLL], q[R_ELBOW] = 0.6, 0.9, 0.0
    hits = table_world.contacts(q, T)
    assert table_world.in_collision(q, T)
    assert any("right_" in h.geom1 + h.geom2 and h.distance < 0.0 for h in hits)


def test_palm_inside_table_is_flagged_and_pelvis_pose_matters(table_world, standing):
    q, T = standing
    q = q.copy()
    q[R_SHOULDER_PITCH] = -1.0  # arm forward: fingertips sweep past the table's near edge
    T_forward = T.copy()
    T_forward[0, 3] += 0.25  # the whole robot stepped 25 cm towards the table
    assert table_world.in_collision(q, T_forward)
    assert any(
        h.geom1.startswith("obstacle") or h.geom2.startswith("obstacle") for h in table_world.contacts(q, T_forward)
    )
    T_back = T.copy()
    T_back[0, 3] -= 0.3
    assert not table_world.in_collision(q, T_back)


def test_box_distance_shrinks_as_box_approaches_palm(kin, standing):
    q, T = standing
    palm = (T @ kin.T_pelvis_palm(Hand.RIGHT, q))[:3, 3]
    world = CollisionWorld(boxes=[(tuple(palm + [0.0, -0.08, 0.0]), (0.02, 0.02, 0.02))])
    d_far = world.min_distance(q, T)
    assert world.config.clearance < d_far < 0.08
    assert not world.in_collision(q, T)
    # the same box moved onto the palm
    world_on = CollisionWorld(boxes=[(tuple(palm), (0.02, 0.02, 0.02))])
    assert world_on.in_collision(q, T)
    assert world_on.min_distance(q, T) < 0.0


def test_feet_on_the_floor_are_not_collisions(table_world, standing):
    q, T = standing
    # soles exactly at z = 0 and slightly below: there is no floor in the collision world
    T_low = T.copy()
    T_low[2, 3] -= 0.01
    assert not table_world.in_collision(q, T_low)


def test_no_checked_self_pair_touches_in_the_standing_pose(standing):
    q, T = standing
    world = CollisionWorld()
    slack = world.config.clearance + world.config.standing_slack
    reports = world.contacts(q, T, within=slack)
    assert all(r.distance >= r.clearance + world.config.standing_slack for r in reports)


def test_pair_selection_skips_own_arm_adjacent_links_and_legs(table_world):
    names = [table_world.model.geom(int(g)).name for g in table_world.model.pair_geom1] + [
        table_world.model.geom(int(g)).name for g in table_world.model.pair_geom2
    ]
    pairs = set(zip(names[: table_world.num_pairs], names[table_world.num_pairs :]))
    bodies = {frozenset((a.split(":")[0], b.split(":")[0])) for a, b in pairs}
    assert frozenset(("right_wrist_yaw_link", "right_hand_index_0_link")) not in bodies  # same arm
    assert frozenset(("torso_link", "right_shoulder_pitch_link")) not in bodies  # adjacent
    assert frozenset(("torso_link", "right_elbow_link")) in bodies
    assert frozenset(("left_wrist_yaw_link", "right_wrist_yaw_link")) in bodies
    assert frozenset(("left_knee_link", "right_knee_link")) not in bodies  # legs are not planned


def test_table_box_matches_scene_geometry():
    center, half = table_box(TableConfig(height=0.74, edge_x=0.30))
    assert np.allclose(center, (0.60, 0.0, 0.37))
    assert np.allclose(half, (0.30, 0.70, 0.37))


def test_from_scene_and_keyword_obstacles(standing):
    q, T = standing
    world = CollisionWorld.from_scene(SceneConfig(tables=(TableConfig(height=0.74, edge_x=0.34),)))
    assert len(world.obstacles) == 1
    assert not world.in_collision(q, T)


def test_a_visual_table_is_no_obstacle_in_the_world_nor_in_the_scene(standing):
    """The authors' reach scorer has no table geometry: a non-colliding table is drawn but collides with nothing."""
    from hero.sim.scene import build_scene

    q, T = standing
    visual = TableConfig(height=0.74, edge_x=0.30, collides=False)
    assert CollisionWorld(tables=(visual,)).obstacles == ()
    assert CollisionWorld.from_scene(SceneConfig(tables=(visual,))).obstacles == ()
    model = build_scene(SceneConfig(tables=(visual, TableConfig(height=0.5, edge_x=0.4)))).compile()
    g_visual, g_solid = model.geom("table_0"), model.geom("table_1")
    assert (g_visual.contype[0], g_visual.conaffinity[0]) == (0, 0)
    assert g_solid.contype[0] != 0 and g_solid.conaffinity[0] != 0


def test_invalid_inputs_raise():
    with pytest.raises(InvalidInputError, match="clearance"):
        CollisionConfig(clearance=-0.01)
    with pytest.raises(InvalidInputError, match="detection_distance"):
        CollisionConfig(detection_distance=0.01)
    with pytest.raises(InvalidInputError, match="half-sizes"):
        CollisionWorld(boxes=[((0.0, 0.0, 0.0), (0.1, 0.0, 0.1))])
    with pytest.raises(InvalidInputError, match="obstacle box"):
        CollisionWorld(boxes=[((0.0, 0.0), (0.1, 0.1, 0.1))])


def test_query_shapes_are_checked(table_world):
    with pytest.raises(InvalidInputError, match="q_body"):
        table_world.in_collision(np.zeros(17), make_pose())


def test_fast_check_agrees_with_mujoco_contacts(table_world, standing):
    """in_collision (bounding-sphere filter + exact distances) answers as the full mj_collision pass."""
    q, T = standing
    rng = np.random.default_rng(0)
    agree = colliding = 0
    for _ in range(150):
        qr = q.copy()
        qr[12:] += rng.normal(0.0, 0.3, 17)
        Tr = T.copy()
        Tr[0, 3] += rng.uniform(0.0, 0.2)
        fast, full = table_world.in_collision(qr, Tr), table_world.contacts(qr, Tr) != []
        agree += fast == full
        colliding += full
    assert agree == 150
    assert 10 < colliding < 140  # both answers were exercised


def test_palm_poses_are_those_of_the_last_query(table_world, kin, standing):
    q, T = standing
    table_world.in_collision(q, T)
    for h, T_palm in table_world.palm_poses().items():
        assert np.allclose(T_palm, T @ kin.T_pelvis_palm(h, q), atol=1e-9)


def test_every_checked_pair_gets_the_clearance_of_its_links(table_world):
    """Upper-arm links keep 1 cm, everything else 2 cm (hero_reach_generator.py), pair by pair as compiled."""
    m, f = table_world.model, table_world._filter
    for k, (a, b) in enumerate(f.pair_geoms):
        names = (m.geom(int(a)).name, m.geom(int(b)).name)
        upper = any(link in n for n in names for link in ("shoulder_roll_link", "shoulder_yaw_link"))
        assert f.clearance[k] == pytest.approx(0.01 if upper else 0.02), names


def test_hand_obstacle_clearance_applies_to_hand_table_pairs_only():
    world = CollisionWorld(tables=(TableConfig(0.74),), config=CollisionConfig(hand_obstacle_clearance=0.005))
    m, f = world.model, world._filter
    seen = set()
    for k, (a, b) in enumerate(f.pair_geoms):
        names = (m.geom(int(a)).name, m.geom(int(b)).name)
        if any(n.startswith("obstacle") for n in names) and any("hand" in n or "wrist" in n for n in names):
            assert f.clearance[k] == pytest.approx(0.005), names
            seen.add("hand")
        elif not any(n.startswith("obstacle") for n in names) and any("hand" in n for n in names):
            upper = any("shoulder_roll" in n or "shoulder_yaw" in n for n in names)
            assert f.clearance[k] == pytest.approx(0.01 if upper else 0.02), names  # self pairs unchanged
            seen.add("self")
    assert seen == {"hand", "self"}


def test_tolerating_a_touching_pair_allows_its_depth_and_no_deeper(kin, standing):
    """A hand pressed 3 mm into a box is tolerated at that depth (minus the slack) when the penetration limit
    allows it, not deeper, and is refused beyond the limit; the clearance is back after the block."""
    q, T = standing
    palm = (T @ kin.T_pelvis_palm(Hand.RIGHT, q))[:3, 3]
    world = CollisionWorld(boxes=[(tuple(palm + [0.0, -0.05, 0.0]), (0.02, 0.02, 0.02))])
    d0 = world.min_distance(q, T)
    world = CollisionWorld(boxes=[(tuple(palm + [0.0, -0.05 + d0 + 0.003, 0.0]), (0.02, 0.02, 0.02))])
    hits = world.contacts(q, T)
    assert min(h.distance for h in hits) == pytest.approx(-0.003, abs=5e-4), "precondition"
    with pytest.raises(InvalidInputError, match="touch or penetrate deeper"):
        with world.tolerating(hits, slack=0.001):
            pass
    T_deeper, T_away = T.copy(), T.copy()
    T_deeper[1, 3] -= 0.002  # the robot 2 mm towards the box
    T_away[1, 3] += 0.01
    with world.tolerating(hits, slack=0.001, max_penetration=0.005):
        assert not world.in_collision(q, T)
        assert not world.in_collision(q, T_away)
        assert world.in_collision(q, T_deeper)
    assert world.in_collision(q, T)
    with pytest.raises(InvalidInputError, match="touch or penetrate deeper"):
        with world.tolerating(hits, slack=0.001, max_penetration=0.003):
            pass


def test_column_boxes_cover_a_cloud_down_to_its_support():
    """A block's visible top and front (3 cm columns): every point lies in some box, every box stands on
    the support and reaches no higher than the points above it, and stray points are ignored."""
    from hero.planning.collision import column_boxes

    rng = np.random.default_rng(0)
    top = np.c_[rng.uniform(0.40, 0.48, 300), rng.uniform(-0.05, 0.05, 300), np.full(300, 0.84)]
    front = np.c_[np.full(200, 0.40), rng.uniform(-0.05, 0.05, 200), rng.uniform(0.75, 0.84, 200)]
    cloud = np.r_[top, front, [[0.9, 0.9, 0.8]], [[np.nan, 0.0, 0.8]], [[0.44, 0.0, 0.70]]]  # a stray, a hole, below
    boxes = column_boxes(cloud, floor_z=0.74, cell=0.03)
    c, h = np.array([b[0] for b in boxes]), np.array([b[1] for b in boxes])
    assert np.allclose(c[:, 2] - h[:, 2], 0.74) and np.all(c[:, 2] + h[:, 2] <= 0.84 + 1e-9)
    pts = np.r_[top, front]
    inside = np.all(np.abs(pts[:, None, :] - c[None]) <= h[None] + 1e-9, axis=2).any(axis=1)
    assert inside.all()
    assert not np.any(np.all(np.abs(np.array([0.9, 0.9, 0.78]) - c) <= h, axis=1))  # the stray made no box
    assert h[:, :2].max() <= 0.015 + 1e-9  # no wider than a cell
    with pytest.raises(InvalidInputError, match="positive cell"):
        column_boxes(pts, 0.74, cell=0.0)
    assert column_boxes(np.zeros((0, 3)), 0.74) == ()

    # a margin grows every box sideways and upwards by itself; the boxes still stand on the support
    grown = column_boxes(cloud, floor_z=0.74, cell=0.03, margin=0.02)
    cg, hg = np.array([b[0] for b in grown]), np.array([b[1] for b in grown])
    assert np.allclose(hg[:, :2], h[:, :2] + 0.02) and np.allclose(cg[:, 2] + hg[:, 2], c[:, 2] + h[:, 2] + 0.02)
    assert np.allclose(cg[:, 2] - hg[:, 2], 0.74)
    with pytest.raises(InvalidInputError, match=r"margin in \[0, 0.2\] m"):
        column_boxes(pts, 0.74, margin=-0.01)
