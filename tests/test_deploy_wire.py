"""The memory the control process and the wire process share: commands under a sequence lock, trips, write times."""

import multiprocessing as mp

import numpy as np

from hero.deploy import wire
from hero.deploy.wire import ACTIVE_COMMAND, ACTIVE_DAMPING, SharedLink
from hero.robot.g1 import Hand


def _link():
    return SharedLink(mp.get_context("spawn"))


def test_command_round_trip():
    link = _link()
    q = np.arange(29.0)
    link.put_command(ACTIVE_COMMAND, 7, q, q + 1, q + 2, q + 3, q + 4, {Hand.LEFT: 0.25, Hand.RIGHT: 1.0})
    c = link.get_command()
    assert (c.active, c.seq) == (ACTIVE_COMMAND, 7)
    assert np.array_equal(c.q, q) and np.array_equal(c.kd, q + 4)
    assert c.hand_closure == {Hand.LEFT: 0.25, Hand.RIGHT: 1.0}


def test_a_write_that_never_completes_reads_as_damping():
    link = _link()
    link.put_command(ACTIVE_COMMAND, 1, *(np.ones(29) for _ in range(5)), {h: 0.0 for h in Hand})
    link.h[wire._VERSION] += 1  # a writer that died half-way through
    assert link.get_command().active == ACTIVE_DAMPING


def test_trips_per_process():
    link = _link()
    assert link.get_trip(True) is None and link.get_trip(False) is None
    link.set_trip(True, 3, "pelvis tilted 40°")
    assert link.get_trip(True) == (3, "pelvis tilted 40°") and link.get_trip(False) is None
    link.set_trip(True, 0, "")
    assert link.get_trip(True) is None


def test_write_times_ring_keeps_the_latest_in_order():
    link = _link()
    n = wire.RING + 5
    link.ring[:] = np.arange(wire.RING, dtype=float)
    link.ring[:5] = np.arange(wire.RING, n)  # the ring wrapped: the newest five overwrote the oldest
    link.h[wire._RING_POS] = n
    t = link.write_times()
    assert len(t) == wire.RING and t[0] == 5 and t[-1] == n - 1 and np.all(np.diff(t) == 1)
