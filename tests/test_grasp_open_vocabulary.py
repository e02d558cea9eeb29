"""`hero grasp` through the open-vocabulary detectors from local weight folders: tiny randomly initialised Grounding
DINO / OWLv2 (and SAM) models run a whole episode to a clean outcome, and summary.json records the chain that ran."""

import json

import pytest

from _tiny_models import grounding_dino, owlv2, sam
from hero.cli.main import main
from hero.tasks.grasp import FAILURES


@pytest.mark.slow
@pytest.mark.parametrize("chain", ["grounding-dino + sam", "owlv2"])
def test_hero_grasp_runs_an_episode_through_local_open_vocabulary_models(tmp_path, capsys, chain):
    detector = chain.split(" + ")[0]
    weights = grounding_dino(tmp_path / "gd") if detector == "grounding-dino" else owlv2(tmp_path / "ow")
    args = [
        "grasp",
        "red coke can",
        "--scene",
        "standard",
        "--perception",
        detector,
        "--detector-model",
        str(weights),
        "--out",
        str(tmp_path / "run"),
    ]
    if "sam" in chain:
        args += ["--segmenter", "sam", "--segmenter-model", str(sam(tmp_path / "sam"))]
    rc = main(args)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["perception"] == chain
    assert (rc == 0 and summary["success"]) or (rc in (3, 4) and summary["failure_reason"] in FAILURES)
    assert "Traceback" not in capsys.readouterr().err
