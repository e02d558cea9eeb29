"""Bring-up: the start checks (refuse before anything is commanded) and the heading frame from the stance."""

import math

import numpy as np
import pytest

from hero.deploy.bringup import BringUpConfig, check_start_state, heading_from_stance
from hero.deploy.real_g1 import LowStateSample
from hero.deploy.remote import RemoteState
from hero.errors import BringUpError, InvalidInputError
from hero.kinematics.fk import Kinematics
from hero.robot import g1
from hero.robot.model import RobotModel


@pytest.fixture(scope="module")
def ranges():
    r = RobotModel.load()
    return r.body_lower_limits, r.body_upper_limits


def _state(q=None, quat=(1.0, 0.0, 0.0, 0.0), at=10.0):
    q = g1.default_body_pose() if q is None else q
    z = np.zeros(29)
    return LowStateSample(monotonic=at, tick=0, mode_machine=5, mode_pr=0, q=q, dq=z, tau_est=z, motor_mode=z,
                          motor_temperature=z, quat=np.asarray(quat, float), gyro=np.zeros(3), accel=np.zeros(3),
                          remote=RemoteState(frozenset()), reserve=(0, 0, 0, 0))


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
        check_start_state(_state(quat=(math.cos(a / 2), 0.0, math.sin(a / 2), 0.0)), *ranges, BringUpConfig(),
                          now=10.0, stale_after=0.06)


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


def test_heading_from_stance_equals_the_plant_reset():
    """At the plant's reset the world is the heading frame: the estimate from leg FK + IMU gives the true pelvis."""
    from hero.sim import Plant

    plant = Plant()
    obs = plant.read()
    T = heading_from_stance(Kinematics(), obs.q, obs.quat_imu)
    assert np.allclose(T, plant.true_pelvis_pose(), atol=1e-9)


def test_heading_from_stance_removes_yaw_and_keeps_tilt():
    kin = Kinematics()
    q = g1.default_body_pose()
    yaw, pitch = 0.7, 0.05
    qz = np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    qy = np.array([math.cos(pitch / 2), 0, math.sin(pitch / 2), 0])
    w1, x1, y1, z1 = qz
    w2, x2, y2, z2 = qy
    quat = np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
    T = heading_from_stance(kin, q, quat)
    # the pelvis's tilt is kept, the IMU's yaw is not; the soles sit on z = 0 either side of the origin
    assert math.asin(-T[2, 0]) == pytest.approx(pitch, abs=1e-9)
    soles = [T @ kin.T_pelvis_sole(h, q) for h in g1.Hand]
    assert min(s[2, 3] for s in soles) == pytest.approx(0.0, abs=1e-9)
    assert abs(soles[0][1, 3] + soles[1][1, 3]) < 1e-9


def test_config_validation():
    with pytest.raises(InvalidInputError, match="ramp"):
        BringUpConfig(ramp="yolo")
    with pytest.raises(InvalidInputError, match="ramp_seconds"):
        BringUpConfig(ramp_seconds=-1.0)
