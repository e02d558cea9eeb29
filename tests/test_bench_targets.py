"""Tests of hero.bench.targets: the authors' hero_bench_v1 candidates and their selection.

The pool is checked against a small independent reimplementation of the authors' published definitions
(data_tools/reach_specs.py: stratified_lhs, sample_bench_specs' mapping of the eight Latin-hypercube columns,
palm_rotation = Rz(yaw)·Ry(−pitch)·Rx(roll), hand_lowest_offset over HAND_BBOX_PALM_FRAME, the 3 cm edge rule and the
generator draws per candidate), written here from those definitions rather than from our module, and against
numbers pinned from it for the first candidates of the seed-20260906 pool.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from hero.bench.protocol import HERO_BENCH_V1
from hero.bench.targets import (
    ReachTarget,
    candidate_pool,
    hand_box_lowest,
    sample_reach_targets,
    select_reach_benchmark,
    stratified_lhs,
)
from hero.errors import InvalidInputError
from hero.robot.g1 import Hand


# ---------------------------------------------------------------- the authors' definitions, written out again
def _lhs(count: int, dims: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = np.zeros((count, dims))
    for d in range(dims):
        perm = rng.permutation(count)
        jitter = rng.random(count)
        for i in range(count):
            out[i, d] = (perm[i] + jitter[i]) / count
    return out


def _palm_rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    cz, sz, cx, sx = math.cos(yaw), math.sin(yaw), math.cos(roll), math.sin(roll)
    cy, sy = math.cos(-pitch), math.sin(-pitch)
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return Rz @ Ry @ Rx


def _lowest(R: np.ndarray, hand: str) -> float:
    box = ((-0.06, 0.175), (-0.03, 0.12), (-0.045, 0.045))
    sgn = 1.0 if hand == "right" else -1.0
    zs = [(R @ np.array([x, sgn * y, z]))[2] for x in box[0] for y in box[1] for z in box[2]]
    return min(0.0, min(zs))


def _authors_pool(seed: int = 20260906, heights=(0.50, 0.74, 0.88), per_height: int = 100) -> list[dict]:
    """hero_bench_v1's candidates: position, angles (deg), table edge, pelvis drop, stance half-width."""
    rng = np.random.default_rng(seed)
    out = []
    for k, table in enumerate(heights):
        lhs = _lhs(per_height, 8, seed + 7919 + k)
        for g in range(per_height):
            u = lhs[g]
            hand = "right" if g % 2 == 0 else "left"
            side = 1.0 if hand == "left" else -1.0
            x = 0.30 + 0.20 * u[0]
            y = side * (0.10 + 0.25 * u[1])
            z_raw = table + 0.05 + 0.10 * u[2]
            yaw, pitch, roll = -45.0 + 90.0 * u[3], -15.0 + 25.0 * u[4], -10.0 + 20.0 * u[5]
            R = _palm_rotation(math.radians(yaw), math.radians(pitch), math.radians(roll))
            z = max(z_raw, table - _lowest(R, hand) + 0.02)
            edge = 0.12 + 0.16 + 0.04 * u[6]
            if edge + 0.03 > x:
                x = edge + 0.03
            lo, hi = (0.08, 0.14) if table < 0.60 else (0.0, 0.04)
            drop = lo + (hi - lo) * u[7]
            half_width = rng.uniform(0.11, 0.14)
            rng.integers(0, 2**31 - 1)
            out.append(
                dict(
                    table=table,
                    goal=g,
                    hand=hand,
                    pos=np.array([x, y, z]),
                    ypr=(yaw, pitch, roll),
                    R=R,
                    edge=edge,
                    drop=drop,
                    half_width=half_width,
                )
            )
    return out


@pytest.fixture(scope="module")
def pool() -> list[ReachTarget]:
    return candidate_pool()


def test_the_pool_is_the_authors_hero_bench_v1_pool(pool):
    ref = _authors_pool()
    assert len(pool) == len(ref) == 300
    for c, r in zip(pool, ref):
        assert (c.table_height, c.candidate, c.hand.value) == (r["table"], r["goal"], r["hand"])
        np.testing.assert_allclose(c.position, r["pos"], atol=1e-12)
        np.testing.assert_allclose(np.rad2deg([c.yaw, c.pitch, c.roll]), r["ypr"], atol=1e-9)
        np.testing.assert_allclose(c.rotation, r["R"], atol=1e-12)
        assert c.table_edge_x == pytest.approx(r["edge"], abs=1e-12)
        assert c.base_drop == pytest.approx(r["drop"], abs=1e-12)
        assert c.stance_half_width == pytest.approx(r["half_width"], abs=1e-12)


