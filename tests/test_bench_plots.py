"""Tests of hero.bench.plots: the figures are written as valid PNG files and bad inputs are rejected."""

from __future__ import annotations

import numpy as np
import pytest

from hero.bench.plots import empirical_cdf, plot_cdf, plot_episode, plot_error_vs_time
from hero.errors import InvalidInputError

PNG = b"\x89PNG\r\n\x1a\n"


def _is_png(p) -> bool:
    return p.is_file() and p.read_bytes()[:8] == PNG and p.stat().st_size > 1000


def test_empirical_cdf():
    x, y = empirical_cdf(np.array([3.0, np.nan, 1.0, 2.0]))
    np.testing.assert_array_equal(x, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(y, [1 / 3, 2 / 3, 1.0])


def test_plot_cdf_writes_png(tmp_path):
    rng = np.random.default_rng(0)
    p = plot_cdf(
        {"HERO": rng.gamma(2, 1.2, 180), "w/o replan": rng.gamma(2, 2.5, 180), "empty": np.array([])},
        "translation error (cm)",
        tmp_path / "cdf" / "trans.png",
    )
    assert _is_png(p)
    with pytest.raises(InvalidInputError):
        plot_cdf({}, "x", tmp_path / "x.png")


def test_plot_error_vs_time_writes_png(tmp_path):
    rng = np.random.default_rng(1)
    t = np.arange(0, 12, 0.02)
    curves = np.exp(-t)[None, :] * 10 + rng.uniform(0, 1, (5, t.size))
    curves[0, :10] = np.nan
    p = plot_error_vs_time(
        t, {"replan": curves, "no replan": curves + 2}, tmp_path / "curve.png", replan_times=[2.0, 5.0, 8.0]
    )
    assert _is_png(p)
    with pytest.raises(InvalidInputError):
        plot_error_vs_time(t, {"bad": np.zeros((2, 3))}, tmp_path / "bad.png")


def test_plot_episode_writes_png(tmp_path):
    t = np.arange(0, 6, 0.02)
    p = plot_episode(
        t,
        0.1 * np.exp(-t),
        0.5 * np.exp(-t),
        tmp_path / "ep.png",
        events=[(2.0, "replan"), (5.0, "replan"), (5.5, "grasp trigger")],
    )
    assert _is_png(p)
    with pytest.raises(InvalidInputError):
        plot_episode(t, t[:-1], t, tmp_path / "bad.png")
