"""The embedded recogniser and matcher: the shipped weights recognise rendered objects they were not trained on, the
query is read against the catalogue's descriptions only, a proposal is chosen by recognition and words together,
and what is not in view is refused."""

import dataclasses

import numpy as np
import pytest
import torch

from _perception_scene import iou, kinematics, placed, truth
from hero.errors import InvalidInputError, ModelNotFoundError, NoMatchError
from hero.perception import recognition
from hero.perception.proposals import propose_objects
from hero.perception.recognition import (
    CLASSES,
    CROP_SIZE,
    DescriptionMatcher,
    EmbeddedDetector,
    MatchConfig,
    QueryReading,
    Recognizer,
    crop_proposal,
    embedded_pipeline,
    read_meta,
    shipped_weights,
)
from hero.perception.table import fit_table
from hero.sim.objects import OBJECTS

# on the table: two cans, two apples (the colour words tell each pair apart)
CLUTTER = (
    ("coke_can", 0.44, 0.12, 0.4),
    ("black_can", 0.52, -0.02, 1.0),
    ("red_apple", 0.62, 0.16, 0.0),
    ("green_apple", 0.45, -0.16, 0.0),
)


@pytest.fixture(scope="module")
def detector():
    det = EmbeddedDetector()
    det.warm_up()
    return det


def _table(plant, frame):
    return fit_table(frame, floor_height=-float(kinematics().standing_pelvis_pose(plant.read().q)[2, 3]))


def test_the_shipped_weights_recognise_objects_in_views_never_trained_on():
    """Scenes drawn as the training scenes are, from seeds after the training's (10 000 – 10 899)."""
    from hero.train.recognizer import RecognizerDataConfig, TrainingScene, render_shard

    rec = Recognizer()
    assert rec.crop_size == CROP_SIZE and rec.path == shipped_weights()
    meta = read_meta()
    assert meta["data"]["scene_seeds"][0] >= 10_000 and meta["data"]["crops"] > 1000  # how the weights were made
    scene = TrainingScene()
    try:
        data = render_shard(scene, range(20_000, 20_006), RecognizerDataConfig(views=2))
    finally:
        scene.close()
    assert len(data["labels"]) >= 20
    pred = rec.probabilities(data["images"], data["features"]).argmax(axis=1)
    assert (pred == data["labels"]).mean() >= 0.8


def test_the_matcher_reads_descriptions_never_the_catalogue_query_strings(monkeypatch):
    m = DescriptionMatcher()
    before = m.similarities("the red soda can")
    renamed = tuple(dataclasses.replace(o, query=f"object {i}") for i, o in enumerate(OBJECTS))
    monkeypatch.setattr(recognition, "OBJECTS", renamed)
    after = DescriptionMatcher(m.embedder).similarities("the red soda can")
    assert np.array_equal(before[0], after[0]) and np.array_equal(before[1], after[1])
    words = QueryReading.of(m, "the red soda can", MatchConfig().temperature)
    assert OBJECTS[int(np.argmax(words.names))].name == "coke_can" and words.catalogue > 0.9
    assert QueryReading.of(m, "a banana", MatchConfig().temperature).catalogue < 0.5  # a thing outside the catalogue


@pytest.mark.parametrize(
    "query,want",
    [
        ("the red soda can", "coke_can"),
        ("the black drink can", "black_can"),
        ("the green fruit", "green_apple"),
        ("a shiny red apple", "red_apple"),
    ],
)
def test_the_queried_object_is_detected_with_its_mask(detector, query, want):
    setup, plant, frame = placed(CLUTTER)
    found = detector.detect(frame, query, _table(plant, frame))
    assert found and found[0].label == want
    assert iou(found[0].mask, truth(plant)[want]) >= 0.85
    assert all(a.score >= b.score for a, b in zip(found, found[1:])) and 0.0 < found[0].score <= 1.0


@pytest.mark.parametrize(
    "query", ["a banana", "the laptop", "a purple elephant", "the electric kettle", "the orange mug", "asdf qwerty"]
)
def test_what_is_not_in_view_is_refused(detector, query):
    setup, plant, frame = placed(CLUTTER)
    assert detector.detect(frame, query, _table(plant, frame)) == []
    assert len(detector.scores(frame, query)) == len(CLUTTER)  # every proposal ranked, none plausible


def test_the_pipeline_grasps_the_queried_object_and_refuses_with_the_best_candidate():
    from hero.sim.privileged import audit

    setup, plant, frame = placed(CLUTTER)
    pipe = embedded_pipeline()
    floor = -float(kinematics().standing_pelvis_pose(plant.read().q)[2, 3])
    with audit() as reads:
        res = pipe.run(frame, "the green fruit", floor_height=floor)
    assert reads == []  # nothing of the simulator's truth: the frame is all it sees
    assert res.detection.label == "green_apple" and iou(res.mask, truth(plant)["green_apple"]) >= 0.85
    assert {"table", "detect", "segment", "cloud", "propose", "select"} <= set(res.timings)
    with pytest.raises(NoMatchError, match="no object in view matches 'a pair of scissors'") as exc:
        pipe.run(frame, "a pair of scissors", floor_height=floor)
    assert exc.value.best_label in {o.name for o in OBJECTS}


def test_crops_show_the_proposal_on_grey_with_its_mask():
    setup, plant, frame = placed(CLUTTER)
    props = propose_objects(frame, _table(plant, frame))
    crop = crop_proposal(frame.rgb, props[0])
    assert crop.shape == (4, CROP_SIZE, CROP_SIZE) and crop.dtype == np.uint8
    inside, outside = crop[3] > 127, crop[3] == 0
    assert inside.mean() > 0.2 and outside.any()
    assert np.all(crop[:3][:, outside] == 128)  # the background is grey, not the table


def test_bad_weights_and_settings_are_refused(tmp_path):
    with pytest.raises(ModelNotFoundError, match="hero train recognizer"):
        Recognizer(tmp_path / "missing.pt")
    bad = tmp_path / "other.pt"
    torch.save({"state_dict": {}, "classes": ["a", "b"], "features": [], "crop_size": 64}, bad)
    with pytest.raises(InvalidInputError, match="other classes"):
        Recognizer(bad)
    for kw in ({"min_score": 1.5}, {"temperature": 0.0}, {"min_similarity": 2.0}, {"min_catalogue": -0.1}):
        with pytest.raises(InvalidInputError):
            MatchConfig(**kw)
    assert CLASSES[-1] == "other" and len(CLASSES) == len(OBJECTS) + 1