def test_first_targets_of_the_seed_20260906_pool_are_pinned(pool):
    # Values of the authors' definitions above for seed 20260906, printed once to 6 decimals and pinned, so that a
    # change of NumPy's generators or of either implementation shows. Goal 0 of h050 is a right-hand goal whose hand
    # box reaches 5.9 cm below the palm point, so its palm was raised from 0.5574 to 0.5792 m; goal 1 (left hand) was
    # also moved onto the table (x 0.3212 → 0.3490 = edge 0.3190 + 3 cm).
    pinned = {  # name: (position m, yaw / pitch / roll deg, table edge m, pelvis drop m)
        "h050__hero_bench_v1_000000": (
            (0.391058, -0.287402, 0.579243),
            (-37.436805, 3.157917, -5.364984),
            0.317423,
            0.103099,
        ),
        "h050__hero_bench_v1_000001": (
            (0.349005, 0.284861, 0.584269),
            (-32.395912, -5.389222, -6.358016),
            0.319005,
            0.108597,
        ),
        "h074__hero_bench_v1_000100": (
            (0.468452, -0.157160, 0.857051),
            (6.436367, -8.887904, 6.485926),
            0.309259,
            0.037134,
        ),
        "h088__hero_bench_v1_000200": (
            (0.462947, -0.246974, 0.990750),
            (-32.830102, -12.279387, -4.750879),
            0.305889,
            0.017174,
        ),
    }
    by_name = {c.name: c for c in pool}
    for name, (pos, ypr, edge, drop) in pinned.items():
        c = by_name[name]
        np.testing.assert_allclose(c.position, pos, atol=1e-6)
        np.testing.assert_allclose(np.rad2deg([c.yaw, c.pitch, c.roll]), ypr, atol=1e-6)
        assert c.table_edge_x == pytest.approx(edge, abs=1e-6) and c.base_drop == pytest.approx(drop, abs=1e-6)
    assert by_name["h050__hero_bench_v1_000001"].x_shifted and by_name["h050__hero_bench_v1_000000"].clearance_raised


def test_latin_hypercube_has_one_row_per_stratum_in_every_column():
    u = stratified_lhs(50, 8, 7)
    assert u.shape == (50, 8) and np.all((u >= 0) & (u < 1))
    for d in range(8):
        assert sorted(np.floor(u[:, d] * 50).astype(int)) == list(range(50))
    np.testing.assert_array_equal(u, _lhs(50, 8, 7))
    with pytest.raises(InvalidInputError):
        stratified_lhs(0, 8, 1)


def test_protocol_ranges_and_rules_hold_for_every_candidate(pool):
    for c in pool:
        x, y, z = c.position
        assert 0.28 - 1e-12 <= c.table_edge_x <= 0.32 + 1e-12
        assert x >= c.table_edge_x + 0.03 - 1e-12 and x <= 0.50 + 1e-12
        assert 0.10 <= abs(y) <= 0.35 and np.sign(y) == c.hand.sign  # left hand: +y
        assert z >= c.table_height + 0.05 - 1e-12
        # the hand's box clears the table top by 2 cm; a raised palm sits exactly at that clearance
        lowest = z + hand_box_lowest(c.rotation, c.hand)
        assert lowest >= c.table_height + 0.02 - 1e-12
        if c.clearance_raised:
            assert lowest == pytest.approx(c.table_height + 0.02, abs=1e-12)
        else:
            assert z <= c.table_height + 0.15 + 1e-12
        assert abs(c.yaw) <= np.pi / 4 + 1e-12 and np.deg2rad(-15) <= c.pitch <= np.deg2rad(10)
        drop_range = (0.08, 0.14) if c.table_height < 0.60 else (0.0, 0.04)
        assert drop_range[0] <= c.base_drop <= drop_range[1]
        assert 0.11 <= c.stance_half_width <= 0.14
        assert c.hand is (Hand.RIGHT if c.candidate % 2 == 0 else Hand.LEFT)
    names = [c.name for c in pool]
    assert len(set(names)) == 300 and names[1] == "h050__hero_bench_v1_000001" and names[-1].endswith("_000299")


