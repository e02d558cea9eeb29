"""The safety supervisor: a test per trip, each tripping at the first check that sees the fault (the publisher
checks every 2 ms, the commands are checked as they are handed over: within one control period), and the clips."""

import math

import numpy as np
import pytest

from hero.deploy.safety import MotorLimits, SafetyConfig, SafetySupervisor, TripReason, pelvis_height
from hero.errors import InvalidInputError
from hero.kinematics.fk import Kinematics
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.interface import JointCommand

DT = 0.02
UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def limits():
    return MotorLimits.from_model()


@pytest.fixture(scope="module")
def kin():
    return Kinematics()


@pytest.fixture
def sup(limits, kin):
    return SafetySupervisor(SafetyConfig(), limits, DT, kin)


def _q():
    return g1.default_body_pose()


def test_standing_state_passes(sup):
    assert sup.check_state(_q(), np.zeros(29), UPRIGHT, frozenset(), 0.0) is None
    assert sup.tripped is None
    assert 0.6 < sup.last_check.pelvis_height < 0.9


def test_stale_state_trips_just_past_three_periods(sup):
    assert sup.check_age(3 * DT - 1e-4, 1.0) is None
    t = sup.check_age(3 * DT + 2e-3, 1.0)  # the next 2 ms publisher tick after the limit
    assert t is not None and t.reason is TripReason.STALE_STATE and sup.tripped is t


def test_nonfinite_state_trips(sup):
    q = _q()
    q[5] = np.nan
    assert sup.check_state(q, np.zeros(29), UPRIGHT, frozenset(), 0.0).reason is TripReason.NONFINITE_STATE


def test_stop_button_trips(sup):
    t = sup.check_state(_q(), np.zeros(29), UPRIGHT, frozenset({"select"}), 0.0)
    assert t.reason is TripReason.STOP_BUTTON


def test_other_buttons_do_not_trip(sup):
    assert sup.check_state(_q(), np.zeros(29), UPRIGHT, frozenset({"A", "L2"}), 0.0) is None


def test_measured_joint_beyond_its_range_trips(sup, limits):
    q = _q()
    q[3] = limits.upper[3] + 0.15
    t = sup.check_state(q, np.zeros(29), UPRIGHT, frozenset(), 0.0)
    assert t.reason is TripReason.LIMIT_VIOLATION and "left_knee_joint" in t.detail


def test_measured_speed_above_the_limit_trips(sup, limits):
    dq = np.zeros(29)
    dq[20] = 1.01 * limits.velocity[20]
    assert sup.check_state(_q(), dq, UPRIGHT, frozenset(), 0.0).reason is TripReason.LIMIT_VIOLATION


def test_tilt_trips(sup):
    a = 0.61  # rad about x, just past the 0.6 rad limit
    quat = np.array([math.cos(a / 2), math.sin(a / 2), 0.0, 0.0])
    t = sup.check_state(_q(), np.zeros(29), quat, frozenset(), 0.0)
    assert t.reason is TripReason.FALL and "IMU" in t.detail


def test_low_pelvis_trips(sup, kin):
    q = _q()
    for h in Hand:  # a deep crouch on flat feet: hips and knees folded
        o = 0 if h is Hand.LEFT else 6
        q[o + 0], q[o + 3], q[o + 4] = -1.6, 2.6, -0.9
    assert pelvis_height(kin, q, np.eye(3)) < 0.40
    t = sup.check_state(q, np.zeros(29), UPRIGHT, frozenset(), 0.0)
    assert t.reason is TripReason.FALL and "leg kinematics" in t.detail


def test_nonfinite_command_trips(sup):
    cmd = JointCommand(q_target=_q())
    cmd.tau_ff[7] = np.inf
    assert sup.filter(cmd, _q(), 0.0) is None
    assert sup.tripped.reason is TripReason.NONFINITE_COMMAND


def test_malformed_command_trips(sup):
    cmd = JointCommand(q_target=_q())
    cmd.q_target = np.zeros(23)  # a 23-DoF controller on a 29-DoF robot
    assert sup.filter(cmd, _q(), 0.0) is None
    assert sup.tripped.reason is TripReason.MALFORMED_COMMAND
    sup.clear()
    assert sup.filter(object(), _q(), 0.0) is None
    assert sup.tripped.reason is TripReason.MALFORMED_COMMAND


def test_target_far_beyond_the_range_trips(sup, limits):
    q = _q()
    q[9] = limits.upper[9] + 0.5
    assert sup.filter(JointCommand(q_target=q), _q(), 0.0) is None
    assert sup.tripped.reason is TripReason.LIMIT_VIOLATION


def test_external_trip_and_the_first_trip_stands(sup):
    first = sup.trip(TripReason.SIGNAL, "SIGINT received", 1.0)
    sup.check_state(_q(), np.zeros(29), UPRIGHT, frozenset({"select"}), 2.0)
    assert sup.tripped is first
    assert sup.filter(JointCommand(q_target=_q()), _q(), 3.0) is None  # nothing but damping after a trip


def test_clips(sup, limits):
    q = _q()
    q[14] = limits.upper[14] + 0.05  # beyond the range, within the tolerance: clipped inside the margin
    tau = np.zeros(29)
    tau[3] = 1e4
    dq = np.zeros(29)
    dq[0] = -1e3
    safe = sup.filter(JointCommand(q_target=q, dq_target=dq, tau_ff=tau), _q(), 0.0)
    assert safe.q[14] == pytest.approx(min(limits.upper[14] - 0.02, _q()[14] + 10.0 * DT))
    assert safe.tau[3] == limits.effort[3] and safe.dq[0] == -limits.velocity[0]
    assert np.all(safe.kp <= limits.kp) and np.all(safe.kd <= limits.kd)
    assert {"position target", "feed-forward torque", "velocity target"} <= set(sup.clip_counts)


def test_rate_limit(sup):
    start = _q()
    goal = start.copy()
    goal[22] -= 1.0
    first = sup.filter(JointCommand(q_target=goal), start, 0.0)
    assert first.q[22] == pytest.approx(start[22] - 10.0 * DT)
    second = sup.filter(JointCommand(q_target=goal), start, DT)
    assert second.q[22] == pytest.approx(start[22] - 2 * 10.0 * DT)


def test_damping_never_exceeds_the_gains(sup, limits):
    d = sup.damping()
    assert d.damping and np.all(d.kp == 0) and np.all(d.kd <= limits.kd) and np.all(d.kd > 0)
    assert np.all(d.tau == 0)


def test_config_validation():
    with pytest.raises(InvalidInputError, match="stale_periods"):
        SafetyConfig(stale_periods=0)
    with pytest.raises(InvalidInputError, match="damping_kd_scale"):
        SafetyConfig(damping_kd_scale=1.5)
    with pytest.raises(InvalidInputError, match="remote button"):
        SafetyConfig(stop_button="turbo")
