"""RobotModel's joint groups: qpos addresses written by slices."""

from __future__ import annotations

import numpy as np

from hero.robot.g1 import Hand, Side


def test_write_qpos_by_runs_equals_indexed_assignment(robot):
    groups = [robot.body, robot.upper, robot.waist, *robot.hands.values(), *robot.arms.values(), *robot.legs.values()]
    rng = np.random.default_rng(0)
    for group in groups:
        values = rng.normal(size=len(group.qpos))
        expected = np.zeros(robot.model.nq)
        expected[group.qpos] = values
        got = np.zeros(robot.model.nq)
        group.write_qpos(got, values)
        np.testing.assert_array_equal(got, expected)


def test_the_body_joints_skip_the_left_hand_in_two_runs(robot):
    """The body's 29 joints are not contiguous in qpos (the left hand's fingers lie between them)."""
    runs = robot.body.qpos_runs
    assert len(runs) == 2
    assert sum(src.stop - src.start for src, _ in runs) == 29
    left_fingers = set(robot.hands[Hand.LEFT].qpos.tolist())
    between = set(range(runs[0][1].stop, runs[1][1].start))
    assert between == left_fingers
    assert len(robot.legs[Side.LEFT].qpos_runs) == 1
