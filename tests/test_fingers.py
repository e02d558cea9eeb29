"""Finger closing that stops at contact (control.fingers)."""

import pytest

from hero.control.fingers import FingerCloseConfig, FingerCloser, measured_closure
from hero.errors import InvalidInputError
from hero.robot import g1
from hero.robot.g1 import Hand


@pytest.mark.parametrize("hand", list(Hand))
def test_measured_closure_inverts_the_preset(hand):
    for c in (0.0, 0.3, 1.0):
        assert measured_closure(hand, g1.hand_pose(hand, c)) == pytest.approx(c)


def test_free_fingers_ramp_to_the_full_preset():
    closer = FingerCloser(Hand.RIGHT, 1.0, ramp_steps=10)
    q = g1.hand_pose(Hand.RIGHT, 0.0)
    for _ in range(15):
        c = closer.next(q)
        q = g1.hand_pose(Hand.RIGHT, c)  # the fingers follow the command: nothing in the way
    assert c == pytest.approx(1.0) and closer.contact_closure is None


def test_blocked_fingers_are_squeezed_a_fixed_amount_past_contact():
    cfg = FingerCloseConfig()
    closer = FingerCloser(Hand.LEFT, 1.0, ramp_steps=10, cfg=cfg)
    stop = 0.4  # an object stops the fingers here
    q = g1.hand_pose(Hand.LEFT, 0.0)
    for _ in range(30):
        c = closer.next(q)
        q = g1.hand_pose(Hand.LEFT, min(c, stop))
    assert closer.contact_closure == pytest.approx(stop, abs=1e-6)
    assert c == pytest.approx(stop + cfg.squeeze)


def test_bad_arguments():
    with pytest.raises(InvalidInputError):
        FingerCloseConfig(squeeze=0.0)
    with pytest.raises(InvalidInputError):
        FingerCloser(Hand.RIGHT, 1.5, ramp_steps=10)
    with pytest.raises(InvalidInputError):
        FingerCloser(Hand.RIGHT, 1.0, ramp_steps=0)
