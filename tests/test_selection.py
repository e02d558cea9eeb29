"""Grasp selection rules (paper appendix "Grasp Selection") on hand-made grasps with known answers."""

import numpy as np
import pytest

from hero.errors import InvalidInputError, NoGraspError
from hero.perception.grasp_proposer import Grasp
from hero.perception.selection import (
    ObjectGeometry,
    SelectionConfig,
    approach_elevation_deg,
    choose_hand,
    narrowing,
    select_grasp,
)
from hero.robot.g1 import Hand

UP = np.array([0.0, 0.0, 1.0])


def grasp(approach, position, score, closing=(0.0, 0.0, 1.0)):
    a = np.asarray(approach, float)
    a /= np.linalg.norm(a)
    y = np.asarray(closing, float)
    y = y - (y @ a) * a
    if np.linalg.norm(y) < 1e-6:
        y = np.cross(a, [1.0, 0, 0]) if abs(a[0]) < 0.9 else np.cross(a, [0, 1.0, 0])
    y /= np.linalg.norm(y)
    T = np.eye(4)
    T[:3, :3] = np.c_[a, y, np.cross(a, y)]
    T[:3, 3] = position
    return Grasp(T, 0.05, score)


def geometry(centroid=(0.45, -0.15, 0.05), support=0.0, top=0.12):
    return ObjectGeometry(np.array(centroid, float), support, top, UP)


def test_hand_is_chosen_by_the_objects_side():
    assert choose_hand(geometry((0.4, -0.1, 0.05))) is Hand.RIGHT
    assert choose_hand(geometry((0.4, 0.1, 0.05))) is Hand.LEFT


def test_grasps_from_the_side_opposite_the_hand_are_dropped():
    g = geometry()
    hand_pos = np.array([0.2, -0.35, 0.0])  # right palm, right of the object
    from_right = grasp([0.3, 1.0, 0.0], [0.45, -0.15, 0.06], 0.5)  # approaching leftwards = from the hand's side
    from_left = grasp([0.3, -1.0, 0.0], [0.45, -0.15, 0.06], 0.99)  # would have to go round the object
    sel = select_grasp([from_left, from_right], g, Hand.RIGHT, hand_pos)
    assert sel.grasp is from_right and sel.counts["side"] == 1
    with pytest.raises(NoGraspError, match="opposite the right hand"):
        select_grasp([from_left], g, Hand.RIGHT, hand_pos)


def test_grasps_from_behind_the_object_are_dropped():
    g = geometry()
    hand_pos = np.array([0.1, -0.2, 0.0])  # right palm, in front of and a little right of the object
    behind = grasp([-0.7, 0.07, -0.71], [0.45, -0.15, 0.06], 0.99)  # the gripper beyond the object
    front = grasp([0.95, 0.3, 0.0], [0.45, -0.15, 0.06], 0.5)  # from the front, the hand's side
    sel = select_grasp([behind, front], g, Hand.RIGHT, hand_pos)
    assert sel.grasp is front and sel.counts["side"] == 1


def test_grasps_too_high_or_too_low_for_the_objects_height_are_dropped():
    g = geometry(support=0.0, top=0.12)  # 12 cm tall: keep centres in [2, 10.2] cm
    low = grasp([1, 0, 0], [0.45, -0.15, 0.01], 0.99)
    high = grasp([1, 0, 0], [0.45, -0.15, 0.115], 0.98)
    mid = grasp([1, 0, 0], [0.45, -0.15, 0.06], 0.2)
    sel = select_grasp([low, high, mid], g, Hand.RIGHT, np.array([0.2, -0.35, 0.0]))
    assert sel.grasp is mid and sel.counts["height"] == 1
    with pytest.raises(NoGraspError, match="between 2.0 and 10.2 cm"):
        select_grasp([low, high], g, Hand.RIGHT, np.array([0.2, -0.35, 0.0]))


