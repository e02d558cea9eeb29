"""The privileged boundary: the simulator's truth is read only by judges, teachers, named oracles and the
simulator itself — never by the robot side, with every command's defaults."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import hero
from hero.cli.main import main
from hero.robot.g1 import Hand
from hero.sim import Plant
from hero.sim.privileged import ALLOWED_READERS, ROBOT_SIDE, audit, is_allowed_reader

# Names that reach simulator truth: the plant's privileged state and the camera's truth-only renders.
_TRUTH_NAMES = {"privileged", "segmentation", "T_world_camera"}


def _module_of(path: Path) -> str:
    rel = path.relative_to(Path(hero.__file__).parent.parent).with_suffix("")
    return ".".join(rel.parts).removesuffix(".__init__")


def test_the_robot_side_code_never_names_simulator_truth():
    """A static check: no robot-side module (outside judging and the named oracles) touches ``.privileged`` or the
    camera's truth-only methods."""
    offenders = []
    for path in sorted(Path(hero.__file__).parent.rglob("*.py")):
        module = _module_of(path)
        robot_side = any(module == p or module.startswith(p + ".") for p in ROBOT_SIDE)
        if not robot_side or is_allowed_reader(module):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr in _TRUTH_NAMES:
                offenders.append(f"{module}:{node.lineno} .{node.attr}")
    assert not offenders, offenders


def test_the_audit_records_who_reads_and_checks_the_allowed_readers():
    plant = Plant()
    with audit() as reads:
        plant.privileged.pelvis_pose()
        plant.read()  # encoders and IMU are not privileged
    assert reads == [(__name__, "pelvis_pose")]
    assert not is_allowed_reader(__name__) and is_allowed_reader("hero.tasks.judging")
    assert not is_allowed_reader("hero.tasks.judging_extra") and not is_allowed_reader("hero.control.loop")
    assert "hero.control" not in ALLOWED_READERS


def _readers(reads) -> set[str]:
    return {m for m, _ in reads}


def test_a_reach_with_its_defaults_reads_truth_only_in_the_judge(tmp_path):
    with audit() as reads:
        assert main(["reach", "--seconds", "2", "--out", str(tmp_path)]) == 0
    readers = _readers(reads)
    assert "hero.tasks.judging" in readers  # the judge did read (the audit sees reads)
    assert all(is_allowed_reader(m) for m in readers), sorted(readers)
    assert not readers & {"hero.estimation.oracle", "hero.perception.oracle"}  # no oracle by default


def test_a_grasp_with_its_defaults_reads_truth_only_in_the_judge(tmp_path):
    with audit() as reads:
        code = main(["grasp", "--out", str(tmp_path)])
    assert code in (0, 3, 4)
    readers = _readers(reads)
    assert "hero.tasks.judging" in readers
    assert all(is_allowed_reader(m) for m in readers), sorted(readers)
    assert "hero.estimation.oracle" not in readers


def test_an_oracle_is_an_allowed_reader_and_says_so(tmp_path):
    with audit() as reads:
        assert main(["reach", "--seconds", "2", "--odometry", "ground_truth", "--out", str(tmp_path)]) == 0
    assert "hero.estimation.oracle" in _readers(reads)
    import json

    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["config"]["oracles"] == ["ground_truth"]


@pytest.mark.parametrize("hand", list(Hand))
def test_the_judge_sees_the_true_palm(hand):
    from hero.tasks.judging import ReachJudge

    plant = Plant()
    judge = ReachJudge(plant, hand)
    T = judge.world_goal(np.eye(4), "world")
    assert np.allclose(T, np.eye(4))
    s = judge.sample()
    assert s.translation_error == pytest.approx(np.linalg.norm(plant.privileged.palm_pose(hand)[:3, 3]))
