"""Tests of hero.bench.metrics: windows, the fail rule, success flags, Wilson intervals and aggregates, as the authors
score hero_bench_v1 (sim2sim/bench/summary.py, closed_loop_summary.py, terminations.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hero.bench.metrics import (
    EpisodeLog,
    EpisodeMetrics,
    Window,
    aggregate,
    aggregate_by,
    episode_metrics,
    protocol_failures,
    protocol_metrics,
    protocol_windows,
    wilson_interval,
)
from hero.errors import InvalidInputError

DT = 0.02


def _log(trans: float, rot_deg: float, joint: float = 0.1, T: float = 10.0, fell=False) -> EpisodeLog:
    t = np.arange(0.0, T, DT)
    return EpisodeLog(t, np.full(t.size, trans), np.full(t.size, np.deg2rad(rot_deg)), np.full(t.size, joint), fell)


def _ep(trans: float, rot_deg: float, joint: float = 0.1, fell: bool = False, final: bool = True) -> EpisodeMetrics:
    return episode_metrics(_log(trans, rot_deg, joint, fell=fell), (2.0, 4.0), Window.final(10.0) if final else None)


# ---------------------------------------------------------------- Wilson
def test_wilson_known_values():
    # reference values of the Wilson score interval (z = 1.96)
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-3) and hi == pytest.approx(0.9433, abs=1e-3)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-3)
    lo, hi = wilson_interval(10, 10)
    assert lo == pytest.approx(0.7225, abs=1e-3) and hi == 1.0
    assert wilson_interval(0, 0) == (0.0, 1.0)


@given(st.integers(1, 500), st.data())
@settings(max_examples=50, deadline=None)
def test_wilson_contains_point_estimate_and_shrinks(n, data):
    k = data.draw(st.integers(0, n))
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    lo4, hi4 = wilson_interval(4 * k, 4 * n)
    assert hi4 - lo4 < hi - lo


@pytest.mark.parametrize("k,n", [(-1, 5), (6, 5), (0, -1)])
def test_wilson_rejects_bad_counts(k, n):
    with pytest.raises(InvalidInputError):
        wilson_interval(k, n)


# ---------------------------------------------------------------- logs and windows
def test_window_means_use_only_the_window():
    t = np.arange(0.0, 6.0, DT)
    trans = np.where(t < 2.0, 0.5, 0.02)  # large while reaching, small in hold
    trans[t >= 4.0] = 0.04  # after hold
    rot = np.where(t < 2.0, 1.0, 0.1)
    joint = np.where(t < 2.0, 0.3, 0.2)
    m = episode_metrics(EpisodeLog(t, trans, rot, joint), (2.0, 4.0), Window.final(6.0))
    assert m.hold_translation == pytest.approx(0.02)
    assert m.hold_rotation == pytest.approx(0.1)
    assert m.hold_joint == pytest.approx(0.2)
    assert m.final_translation == pytest.approx(0.04)  # last second [5, 6)
    assert m.translation_error == m.final_translation  # closed loop: final window is the headline
    assert m.rotation_error == m.final_rotation and m.joint_error == m.final_joint
    open_loop = episode_metrics(EpisodeLog(t, trans, rot, joint), Window(2.0, 4.0))
    assert not open_loop.has_final and open_loop.translation_error == pytest.approx(0.02)
    assert not open_loop.c3


def test_hold_window_is_half_open():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    e = np.array([9.0, 1.0, 2.0, 9.0])
    m = episode_metrics(EpisodeLog(t, e, e, e), (1.0, 3.0))
    assert m.hold_translation == pytest.approx(1.5)


def test_empty_window_gives_nan_and_no_success():
    m = episode_metrics(_log(0.01, 1.0, T=1.0), (2.0, 4.0))
    assert np.isnan(m.hold_translation)
    assert not m.s75 and not m.s5


def test_nan_samples_are_ignored():
    t = np.arange(0.0, 1.0, 0.1)
    e = np.full(t.size, 0.02)
    e[3] = np.nan
    m = episode_metrics(EpisodeLog(t, e, e, e), (0.0, 1.0))
    assert m.hold_translation == pytest.approx(0.02)


def test_fell_per_step_array():
    t = np.arange(0.0, 1.0, 0.1)
    z = np.zeros(t.size)
    fell = np.zeros(t.size, bool)
    fell[-1] = True
    assert EpisodeLog(t, z, z, z, fell).any_fell
    assert not EpisodeLog(t, z, z, z, np.zeros(t.size, bool)).any_fell


@pytest.mark.parametrize(
    "bad",
    [
        dict(time=np.array([0.0, 0.0, 1.0])),
        dict(time=np.array([])),
        dict(translation_error=np.zeros(2)),
        dict(rotation_error=-np.ones(3)),
        dict(fell=np.zeros(2, bool)),
    ],
)
def test_invalid_logs_raise(bad):
    base = dict(
        time=np.arange(3.0),
        translation_error=np.zeros(3),
        rotation_error=np.zeros(3),
        joint_error=np.zeros(3),
        fell=False,
    )
    base.update(bad)
    with pytest.raises(InvalidInputError):
        EpisodeLog(**base)


def test_invalid_window_raises():
    with pytest.raises(InvalidInputError):
        Window(2.0, 2.0)
    with pytest.raises(InvalidInputError):
        Window(0.0, float("nan"))


# ---------------------------------------------------------------- success thresholds
@pytest.mark.parametrize(
    "trans,rot,s75,s5,c3",
    [
        (0.02, 5.0, True, True, True),
        (0.03, 15.0, True, False, True),  # C3 and S7.5 boundaries are inclusive
        (0.031, 9.0, True, True, False),
        (0.05, 10.0, True, True, False),
        (0.051, 9.0, True, False, False),
        (0.075, 15.0, True, False, False),
        (0.076, 1.0, False, False, False),
        (0.01, 15.5, False, False, False),
    ],
)
def test_success_flags(trans, rot, s75, s5, c3):
    m = _ep(trans, rot)
    assert (m.s75, m.s5, m.c3) == (s75, s5, c3)


def test_success_flags_are_fail_free():
    m = _ep(0.01, 1.0, fell=True)
    assert m.fell and not m.s75 and not m.s5 and not m.c3


# ---------------------------------------------------------------- aggregate
def test_aggregate_statistics_and_rates():
    trans = [0.01, 0.02, 0.03, 0.04, 0.06]
    eps = [_ep(x, 5.0, joint=0.1 + i * 0.01) for i, x in enumerate(trans)]
    eps.append(_ep(0.20, 5.0, fell=True))
    agg = aggregate(eps)
    assert agg["n"] == 6 and agg["n_fell"] == 1 and agg["n_missing"] == 0
    # errors over every target, the failed one included (the authors' summaries); fail-free ones apart
    every = 100 * np.array(trans + [0.20])
    assert agg["translation_cm"]["n"] == 6 and agg["translation_cm"]["mean"] == pytest.approx(every.mean())
    cm = 100 * np.array(trans)
    ff = agg["fail_free"]
    assert ff["n"] == 5
    assert ff["translation_cm"]["mean"] == pytest.approx(cm.mean())
    assert ff["translation_cm"]["std"] == pytest.approx(cm.std())
    assert ff["translation_cm"]["p50"] == pytest.approx(3.0)
    assert ff["translation_cm"]["p80"] == pytest.approx(np.percentile(cm, 80))
    assert ff["translation_cm"]["p90"] == pytest.approx(np.percentile(cm, 90))
    assert ff["rotation_deg"]["mean"] == pytest.approx(5.0)
    assert ff["joint_rad"]["mean"] == pytest.approx(0.12)
    assert agg["hold"]["n"] == 6 and agg["hold"]["translation_cm"]["mean"] == pytest.approx(every.mean())
    assert agg["S7.5"]["k"] == 5 and agg["S7.5"]["n"] == 6
    assert agg["S5"]["k"] == 4
    assert agg["C3"]["k"] == 3
    assert agg["S7.5"]["ci95"] == pytest.approx(list(wilson_interval(5, 6)))
    assert agg["fall_rate"]["rate"] == pytest.approx(1 / 6)
    fail_free_only = aggregate(eps, include_fallen=False)
    assert fail_free_only["translation_cm"]["n"] == 5


def test_aggregate_counts_missing_targets():
    eps = [_ep(0.01, 1.0) for _ in range(4)]
    agg = aggregate(eps, n_expected=6)
    assert agg["n_missing"] == 2 and agg["n_expected"] == 6
    assert agg["S5"]["k"] == 4 and agg["S5"]["n"] == 6
    assert agg["C3"]["n"] == 6
    lenient = aggregate(eps, n_expected=6, missing_as_failures=False)
    assert lenient["S5"]["n"] == 4 and lenient["n_missing"] == 2
    with pytest.raises(InvalidInputError):
        aggregate(eps, n_expected=3)


def test_aggregate_open_loop_has_no_c3_attempts_and_empty_is_safe():
    agg = aggregate([_ep(0.01, 1.0, final=False)])
    assert agg["C3"]["n"] == 0 and np.isnan(agg["C3"]["rate"])
    empty = aggregate([])
    assert empty["n"] == 0 and np.isnan(empty["translation_cm"]["mean"])


def test_aggregate_by_groups():
    eps = [
        episode_metrics(_log(0.01, 1.0), (2.0, 4.0), meta={"height": "h050"}),
        episode_metrics(_log(0.09, 1.0), (2.0, 4.0), meta={"height": "h074"}),
        episode_metrics(_log(0.03, 1.0), (2.0, 4.0), meta={"height": "h050"}),
    ]
    groups = aggregate_by(eps, key=lambda e: e.meta["height"])
    assert list(groups) == ["h050", "h074"]
    assert groups["h050"]["n"] == 2 and groups["h050"]["translation_cm"]["mean"] == pytest.approx(2.0)
    assert groups["h074"]["S7.5"]["k"] == 0


# ---------------------------------------------------------------- the protocol's windows, fail rule and pairing
def test_protocol_windows_follow_the_end_of_the_first_reach():
    hold, final = protocol_windows(2.5)
    assert (hold.start, hold.end) == (2.5, 5.5)  # [reach end, + 3 s)
    assert (final.start, final.end) == (8.5, 9.5)  # the closed loop's second after reach end + 6 s


def test_fail_rule_fall_and_anchor_xy():
    ref = np.array([[0.0, 0.0, 0.70], [0.0, 0.0, 0.70], [0.0, 0.0, 0.45], [0.0, 0.0, 0.70], [0.0, 0.0, 0.70]])
    pel = np.array([[0.0, 0.0, 0.69], [0.0, 0.0, 0.29], [0.0, 0.0, 0.20], [0.45, 0.0, 0.69], [0.4, 0.31, 0.69]])
    f = protocol_failures(pel, ref)
    # a fall needs the pelvis below 0.30 m while the reference is above 0.50 m (a low reference suppresses it)
    assert f["fall"].tolist() == [False, True, False, False, False]
    # the pelvis more than 0.5 m (xy) from the reference
    assert f["anchor_xy"].tolist() == [False, False, False, False, True]
    with pytest.raises(InvalidInputError):
        protocol_failures(pel, ref[:3])


def test_a_failure_counts_for_the_windows_it_precedes():
    t = np.arange(0.0, 10.0, DT)
    fell = t >= 6.0  # fails after the hold window, before the final one
    log = EpisodeLog(t, np.full(t.size, 0.01), np.full(t.size, 0.01), np.full(t.size, 0.1), fell)
    m = episode_metrics(log, Window(2.0, 5.0), Window(8.0, 9.0))
    assert m.hold_failed is False and m.fell is True
    assert m.s75 and m.s5 and not m.c3
    assert log.failed_before(6.0) is False and log.failed_before(6.01) is True


def test_protocol_pairs_the_open_loop_hold_with_the_closed_loop_final():
    open_loop = episode_metrics(_log(0.06, 8.0), (2.0, 4.0), Window.final(10.0))  # S7.5 yes, S5 no
    closed = episode_metrics(_log(0.01, 2.0), (2.0, 4.0), Window.final(10.0))  # would pass everything alone
    m = protocol_metrics(open_loop, closed)
    assert m.hold_translation == pytest.approx(0.06) and m.final_translation == pytest.approx(0.01)
    assert m.s75 and not m.s5 and m.c3
    # a missing open-loop run leaves S7.5 / S5 failed, a missing closed loop C3
    assert not protocol_metrics(None, closed).s75 and protocol_metrics(None, closed).c3
    only_open = protocol_metrics(open_loop, None)
    assert only_open.s75 and not only_open.c3 and only_open.fell
