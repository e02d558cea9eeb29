"""Bring-up: the start checks (refuse before anything is commanded) and the heading frame from the stance."""

import math

import numpy as np
import pytest

from hero.deploy.bringup import BringUpConfig, check_start_state
from hero.deploy.real_g1 import LowStateSample
from hero.deploy.remote import RemoteState
from hero.errors import BringUpError, InvalidInputError
from hero.robot import g1
from hero.robot.model import RobotModel


@pytest.fixture(scope="module")
def ranges():
    r = RobotModel.load()
    return r.body_lower_limits, r.body_upper_limits


def _state(q=None, quat=(1.0, 0.0, 0.0, 0.0), at=10.0):
    q = g1.default_body_pose() if q is None else q
    z = np.zeros(29)
    return LowStateSample(
        monotonic=at,
        tick=0,
        mode_machine=5,
        mode_pr=0,
        q=q,
        dq=z,
        tau_est=z,
        motor_mode=z,
        motor_temperature=z,
        quat=np.asarray(quat, float),
        gyro=np.zeros(3),
        accel=np.zeros(3),
        remote=RemoteState(frozenset()),
        reserve=(0, 0, 0, 0),
    )


def test_a_standing_robot_may_start(ranges):
    check_start_state(_state(), *ranges, BringUpConfig(), now=10.01, stale_after=0.06)


def test_stale_state_is_refused(ranges):
    with pytest.raises(BringUpError, match="ms old"):
        check_start_state(_state(at=10.0), *ranges, BringUpConfig(), now=10.5, stale_after=0.06)


def test_nonfinite_state_is_refused(ranges):
    q = g1.default_body_pose()
    q[2] = np.nan
    with pytest.raises(BringUpError, match="NaN"):
        check_start_state(_state(q), *ranges, BringUpConfig(), now=10.0, stale_after=0.06)


def test_tilted_robot_is_refused(ranges):
    a = 0.5
    with pytest.raises(BringUpError, match="tilted"):
        check_start_state(
            _state(quat=(math.cos(a / 2), 0.0, math.sin(a / 2), 0.0)),
            *ranges,
            BringUpConfig(),
            now=10.0,
            stale_after=0.06,
        )


def test_far_from_standing_is_refused(ranges):
    q = g1.default_body_pose()
    q[3] = 2.2  # knee folded: sitting
    with pytest.raises(BringUpError, match="far from a standing pose"):
        check_start_state(_state(q), *ranges, BringUpConfig(), now=10.0, stale_after=0.06)


def test_out_of_range_is_refused(ranges):
    q = g1.default_body_pose()
    q[3] = ranges[0][3] - 0.2
    with pytest.raises(BringUpError, match="outside its range"):
        check_start_state(_state(q), *ranges, BringUpConfig(), now=10.0, stale_after=0.06)


def test_config_validation():
    with pytest.raises(InvalidInputError, match="ramp"):
        BringUpConfig(ramp="yolo")
    with pytest.raises(InvalidInputError, match="ramp_seconds"):
        BringUpConfig(ramp_seconds=-1.0)
