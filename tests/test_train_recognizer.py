"""`hero train recognizer`: rendered training views labelled from the segmentation, seeds kept apart from the
benchmarks', a checkpoint the embedded chain loads, resuming from the rendered shards."""

import json

import numpy as np
import pytest

from hero.cli.main import main
from hero.errors import InvalidInputError
from hero.perception.recognition import CLASSES, OTHER, Recognizer
from hero.train.recognizer import RecognizerDataConfig, label_proposal


def test_quick_training_writes_weights_the_chain_loads_and_resumes(tmp_path):
    out = tmp_path / "rec"
    assert main(["train", "recognizer", "--quick", "--out", str(out)]) == 0
    meta = json.loads((out / "recognizer.json").read_text())
    assert meta["data"]["scene_seeds"] == [10_000, 10_001] and meta["data"]["crops"] > 0
    assert meta["parameters"] > 50_000 and meta["render_wall_s"] > 0 and "train recognizer" in meta["command"]
    rec = Recognizer(out / "recognizer.pt")
    probs = rec.probabilities(np.zeros((2, 4, rec.crop_size, rec.crop_size), np.uint8), np.zeros((2, 6), np.float32))
    assert probs.shape == (2, len(CLASSES)) and np.allclose(probs.sum(axis=1), 1.0)
    shards = sorted((out / "data").glob("shard_*.npz"))
    stamp = [s.stat().st_mtime_ns for s in shards]
    assert main(["train", "recognizer", "--quick", "--out", str(out)]) == 0  # the shards are reused, not re-rendered
    assert [s.stat().st_mtime_ns for s in shards] == stamp


def test_training_seeds_stay_clear_of_the_benchmarks():
    with pytest.raises(InvalidInputError, match="benchmarks' seeds"):
        RecognizerDataConfig(first_seed=0, scenes=50)
    with pytest.raises(InvalidInputError, match="benchmarks' seeds"):
        RecognizerDataConfig(first_seed=900, scenes=200)
    assert main(["train", "recognizer", "--first-seed", "100", "--scenes", "3"]) == 2


def test_proposals_are_labelled_by_the_object_they_cover():
    classes = np.full((10, 10), -1)
    classes[2:8, 2:5] = 3  # one object
    classes[2:8, 5:8] = 7  # another, touching it
    other = CLASSES.index(OTHER)
    one = np.zeros((10, 10), bool)
    one[2:8, 2:5] = True
    assert label_proposal(one, classes) == 3
    both = np.zeros((10, 10), bool)
    both[2:8, 2:8] = True
    assert label_proposal(both, classes) is None  # mixed: left out
    table = np.zeros((10, 10), bool)
    table[0:2, :] = True
    assert label_proposal(table, classes) == other  # a fragment of the table
    sliver = np.zeros((10, 10), bool)
    sliver[2:3, 2:5] = True
    assert label_proposal(sliver, classes) is None  # too little of the object (IoU < 0.5)
