"""The perception chain end to end on rendered scenes, and `hero perceive`."""

import json

import numpy as np
import pytest

from _perception_scene import floor_height, pipeline_for, rendered, to_world
from hero.cli.main import main
from hero.errors import NoMatchError
from hero.robot.g1 import Hand


@pytest.mark.parametrize("scene", ["standard", "clutter_cans", "apple_pair_green"])
def test_the_chain_picks_a_grasp_on_the_queried_object(scene):
    setup, plant, frame = rendered(scene)
    pipe = pipeline_for(scene)
    res = pipe.run(frame, setup.query, floor_height=floor_height(plant))
    assert res.detection.label == setup.target
    target = setup.placement(setup.target)
    p = to_world(plant, res.selection.grasp.position)
    assert np.hypot(p[0] - target.x, p[1] - target.y) < target.spec.footprint_radius  # on the object
    assert target.z < p[2] < target.z + target.spec.height
    assert res.geometry.height == pytest.approx(target.spec.height, abs=0.015)  # gravity-aligned, from depth
    assert res.dex3.hand is (Hand.RIGHT if target.y < 0 else Hand.LEFT)
    assert abs(res.dex3.yaw_deg) <= 70.0 + 1e-9
    assert set(res.timings) == {"table", "detect", "segment", "cloud", "propose", "select", "retarget"}
    json.dumps(res.summary())  # JSON-ready


def test_a_query_for_nothing_in_view_is_refused_with_the_best_candidate():
    setup, plant, frame = rendered("clutter_cans")
    with pytest.raises(NoMatchError, match="no object in view matches 'a purple elephant'") as exc:
        pipeline_for("clutter_cans").run(frame, "a purple elephant", floor_height=floor_height(plant))
    assert exc.value.best_label is not None and exc.value.best_score < 0.55


def test_hero_perceive_writes_the_annotated_image_depth_and_json(tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["perceive", "the red soda can", "--scene", "clutter_cans", "--out", str(out)]) == 0
    for f in ("annotated.png", "rgb.png", "depth.png", "mask.png", "perception.json"):
        assert (out / f).is_file(), f
    rec = json.loads((out / "perception.json").read_text())
    assert rec["success"] and rec["object"] == "coke_can" and rec["detected_target"]
    assert rec["command"].startswith("hero perceive 'the red soda can' --scene clutter_cans")
    assert rec["hand"] in ("left", "right") and len(rec["T_base_palm"]) == 4
    import imageio.v2 as imageio

    depth = imageio.imread(out / "depth.png")
    assert depth.dtype == np.uint16 and 400 < np.median(depth[depth > 0]) < 2000  # millimetres
    assert "perception" in capsys.readouterr().out


def test_hero_perceive_bad_input(tmp_path, capsys):
    assert main(["perceive", "a purple elephant", "--scene", "clutter_cans", "--out", str(tmp_path / "n")]) == 3
    assert "no object in view matches" in capsys.readouterr().err
    assert json.loads((tmp_path / "n" / "perception.json").read_text())["failure"] == "NoMatchError"
    assert main(["perceive", "apple", "--scene", "moon"]) == 2
    assert "valid scenes" in capsys.readouterr().err
    assert main(["perceive", "", "--out", str(tmp_path / "e")]) == 2
    assert main(["perceive", "--list-scenes"]) == 0
    assert "clutter_cans" in capsys.readouterr().out


def test_hero_perceive_runs_the_transformers_models_from_local_directories(tmp_path, capsys):
    from _tiny_models import grounding_dino, sam

    gd, sm = grounding_dino(tmp_path / "gd"), sam(tmp_path / "sam")
    out = tmp_path / "real"
    # a random Grounding DINO scores its boxes ~1 or ~0: the chain either runs through or refuses cleanly
    rc = main(
        [
            "perceive",
            "red coke can",
            "--scene",
            "standard",
            "--perception",
            "grounding-dino",
            "--detector-model",
            str(gd),
            "--segmenter",
            "sam",
            "--segmenter-model",
            str(sm),
            "--out",
            str(out),
        ]
    )
    rec = json.loads((out / "perception.json").read_text())
    assert "--perception grounding-dino" in rec["command"]
    assert (rc == 0 and rec["success"]) or (rc == 3 and not rec["success"])
    assert main(["perceive", "red coke can", "--perception", "owlv2", "--out", str(tmp_path / "x")]) == 2
    assert "--detector-model" in capsys.readouterr().err


def test_depth_holes_and_nans_do_not_break_the_chain():
    import dataclasses

    setup, plant, frame = rendered("standard")
    rng = np.random.default_rng(0)
    depth = frame.depth.copy()
    holes = rng.random(depth.shape)
    depth[holes < 0.15] = np.nan  # 15 % NaN, 15 % no return, as a D435i shows on shiny or dark surfaces
    depth[(holes >= 0.15) & (holes < 0.30)] = 0.0
    res = pipeline_for("standard").run(dataclasses.replace(frame, depth=depth), setup.query)
    target = setup.placement(setup.target)
    p = to_world(plant, res.selection.grasp.position)
    assert res.detection.label == "coke_can" and np.hypot(p[0] - target.x, p[1] - target.y) < 0.035
    assert np.all(np.isfinite(res.dex3.T_base_palm))


def test_the_other_hand_is_selected_when_no_grasp_suits_the_hand_on_the_objects_side(monkeypatch):
    """Every grasp of a standing box turned towards the body can come from the side away from the hand on
    its side: the chain then selects for the other hand, and names both when neither has one."""
    import hero.perception.pipeline as pipeline_module
    from hero.errors import NoGraspError

    setup, plant, frame = rendered("standard")
    pipe = pipeline_for("standard")
    first = pipe.run(frame, setup.query).dex3.hand
    real = pipeline_module.select_grasp

    def refuse_first(grasps, geometry, hand, palm, cfg):
        if hand is first:
            raise NoGraspError(f"every proposed grasp approaches from the side opposite the {hand.value} hand")
        return real(grasps, geometry, hand, palm, cfg)

    monkeypatch.setattr(pipeline_module, "select_grasp", refuse_first)
    res = pipe.run(frame, setup.query, floor_height=floor_height(plant))
    assert res.dex3.hand is not first and res.selection.hand is res.dex3.hand
    monkeypatch.setattr(
        pipeline_module,
        "select_grasp",
        lambda g, geo, hand, p, c: (_ for _ in ()).throw(NoGraspError(f"nothing for the {hand.value} hand")),
    )
    with pytest.raises(NoGraspError, match="left hand: nothing for the left hand; right hand|right hand: nothing"):
        pipe.run(frame, setup.query)
