"""Segmenters: the oracle's segmentation inside a box, the box segmenter from depth (the proposal that fills the box),
and SAM through transformers (tiny offline model)."""

import numpy as np
import pytest

from _perception_scene import iou, kinematics, placed, truth
from _tiny_models import sam
from hero.errors import InvalidInputError, ModelNotFoundError, PerceptionError
from hero.perception.oracle import OracleSegmenter, SceneLabels
from hero.perception.segmenter import BoxSegmenter, SamSegmenter, Segmenter
from hero.perception.table import fit_table

CANS = (
    ("coke_can", 0.45, 0.10, 0.0),
    ("black_can", 0.50, -0.05, 0.0),
    ("chip_can", 0.62, 0.15, 0.0),
    ("water_bottle", 0.60, -0.15, 0.0),
)


def _table(plant, frame):
    """The table from depth, with the floor where the robot's standing pose puts it (as the pipeline fits it)."""
    return fit_table(frame, floor_height=-float(kinematics().standing_pelvis_pose(plant.read().q)[2, 3]))


def _box(mask: np.ndarray, grow: int = 0) -> tuple[float, float, float, float]:
    rows, cols = np.nonzero(mask)
    return (cols.min() - grow, rows.min() - grow, cols.max() + 1 + grow, rows.max() + 1 + grow)


def test_oracle_segmenter_returns_the_boxed_objects_pixels():
    setup, plant, frame = placed(CANS)
    seg = OracleSegmenter(SceneLabels.from_model(plant.privileged.model), plant.head_camera)
    assert isinstance(seg, Segmenter)
    for name, m in truth(plant).items():
        mask = seg.segment(frame, _box(m))
        assert mask.dtype == bool and mask.shape == (480, 640)
        assert (mask & ~m).sum() == 0 and (mask & m).sum() == m.sum(), name
    with pytest.raises(PerceptionError, match="no object inside the box"):
        seg.segment(frame, (0, 0, 40, 40))  # the floor beyond the table


@pytest.mark.parametrize("grow", [0, 15])
def test_box_segmenter_gives_the_object_that_fills_the_box(grow):
    setup, plant, frame = placed(CANS)
    seg, table = BoxSegmenter(), _table(plant, frame)
    assert isinstance(seg, Segmenter)
    for name, m in truth(plant).items():
        mask = seg.segment(frame, _box(m, grow), table=table)
        assert iou(mask, m) >= 0.85, name


def test_box_segmenter_refuses_a_box_on_the_bare_table():
    setup, plant, frame = placed(CANS)
    m = truth(plant)["coke_can"]
    x0, y0, x1, y1 = _box(m)
    with pytest.raises(PerceptionError, match="fills the box"):
        BoxSegmenter().segment(frame, (x0, y1 + 40, x1, y1 + 80), table=_table(plant, frame))  # the table in front
    with pytest.raises(InvalidInputError, match="x1 > x0"):
        BoxSegmenter().segment(frame, (10, 10, 5, 20))


def test_sam_runs_end_to_end_from_a_local_directory(tmp_path):
    setup, plant, frame = placed(CANS)
    seg = SamSegmenter(sam(tmp_path / "sam"))
    mask = seg.segment(frame, _box(truth(plant)["coke_can"]))
    assert mask.shape == (480, 640) and mask.dtype == bool and mask.any()
    with pytest.raises(ModelNotFoundError):
        SamSegmenter(tmp_path / "missing")