def test_the_most_table_parallel_grasp_wins_then_the_score():
    g = geometry()
    hand = np.array([0.2, -0.35, 0.0])
    top_down = grasp([0, 0, -1], [0.45, -0.15, 0.06], 0.99)
    tilted = grasp([1, 0, -0.5], [0.45, -0.15, 0.06], 0.9)  # 26.6° down
    level_low = grasp([1, 0.05, 0], [0.45, -0.15, 0.06], 0.3)
    level_high = grasp([1, 0.1, -0.1], [0.45, -0.15, 0.06], 0.6)  # 5.7° down, within the 10° tolerance
    sel = select_grasp([top_down, tilted, level_low, level_high], g, Hand.RIGHT, hand)
    assert sel.grasp is level_high and sel.counts["parallel"] == 2
    assert approach_elevation_deg(level_high, UP) == pytest.approx(5.7, abs=0.1)
    assert select_grasp([top_down, tilted], g, Hand.RIGHT, hand).grasp is tilted


def test_geometry_from_depth_points_and_bad_config():
    pts = np.random.default_rng(0).uniform([0.4, -0.2, 0.74], [0.46, -0.14, 0.86], (500, 3))
    g = ObjectGeometry.from_points(pts, UP, 0.74)
    assert g.height == pytest.approx(0.12, abs=0.002) and np.allclose(g.centroid, [0.43, -0.17, 0.80], atol=0.01)
    with pytest.raises(NoGraspError):
        ObjectGeometry.from_points(np.full((3, 3), np.nan), UP, 0.0)
    with pytest.raises(NoGraspError, match="no collision-free grasp"):
        select_grasp([], g, Hand.RIGHT, np.zeros(3))
    with pytest.raises(InvalidInputError):
        SelectionConfig(height_band=(0.9, 0.1))


def _front_half(points, camera=(0.0, 0.0, 0.5)):
    """The points a camera at ``camera`` sees of a convex body centred at the origin (normals facing it)."""
    d = np.asarray(camera) - points
    return points[np.einsum("ij,ij->i", points, d) > 0]


def test_raised_contacts_on_a_sphere_lie_where_it_narrows():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(20000, 3))
    p = 0.038 * p / np.linalg.norm(p, axis=1, keepdims=True) + [0.4, 0.0, 0.0]
    p = _front_half(p - [0.4, 0, 0], camera=(-0.4, 0.0, 0.5)) + [0.4, 0, 0]
    axis = np.array([0.0, 1.0, 0.0])
    assert narrowing(p, axis, UP, 0.0, 0.003) < 0.02  # at its widest part a few millimetres change nothing
    # a 1 cm slice 1.5 cm above the equator is widest at its lower edge: 1 − √(3.8² − 1²) / 3.8 = 3.5 % narrower
    assert narrowing(p, axis, UP, 0.0, 0.015) == pytest.approx(0.035, abs=0.01)
    assert narrowing(p, axis, UP, 0.0, 0.025) == pytest.approx(1 - np.sqrt(3.8**2 - 2**2) / 3.8, abs=0.01)
    assert narrowing(p, axis, UP, 0.015, -0.015) == 0.0  # lower contacts: wider, never negative


def test_a_box_or_an_unmeasurable_slice_does_not_narrow():
    rng = np.random.default_rng(1)
    box = rng.uniform([-0.025, -0.025, 0.0], [0.025, 0.025, 0.05], size=(5000, 3))
    assert narrowing(box, [0.0, 1.0, 0.0], UP, 0.02, 0.015) < 0.02
    assert narrowing(box, [0.0, 0.0, 1.0], UP, 0.02, 0.015) == 0.0  # a vertical closing axis has no width
    assert narrowing(box[:5], [0.0, 1.0, 0.0], UP, 0.02, 0.015) == 0.0  # too few points to tell
    assert narrowing(box, [0.0, 1.0, 0.0], UP, 0.02, 0.2) == 0.0  # above the object: nothing to compare
