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


def _blocked(hand, stop, cfg=None):
    """A closer run until an object stops the fingers at ``stop``; returns it and its held command."""
    closer = FingerCloser(hand, 1.0, ramp_steps=10, cfg=cfg)
    q = g1.hand_pose(hand, 0.0)
    for _ in range(30):
        c = closer.next(q)
        q = g1.hand_pose(hand, min(c, stop))
    return closer, c


def test_an_early_stopped_grip_follows_fingers_that_creep_on_while_held():
    """After contact a wide object creeps out under the lift's load and the fingers close on: the command
    follows them, never past the preset and never back."""
    cfg = FingerCloseConfig()
    stop = 0.4
    assert stop < cfg.follow_below
    closer, held = _blocked(Hand.RIGHT, stop, cfg)
    assert held == pytest.approx(stop + cfg.squeeze)
    creep = held - 0.05  # the fingers have closed on to just short of the held command
    assert closer.next(g1.hand_pose(Hand.RIGHT, creep)) == pytest.approx(held)  # closing: no following
    c = closer.next(g1.hand_pose(Hand.RIGHT, creep), follow=True)
    assert c == pytest.approx(creep + cfg.follow_lag)
    assert closer.next(g1.hand_pose(Hand.RIGHT, 0.95), follow=True) == pytest.approx(1.0)  # capped at the preset
    assert closer.next(g1.hand_pose(Hand.RIGHT, stop), follow=True) == pytest.approx(1.0)  # never lowered


def test_a_late_stopped_grip_keeps_its_fixed_squeeze():
    """Fingers that stopped past ``follow_below`` (an object deep in the hand) are not followed."""
    cfg = FingerCloseConfig()
    stop = 0.65
    assert stop > cfg.follow_below
    closer, held = _blocked(Hand.LEFT, stop, cfg)
    assert closer.next(g1.hand_pose(Hand.LEFT, held - 0.02), follow=True) == pytest.approx(stop + cfg.squeeze)


def test_without_follow_lag_the_command_stays_where_contact_set_it():
    cfg = FingerCloseConfig(follow_lag=None)
    closer, held = _blocked(Hand.RIGHT, 0.4, cfg)
    assert closer.next(g1.hand_pose(Hand.RIGHT, held - 0.02), follow=True) == pytest.approx(held)


def test_bad_arguments():
    with pytest.raises(InvalidInputError):
        FingerCloseConfig(follow_lag=0.0)
    with pytest.raises(InvalidInputError):
        FingerCloseConfig(squeeze=0.2, follow_lag=0.3)
    with pytest.raises(InvalidInputError):
        FingerCloseConfig(follow_below=0.0)
    with pytest.raises(InvalidInputError):
        FingerCloseConfig(squeeze=0.0)
    with pytest.raises(InvalidInputError):
        FingerCloser(Hand.RIGHT, 1.5, ramp_steps=10)
    with pytest.raises(InvalidInputError):
        FingerCloser(Hand.RIGHT, 1.0, ramp_steps=0)
