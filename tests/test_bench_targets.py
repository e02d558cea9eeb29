"""Tests of hero.bench.targets: the reach-benchmark placement protocol (facts §7)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from hero.bench import targets as tg
from hero.bench.targets import ReachTarget, sample_reach_targets, select_reach_benchmark
from hero.errors import InvalidInputError
from hero.geometry import matrix_from_rpy, rotation_angle
from hero.robot.g1 import Hand


@pytest.fixture(scope="module")
def paper_set() -> list[ReachTarget]:
    return sample_reach_targets()


def test_paper_set_sizes_and_hand_split(paper_set):
    assert len(paper_set) == 180
    assert [t.index for t in paper_set] == list(range(180))
    for h in (0.50, 0.74, 0.88):
        at = [t for t in paper_set if t.table_height == h]
        assert len(at) == 60
        assert sum(t.hand is Hand.RIGHT for t in at) == 30
        assert sum(t.hand is Hand.LEFT for t in at) == 30
        # hands alternate by goal index
        for t in at:
            assert t.hand is (Hand.RIGHT if t.candidate % 2 == 0 else Hand.LEFT)
    assert {t.height_tag for t in paper_set} == {"h050", "h074", "h088"}
    assert len({t.name for t in paper_set}) == 180


def test_placement_ranges(paper_set):
    for t in paper_set:
        x, y, z = t.position
        assert 0.12 + 0.16 <= t.table_edge_x <= 0.12 + 0.20
        assert 0.30 <= x <= 0.50 or np.isclose(x, t.table_edge_x + 0.03)
        assert x >= t.table_edge_x + 0.03 - 1e-12
        assert 0.10 <= abs(y) <= 0.35
        assert np.sign(y) == t.hand.sign  # left hand: +y
        assert t.table_height + 0.05 <= z <= t.table_height + 0.15 + 1e-12
        assert z - tg.PALM_ENVELOPE_RADIUS >= t.table_height + 0.02 - 1e-12
        assert -np.pi / 4 <= t.yaw <= np.pi / 4
        assert np.deg2rad(-15) <= t.pitch <= np.deg2rad(10)
        assert np.deg2rad(-10) <= t.roll <= np.deg2rad(10)
        if t.table_height < 0.60:
            assert 0.08 <= t.base_drop <= 0.14
            assert t.lean_limit == pytest.approx(np.deg2rad(55))
        else:
            assert 0.0 <= t.base_drop <= 0.04
            assert t.lean_limit == pytest.approx(np.deg2rad(45))


def test_x_clamped_past_edge_happens_and_z_raise_with_large_envelope():
    ts = sample_reach_targets(per_height=60, seed=1)
    xs = np.array([t.position[0] - t.table_edge_x for t in ts])
    assert np.any(np.isclose(xs, 0.03))  # the 3 cm rule bites for some draws
    big = sample_reach_targets(table_heights=(0.74,), per_height=20, seed=1, envelope_radius=0.12)
    for t in big:
        assert t.position[2] >= 0.74 + 0.12 + 0.02 - 1e-12


def test_deterministic_under_seed_and_seed_matters():
    a = sample_reach_targets(per_height=10, seed=5)
    b = sample_reach_targets(per_height=10, seed=5)
    c = sample_reach_targets(per_height=10, seed=6)
    for s, t in zip(a, b):
        np.testing.assert_array_equal(s.T_heading_palm, t.T_heading_palm)
        assert s == t and hash(s) == hash(t)
    assert not np.allclose(a[0].T_heading_palm, c[0].T_heading_palm)
    assert a[0] != c[0]


def test_height_streams_independent_of_list_order():
    a = sample_reach_targets(table_heights=(0.50, 0.88), per_height=4)
    b = sample_reach_targets(table_heights=(0.88, 0.50), per_height=4)
    pa = {(t.table_height, t.candidate): t.position for t in a}
    pb = {(t.table_height, t.candidate): t.position for t in b}
    assert pa.keys() == pb.keys()
    for k in pa:
        np.testing.assert_array_equal(pa[k], pb[k])


def test_rotation_convention_with_neutral_rotation():
    neutral = {Hand.LEFT: matrix_from_rpy(0.0, 0.0, np.pi / 2), Hand.RIGHT: matrix_from_rpy(0.3, 0.0, 0.0)}
    ts = sample_reach_targets(table_heights=(0.74,), per_height=6, neutral_rotation=lambda h: neutral[h])
    for t in ts:
        expected = matrix_from_rpy(t.roll, -t.pitch, t.yaw) @ neutral[t.hand]  # facts §8
        np.testing.assert_allclose(t.rotation, expected, atol=1e-12)
    # identity neutral: negative pitch turns the palm's x axis (fingers) downwards (facts §8)
    plain = sample_reach_targets(table_heights=(0.74,), per_height=40)
    assert any(t.pitch < 0 for t in plain) and any(t.pitch > 0 for t in plain)
    for t in plain:
        fingers = t.rotation[:, 0]
        assert np.sign(fingers[2]) == np.sign(t.pitch)
        assert fingers[2] == pytest.approx(np.sin(t.pitch), abs=1e-12)
        assert rotation_angle(t.rotation) <= np.deg2rad(45 + 15 + 10) + 1e-9


def test_accept_keeps_first_accepted_per_hand_in_candidate_order():
    seen: list[int] = []

    def accept(t: ReachTarget) -> bool:
        seen.append(t.candidate)
        return t.position[2] - t.table_height > 0.10  # reject low targets

    bench = select_reach_benchmark(table_heights=(0.74,), per_height=10, accept=accept)
    kept = bench.targets
    assert len(kept) == 10 and bench.complete
    assert all(t.position[2] - 0.74 > 0.10 for t in kept)
    assert [t.candidate for t in kept] == sorted(t.candidate for t in kept)
    # the kept ones are exactly the first 5 accepted of each hand
    allc = select_reach_benchmark(table_heights=(0.74,), per_height=100).targets
    for hand in Hand:
        first = [t.candidate for t in allc if t.hand is hand and t.position[2] - 0.74 > 0.10][:5]
        assert [t.candidate for t in kept if t.hand is hand] == first
        # accepted targets are the same draws as without filtering
    by_c = {t.candidate: t for t in allc}
    for t in kept:
        np.testing.assert_array_equal(t.T_heading_palm, by_c[t.candidate].T_heading_palm)
    assert len(seen) <= 100


def test_strict_level_first_then_relaxed():
    strict = lambda t: abs(t.position[1]) < 0.15  # noqa: E731
    loose = lambda t: True  # noqa: E731
    bench = select_reach_benchmark(table_heights=(0.88,), per_height=60, accept=[strict, loose])
    assert len(bench.targets) == 60
    n_strict = sum(t.level == 0 for t in bench.targets)
    assert all(abs(t.position[1]) < 0.15 for t in bench.targets if t.level == 0)
    assert 0 < n_strict < 60
    # every strictly-accepted candidate among the 100 was kept before any loose one
    allc = select_reach_benchmark(table_heights=(0.88,), per_height=100).targets
    for hand in Hand:
        strict_all = [t.candidate for t in allc if t.hand is hand and strict(t)]
        kept_strict = [t.candidate for t in bench.targets if t.hand is hand and t.level == 0]
        assert kept_strict == strict_all[:30]


def test_shortfall_is_reported():
    only_left = lambda t: t.hand is Hand.LEFT  # noqa: E731
    bench = select_reach_benchmark(table_heights=(0.50,), per_height=60, accept=only_left)
    h = bench.heights[0]
    assert h.accepted[Hand.LEFT] == 30 and h.accepted[Hand.RIGHT] == 0
    assert h.shortfall == 30 and not bench.complete
    assert bench.n_expected == 60
    with pytest.warns(UserWarning, match="right 0/30"):
        ts = sample_reach_targets(table_heights=(0.50,), accept=only_left)
    assert len(ts) == 30
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sample_reach_targets(table_heights=(0.50,), per_height=4)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"per_height": 7},
        {"per_height": 0},
        {"table_heights": ()},
        {"table_heights": (2.0,)},
        {"per_height": 60, "max_candidates": 50},
        {"envelope_radius": -0.1},
        {"accept": []},
    ],
)
def test_invalid_arguments_raise(kwargs):
    with pytest.raises(InvalidInputError):
        sample_reach_targets(**kwargs)


def test_bad_neutral_rotation_and_target_validation():
    with pytest.raises(InvalidInputError):
        sample_reach_targets(per_height=2, neutral_rotation=lambda h: 2 * np.eye(3))
    t = sample_reach_targets(per_height=2)[0]
    with pytest.raises(InvalidInputError):
        ReachTarget(0, 0, Hand.LEFT, 0.74, 0.3, np.eye(3), 0, 0, 0, 0.0, 0.5)
    assert not t.T_heading_palm.flags.writeable
