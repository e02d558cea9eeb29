"""The grasp over DDS: the truth log read as it grows, the judge it gives, and `hero grasp --robot dds` end to end
against `hero sim-server` (lock-step, rendered head-camera frames) on loopback."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from _dds_server import SimServer
from hero.deploy.grasp import TruthLogGraspJudge, TruthLogTail, UnjudgedGrasp, server_setup
from hero.errors import InvalidInputError
from hero.robot.g1 import Hand
from hero.sim.grasp_scenes import make_setup

SRC = str(Path(__file__).parents[1] / "src")
IDENTITY = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]


def _line(t: float, object_xyz=(0.5, 0.0, 0.76), in_right: bool = False, fell: bool = False) -> dict:
    return {
        "t": t,
        "tick": round(1000 * t),
        "seq": round(50 * t),
        "fell": fell,
        "pelvis": IDENTITY,
        "heading": [0.1, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        "palm_left": [0.3, 0.2, 0.9, 1.0, 0.0, 0.0, 0.0],
        "palm_right": [0.3, -0.2, 0.9, 1.0, 0.0, 0.0, 0.0],
        "object": [*object_xyz, 1.0, 0.0, 0.0, 0.0],
        "in_hand_left": False,
        "in_hand_right": in_right,
    }


def _scene(scene: str = "standard", target: str | None = "coke_can") -> dict:
    return {"event": "scene", "t": 0.0, "scene": scene, "scene_seed": 0} | ({"target": target} if target else {})


def test_the_tail_follows_the_log_as_it_is_written(tmp_path):
    path = tmp_path / "truth.jsonl"
    f = path.open("w")
    f.write(json.dumps(_scene()) + "\n" + json.dumps(_line(0.02)) + "\n")
    f.flush()
    tail = TruthLogTail(path)
    assert tail.scene["target"] == "coke_can" and tail.latest()["t"] == 0.02
    half = json.dumps(_line(0.04, in_right=True))
    f.write(half[:20])  # a line still being written is not read
    f.flush()
    assert tail.latest()["t"] == 0.02
    f.write(half[20:] + "\n" + json.dumps({"event": "crc_dropped", "t": 0.04}) + "\n")
    f.flush()
    assert tail.latest()["t"] == 0.04 and tail.latest()["in_hand_right"] is True
    f.write(json.dumps({"event": "reset", "t": 0.0}) + "\n")
    f.flush()
    with pytest.raises(InvalidInputError, match="no step line"):
        tail.latest()
    tail.close()
    f.close()


def test_the_judge_reads_the_latest_truth(tmp_path):
    path = tmp_path / "truth.jsonl"
    path.write_text(
        "\n".join(json.dumps(x) for x in (_scene(), _line(0.02), _line(0.04, (0.58, 0.0, 0.76), True))) + "\n"
    )
    judge = TruthLogGraspJudge(TruthLogTail(path), make_setup("standard", seed=0))
    assert judge.object_pose()[:3, 3] == pytest.approx([0.58, 0.0, 0.76])
    assert judge.in_hand(Hand.RIGHT) and not judge.in_hand(Hand.LEFT) and not judge.fell()
    assert judge.heading_frame()[:3, 3] == pytest.approx([0.1, 0.0, 0.0])
    assert judge.palm_position(Hand.LEFT) == pytest.approx([0.3, 0.2, 0.9])
    T_heading_grasp = np.eye(4)
    T_heading_grasp[:3, 3] = [0.2, -0.2, 0.9]  # the right palm's truth, given in the heading frame
    te, re = judge.palm_error(Hand.RIGHT, T_heading_grasp, judge.heading_frame())
    assert te == pytest.approx(0.0, abs=1e-9) and re == pytest.approx(0.0, abs=1e-9)
    object0 = np.eye(4)
    object0[:3, 3] = [0.5, 0.0, 0.76]
    assert "moved 8.0 cm" in judge.knocked(object0, 0.04, np.deg2rad(30))


def test_a_log_without_a_grasp_scene_is_refused(tmp_path):
    path = tmp_path / "truth.jsonl"
    line = _line(0.02)
    del line["object"]
    path.write_text(json.dumps(_scene("reach", None)) + "\n" + json.dumps(line) + "\n")
    tail = TruthLogTail(path)
    with pytest.raises(InvalidInputError, match="no object to grasp"):
        server_setup(tail, "standard")
    with pytest.raises(InvalidInputError, match="not a grasp scene"):
        TruthLogGraspJudge(tail, make_setup("standard", seed=0))
    other = tmp_path / "other.jsonl"
    other.write_text(json.dumps(_scene("kitchen_counter")) + "\n")
    with pytest.raises(InvalidInputError, match="pass --scene kitchen_counter"):
        server_setup(TruthLogTail(other), "standard")
    empty = tmp_path / "empty.jsonl"
    empty.write_text("")
    with pytest.raises(InvalidInputError, match="no scene line"):
        TruthLogTail(empty)


def test_an_unjudged_grasp_runs_the_robot_side_and_claims_nothing():
    from hero.sim import Plant, PlantConfig
    from hero.tasks.grasp import GraspConfig, GraspEpisode

    cfg = GraspConfig(scene="standard", query="coke can", seed=0)
    with pytest.raises(InvalidInputError, match="needs one"):
        GraspEpisode(GraspConfig(scene="standard"), robot=object(), judge=UnjudgedGrasp())
    setup = make_setup("standard", seed=0)
    plant = Plant(PlantConfig(scene=setup.scene_config()))
    ep = GraspEpisode(cfg, robot=plant, judge=UnjudgedGrasp())
    res, log, perception, frame = ep.run()
    plant.close()
    assert not res.judged and not res.success and res.failure_reason is None, res.failure_detail
    assert res.scene == "robot" and res.detected == "coke_can" and res.hand is not None
    assert res.object_lift_m is None and res.translation_error_cm is None and res.detected_target is None
    assert log.time[-1] > 5.0  # perceived, reached, closed, lifted and held


@pytest.mark.slow
def test_grasp_over_dds_succeeds_on_the_standard_scene(tmp_path):
    truth = tmp_path / "truth.jsonl"
    server = SimServer(
        ["--scene", "standard", "--lockstep", "--camera-hz", "10", "--truth-log", str(truth)], tmp_path / "server.log"
    )
    try:
        env = dict(os.environ, PYTHONPATH=SRC, PYTHONUNBUFFERED="1")
        base = [sys.executable, "-m", "hero.cli.main", "grasp", "--robot", "dds", "--domain", str(server.domain)]
        bad = subprocess.run(
            [*base, "--perception", "oracle", "--truth-log", str(truth)], capture_output=True, text=True, env=env
        )
        assert bad.returncode == 2 and "oracle" in bad.stderr and "Traceback" not in bad.stderr
        out = tmp_path / "grasp"
        args = ["--lockstep", "--truth-log", str(truth), "--ramp-seconds", "1", "--hold-seconds", "0.5"]
        run = subprocess.run(
            [*base, *args, "--return-seconds", "1", "--out", str(out)],
            capture_output=True,
            text=True,
            env=env,
            timeout=600,
        )
    finally:
        log = server.stop()
    assert run.returncode == 0, run.stdout + run.stderr + log
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] and summary["judged"] and summary["detected_target"]
    assert summary["object_lift_m"] >= 0.05 and summary["hold_in_hand_fraction"] == 1.0
    assert summary["translation_error_cm"] < 1.0 and summary["robot"] == "dds"
    assert (out / "perception.png").is_file()


@pytest.mark.parametrize(
    "args,message",
    [
        (["--video"], "--video"),
        (["--object", "chip_can"], "--object"),
        (["--odometry", "ground_truth"], "no 'ground_truth' odometry"),
        ([], "say what to pick up"),
        (["--truth-log", "/nonexistent/truth.jsonl"], "truth log not found"),
    ],
)
def test_grasp_over_dds_refuses_bad_input_before_connecting(args, message, capsys):
    from hero.cli.main import main

    assert main(["grasp", "--robot", "dds", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
