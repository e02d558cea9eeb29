"""Detectors: the oracle's open-vocabulary ranking over the simulator's segmentation (MiniLM, refusal) and the real
Grounding DINO / OWLv2 code paths with tiny offline models."""

import numpy as np
import pytest

from _perception_scene import placed, truth
from _tiny_models import grounding_dino, owlv2
from hero.errors import InvalidInputError, ModelNotFoundError
from hero.perception.detector import (
    Detection,
    Detector,
    GroundingDinoDetector,
    Owlv2Detector,
    check_query,
)
from hero.perception.oracle import OracleDetector, SceneLabels

CANS = (
    ("coke_can", 0.45, 0.10, 0.0),
    ("black_can", 0.50, -0.05, 0.0),
    ("chip_can", 0.62, 0.15, 0.0),
    ("water_bottle", 0.60, -0.15, 0.0),
)
APPLES = (("red_apple", 0.46, 0.08, 0.0), ("green_apple", 0.47, -0.08, 0.0))


def _oracle(objects):
    setup, plant, frame = placed(objects)
    det = OracleDetector(SceneLabels.from_model(plant.privileged.model), plant.head_camera)
    det.warm_up()
    return det, plant, frame


@pytest.mark.parametrize("query", ["coke can", "the red soda can", "red coke can", "a can of Coca-Cola"])
def test_paraphrases_of_the_coke_can_pick_the_coke_can(query):
    det, plant, frame = _oracle(CANS)
    found = det.detect(frame, query)
    assert found and found[0].label == "coke_can"
    assert isinstance(det, Detector) and all(a.score >= b.score for a, b in zip(found, found[1:]))
    rows, cols = np.nonzero(truth(plant)["coke_can"])  # the box is the can's pixels' bounding box
    assert found[0].box == (cols.min(), rows.min(), cols.max() + 1, rows.max() + 1)


def test_other_objects_of_the_same_kind_are_told_apart():
    det, _, frame = _oracle(CANS)
    assert det.detect(frame, "the black can")[0].label == "black_can"
    assert det.detect(frame, "pringles chips")[0].label == "chip_can"
    assert det.detect(frame, "water")[0].label == "water_bottle"


@pytest.mark.parametrize("query", ["a purple elephant", "asdf qwerty", "the weather tomorrow", "banana", "a red pen"])
def test_queries_that_match_nothing_in_view_are_refused(query):
    det, _, frame = _oracle(CANS)
    assert det.detect(frame, query) == []
    ranked = det.scores(frame, query)
    assert len(ranked) == 4 and ranked[0][1] < det.cfg.min_score


def test_the_apple_pair_follows_the_colour_word():
    det, _, frame = _oracle(APPLES)
    for want, other in (("red_apple", "green apple"), ("green_apple", "red apple")):
        assert det.detect(frame, want.replace("_", " "))[0].label == want
        assert det.detect(frame, other)[0].label != want
    assert det.detect(frame, "banana") == [] and det.detect(frame, "strawberry") == []


def test_bad_queries_and_boxes():
    for q in ("", "   ", "1234", "x" * 300):
        with pytest.raises(InvalidInputError):
            check_query(q)
    assert check_query("  red   apple ") == "red apple"
    with pytest.raises(InvalidInputError, match="x1 > x0"):
        Detection((10, 10, 5, 20), 0.5, "x")


@pytest.fixture(scope="module")
def tiny_dirs(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny_detectors")
    return grounding_dino(root / "gdino"), owlv2(root / "owlv2")


@pytest.mark.parametrize("which", ["gdino", "owlv2"])
def test_transformers_detectors_run_end_to_end_from_a_local_directory(tiny_dirs, which):
    _, _, frame = placed(CANS)
    path = tiny_dirs[0] if which == "gdino" else tiny_dirs[1]
    det = (
        GroundingDinoDetector(path, box_threshold=0.0, text_threshold=0.0)
        if which == "gdino"
        else Owlv2Detector(path, threshold=0.0)
    )
    assert isinstance(det, Detector)
    found = det.detect(frame, "red coke can")
    assert found, "with a zero threshold the random model must return boxes"
    for d in found:
        x0, y0, x1, y1 = d.box
        assert 0 <= x0 < x1 <= 640 and 0 <= y0 < y1 <= 480 and 0.0 <= d.score <= 1.0
    assert all(a.score >= b.score for a, b in zip(found, found[1:]))
    if which == "gdino":
        assert "red" in found[0].label  # the phrase comes from the query's tokens
        det.box_threshold = 1.0
    else:
        det.threshold = 1.0
    assert det.detect(frame, "red coke can") == []  # nothing clears the threshold: refused


def test_missing_weights_name_the_directory(tmp_path):
    with pytest.raises(ModelNotFoundError, match="config.json"):
        GroundingDinoDetector(tmp_path / "nope")
    with pytest.raises(InvalidInputError, match="box_threshold"):
        GroundingDinoDetector(tmp_path, box_threshold=2.0)
