"""Segmenters: the simulator's segmentation inside a box, and SAM through transformers (tiny offline model)."""

import numpy as np
import pytest
from _perception_scene import rendered
from _tiny_models import sam

from hero.errors import ModelNotFoundError, PerceptionError
from hero.perception.detector import SimulatorDetector
from hero.perception.segmenter import SamSegmenter, Segmenter, SimulatorSegmenter
from hero.perception.sim_labels import SceneLabels


def test_simulator_segmenter_returns_the_boxed_objects_pixels():
    setup, plant, frame = rendered("clutter_cans")
    labels = SceneLabels.from_model(plant.model)
    seg = SimulatorSegmenter(labels)
    assert isinstance(seg, Segmenter)
    obj = labels.object_image(frame.segmentation)
    for i, o in enumerate(labels.objects):
        truth = obj == i
        if truth.sum() < 50:
            continue
        rows, cols = np.nonzero(truth)
        mask = seg.segment(frame, (cols.min(), rows.min(), cols.max() + 1, rows.max() + 1))
        assert mask.dtype == bool and mask.shape == (480, 640)
        assert (mask & ~truth).sum() == 0 and (mask & truth).sum() == truth.sum(), o.name


def test_box_on_the_bare_table_is_an_error():
    _, plant, frame = rendered("standard")
    with pytest.raises(PerceptionError, match="no object inside the box"):
        SimulatorSegmenter(SceneLabels.from_model(plant.model)).segment(frame, (0, 0, 40, 40))


def test_sam_runs_end_to_end_from_a_local_directory(tmp_path):
    _, plant, frame = rendered("standard")
    labels = SceneLabels.from_model(plant.model)
    box = SimulatorDetector(labels).candidates(frame)[0][1]
    seg = SamSegmenter(sam(tmp_path / "sam"))
    mask = seg.segment(frame, box)
    assert mask.shape == (480, 640) and mask.dtype == bool and mask.any()
    with pytest.raises(ModelNotFoundError):
        SamSegmenter(tmp_path / "missing")
