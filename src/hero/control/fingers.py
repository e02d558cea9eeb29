"""Dex-3 finger closing that stops at contact (ours; the paper closes the hand without saying how).

The fingers ramp towards the closed preset; once the encoders show them lagging the command (the object
blocks them), the command is held a fixed ``squeeze`` past where they stopped. The grip torque is then
about ``HAND_KP · squeeze`` per joint whatever the object's width: a thin cartridge gets the same squeeze
as an apple, where a fixed closure preset leaves thin objects unsqueezed and presses round ones out of the
three-finger hand. While the object is lifted and held, a grip that stopped early (a wide object) follows
fingers that creep on, so the squeeze is not used up as the object slides. Only the finger encoders are read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError
from hero.robot import g1
from hero.robot.g1 import Hand


@dataclass(frozen=True)
class FingerCloseConfig:
    # closure units (fraction of the preset) the measured fingers may trail the command before they count
    # as blocked; free fingers trail by < 0.02 on the ramp (HAND_KP 3, HAND_KD 0.08)
    contact_lag: float = 0.08
    # closure held past the stopping point: ≈ HAND_KP · 0.35 · |preset| ≈ 1 N·m per finger joint, below the
    # 1.4 N·m limit (ours: less lets a plush toy turn out of the hand, more presses a kettle or a cartridge out;
    # docs/decisions.md)
    squeeze: float = 0.35
    # once the hand holds the object (lift, hold), a grip whose fingers stopped early — before ``follow_below``,
    # a wide object met near the fingertips — keeps its command at least ``follow_lag`` past the measured
    # closure: under the lift's load such objects creep out of the hand while the fingers close on, and a
    # command they have caught up with squeezes nothing (ours; follow_below 0.6 holds a mug by its handle).
    # None: the command stays where contact set it.
    follow_lag: float | None = 0.2
    follow_below: float = 0.6

    def __post_init__(self) -> None:
        if not 0.0 < self.contact_lag < 1.0:
            raise InvalidInputError(f"contact_lag must lie in (0, 1), got {self.contact_lag}")
        if not 0.0 < self.squeeze <= 1.0:
            raise InvalidInputError(f"squeeze must lie in (0, 1], got {self.squeeze}")
        if self.follow_lag is not None and not 0.0 < self.follow_lag <= self.squeeze:
            raise InvalidInputError(f"follow_lag must lie in (0, squeeze] or be None, got {self.follow_lag}")
        if not 0.0 < self.follow_below <= 1.0:
            raise InvalidInputError(f"follow_below must lie in (0, 1], got {self.follow_below}")


def measured_closure(hand: Hand, q_hand: NDArray) -> float:
    """Where the fingers are, as a closure of the preset (least-squares projection onto its direction)."""
    p = g1.hand_pose(hand, 1.0)
    return float(np.clip(np.asarray(q_hand, float) @ p / (p @ p), 0.0, 1.5))


class FingerCloser:
    """Ramps the closure to ``max_closure`` over ``ramp_steps`` control steps unless contact stops it;
    call :meth:`next` once per step with the finger encoders, it returns the closure to command; with
    ``follow`` (the object is held: lift, hold) an early-stopped grip follows fingers that creep on."""

    def __init__(self, hand: Hand, max_closure: float, ramp_steps: int, cfg: FingerCloseConfig | None = None):
        if ramp_steps < 1:
            raise InvalidInputError(f"ramp_steps must be at least 1, got {ramp_steps}")
        if not 0.0 < max_closure <= 1.0:
            raise InvalidInputError(f"max_closure must lie in (0, 1], got {max_closure}")
        self.hand = Hand(hand)
        self.cfg = cfg or FingerCloseConfig()
        self.max_closure = float(max_closure)
        self._rate = self.max_closure / ramp_steps
        self.command = 0.0
        self.contact_closure: float | None = None  # measured closure where the fingers stopped

    def next(self, q_hand: NDArray, follow: bool = False) -> float:
        c = self.cfg
        if self.contact_closure is None:
            measured = measured_closure(self.hand, q_hand)
            if self.command - measured > c.contact_lag:
                self.contact_closure = measured
                self.command = min(self.max_closure, measured + c.squeeze)
            else:
                self.command = min(self.max_closure, self.command + self._rate)
        elif follow and c.follow_lag is not None and self.contact_closure < c.follow_below:
            measured = measured_closure(self.hand, q_hand)
            self.command = min(self.max_closure, max(self.command, measured + c.follow_lag))
        return self.command
