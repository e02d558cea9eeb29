"""Class-agnostic proposals from RGB-D: one per object standing on the table, parts kept together, touching objects
split, nothing for what floats above the table or reaches in from beyond it."""

import dataclasses

import numpy as np
import pytest

from _perception_scene import iou, kinematics, placed, truth
from hero.errors import InvalidInputError
from hero.perception.proposals import ProposalConfig, propose_objects
from hero.perception.table import fit_table

# objects of several parts: a plant's head over its pot, a dog's head and ears over its body, a kettle with its spout
# behind the lid and its handle, a broccoli lying with its stem beside the floret
PARTS = (
    ("piranha_plant", 0.45, 0.24, 0.3),
    ("broccoli", 0.44, 0.0, 0.4),
    ("toy_dog", 0.47, -0.25, 2.0),
    ("kettle", 0.70, 0.05, 0.0),
)
# and two boxes that are no objects on the table: one hangs 9 cm above it, one rests on the near edge, mostly off the
# table (as the robot's forearm would)
NOT_OBJECTS = (((0.62, -0.10, 0.86), (0.03, 0.03, 0.03)), ((0.29, 0.12, 0.77), (0.07, 0.03, 0.03)))


def _proposals(objects=PARTS, boxes=NOT_OBJECTS):
    setup, plant, frame = placed(objects, boxes=boxes)
    table = fit_table(frame, floor_height=_floor(plant))
    return plant, frame, table, propose_objects(frame, table)


def _floor(plant) -> float:
    """The floor below the base as the robot knows it: its standing pelvis height from the encoders."""
    return -float(kinematics().standing_pelvis_pose(plant.read().q)[2, 3])


def test_each_object_of_several_parts_is_one_proposal():
    plant, frame, _, props = _proposals()
    seen = truth(plant)
    assert len(props) == len(PARTS)  # nothing for the floating box nor the one reaching in over the edge
    for name, *_ in PARTS:
        best = max(props, key=lambda p: iou(p.mask, seen[name]))
        assert iou(best.mask, seen[name]) >= 0.85, name
    for p in props:  # each proposal is one object, its points where its pixels are
        shares = [(p.mask & m).sum() / p.pixels for m in seen.values()]
        assert max(shares) >= 0.95
        assert len(p.points) == p.pixels and p.points.shape[1] == 3
        x0, y0, x1, y1 = p.box
        rows, cols = np.nonzero(p.mask)
        assert (x0, y0, x1, y1) == (cols.min(), rows.min(), cols.max() + 1, rows.max() + 1)


def test_proposal_geometry_is_the_objects_size_on_the_table():
    plant, frame, table, props = _proposals()
    seen = truth(plant)
    dog = max(props, key=lambda p: iou(p.mask, seen["toy_dog"]))
    assert dog.height == pytest.approx(0.21, abs=0.01)  # the toy dog stands 21 cm tall
    assert dog.base <= ProposalConfig().support_gap
    kettle = max(props, key=lambda p: iou(p.mask, seen["kettle"]))
    assert 0.10 <= kettle.extent[0] <= 0.25 and kettle.distance > dog.distance  # 12 cm across, farther back


def test_touching_objects_of_different_colours_are_split():
    # a blue tin of spam and a red game cartridge touching side to side, their front faces flush: across the contact
    # the depth runs on without a step
    objs = (("spam", 0.45, -0.01, 0.0), ("game_cartridge", 0.4625, -0.01 + 0.028 + 0.0165, 0.0))
    plant, frame, _, props = _proposals(objs, boxes=())
    seen = truth(plant)
    for name, *_ in objs:
        assert max(iou(p.mask, seen[name]) for p in props) >= 0.8, name
    assert len(props) == 2
    # joined by depth alone they are one: the colour step is what splits them
    joined = propose_objects(frame, fit_table(frame, floor_height=_floor(plant)), ProposalConfig(colour_step=2.0))
    assert len(joined) == 1


def test_without_depth_where_the_objects_were_there_are_no_proposals_and_bad_settings_are_refused():
    plant, frame, table, props = _proposals()
    empty = frame.depth.copy()
    for p in props:
        empty[p.mask] = 0.0  # no return where the objects were
    assert propose_objects(dataclasses.replace(frame, depth=empty), table) == []
    with pytest.raises(InvalidInputError, match="min_height"):
        ProposalConfig(min_height=0.5, max_height=0.4)
    with pytest.raises(InvalidInputError, match="colour_step"):
        ProposalConfig(colour_step=0.0)


def test_depth_holes_leave_each_object_one_proposal():
    plant, frame, table, props = _proposals()
    seen = truth(plant)
    rng = np.random.default_rng(3)
    depth = frame.depth.copy()
    depth[rng.random(depth.shape) < 0.1] = 0.0  # 10 % of pixels without depth, as a D435i on dark or shiny surfaces
    holed = propose_objects(dataclasses.replace(frame, depth=depth), table)
    assert len(holed) == len(PARTS)
    for name, *_ in PARTS:
        assert max(iou(p.mask, seen[name]) for p in holed) >= 0.75, name