def test_negative_pitch_points_the_fingers_down(pool):
    for c in pool:
        assert c.rotation[2, 0] == pytest.approx(np.sin(c.pitch), abs=1e-12)


def test_selection_keeps_the_first_accepted_per_hand_by_goal_index():
    seen: list[int] = []
    p = replace(HERO_BENCH_V1, table_heights=(0.74,), per_hand=5)

    def accept(t: ReachTarget) -> bool:
        seen.append(t.candidate)
        return t.position[2] - t.table_height > 0.10  # reject low targets

    bench = select_reach_benchmark(p, accept)
    kept = bench.targets
    assert len(kept) == 10 and bench.complete and [t.index for t in kept] == list(range(10))
    all74 = [c for c in candidate_pool(p)]
    for hand in Hand:
        first = [c.candidate for c in all74 if c.hand is hand and c.position[2] - 0.74 > 0.10][:5]
        assert [t.candidate for t in kept if t.hand is hand] == first
        assert list(bench.heights[0].selected_goals[hand]) == first
    # checks stop once both hands are full: nothing past the last kept goal index is examined
    assert max(seen) == max(t.candidate for t in kept) and len(seen) == len(set(seen))


def test_strict_level_first_then_relaxed():
    strict = lambda t: abs(t.position[1]) < 0.15  # noqa: E731
    loose = lambda t: True  # noqa: E731
    p = replace(HERO_BENCH_V1, table_heights=(0.88,))
    bench = select_reach_benchmark(p, [strict, loose])
    assert len(bench.targets) == 60
    assert all(abs(t.position[1]) < 0.15 for t in bench.targets if t.level == 0)
    pool = candidate_pool(p)
    for hand in Hand:
        strict_all = [c.candidate for c in pool if c.hand is hand and strict(c)]
        kept_strict = [t.candidate for t in bench.targets if t.hand is hand and t.level == 0]
        assert kept_strict == strict_all[:30]
        assert 0 < len(kept_strict) < 30


def test_shortfall_is_reported():
    only_left = lambda t: t.hand is Hand.LEFT  # noqa: E731
    bench = select_reach_benchmark(replace(HERO_BENCH_V1, table_heights=(0.50,)), only_left)
    h = bench.heights[0]
    assert h.accepted[Hand.LEFT] == 30 and h.accepted[Hand.RIGHT] == 0
    assert h.shortfall == 30 and not bench.complete and bench.n_expected == 60
    with pytest.warns(UserWarning, match="right 0/30"):
        ts = sample_reach_targets(table_heights=(0.50,), accept=only_left)
    assert len(ts) == 30
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sample_reach_targets(table_heights=(0.50,), per_height=4)


def test_sample_reach_targets_takes_the_first_goal_indices_of_a_larger_hypercube():
    ts = sample_reach_targets(per_height=400, seed=3, table_heights=(0.74,))
    assert len(ts) == 400 and [t.candidate for t in ts] == list(range(400))
    u = _lhs(400, 8, 3 + 7919)
    np.testing.assert_allclose([t.base_drop for t in ts], 0.04 * u[:, 7], atol=1e-12)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"per_height": 7},
        {"per_height": 0},
        {"table_heights": ()},
        {"table_heights": (2.0,)},
        {"per_height": 60, "max_candidates": 50},
        {"accept": []},
    ],
)
def test_invalid_arguments_raise(kwargs):
    with pytest.raises(InvalidInputError):
        sample_reach_targets(**kwargs)


def test_target_validation_and_immutability(pool):
    with pytest.raises(InvalidInputError):
        ReachTarget(0, 0, Hand.LEFT, 0.74, 0.3, np.eye(3))
    with pytest.raises(InvalidInputError):
        ReachTarget(0, 0, Hand.LEFT, 0.74, 0.3, np.eye(4), base_drop=-0.1)
    assert not pool[0].T_heading_palm.flags.writeable
    assert pool[0] == replace(pool[0]) and hash(pool[0]) == hash(replace(pool[0])) and pool[0] != pool[1]
