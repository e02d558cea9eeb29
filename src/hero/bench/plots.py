"""Benchmark figures as PNG files: error CDFs (paper appendix CDF figure), error-vs-time curves (paper
trajectory figure) and a single reach run with its events.

Figures are drawn on matplotlib's Agg canvas directly, so no pyplot state or display backend is touched.
Inputs are in SI units; axes show cm and degrees where the caller's label says so (pass converted arrays).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from hero.errors import InvalidInputError

DPI = 150


def _save(fig: Figure, path: str | os.PathLike) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(p, dpi=DPI, format="png")
    return p


def empirical_cdf(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sorted finite values and their cumulative fractions k/n (k = 1..n)."""
    v = np.sort(np.asarray(values, dtype=float).ravel())
    v = v[np.isfinite(v)]
    return v, np.arange(1, v.size + 1) / max(v.size, 1)


def _line_style(i: int) -> dict[str, str]:
    """Matplotlib's ten colours, then the same colours dashed, so eleven or more methods stay apart."""
    return {"color": f"C{i % 10}", "ls": ("-", "--", ":")[(i // 10) % 3]}


def plot_cdf(
    errors_by_method: Mapping[str, np.ndarray],
    xlabel: str,
    path: str | os.PathLike,
    title: str | None = None,
    marks: Sequence[float] = (0.8, 0.9),
) -> Path:
    """One step CDF per method; dotted lines at the ``marks`` fractions the paper quotes (80 %, 90 %)."""
    if not errors_by_method:
        raise InvalidInputError("plot_cdf needs at least one method")
    fig = Figure(figsize=(5.0, 3.6))
    ax = fig.add_subplot()
    for i, (name, errs) in enumerate(errors_by_method.items()):
        x, y = empirical_cdf(errs)
        if x.size == 0:
            continue
        ax.step(
            np.concatenate([[x[0]], x]),
            np.concatenate([[0.0], y]),
            where="post",
            label=f"{name} (n={x.size})",
            **_line_style(i),
        )
    for m in marks:
        ax.axhline(m, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("fraction of episodes")
    ax.set_ylim(0.0, 1.02)
    ax.set_xlim(left=0.0)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return _save(fig, path)


def plot_error_vs_time(
    time: np.ndarray,
    curves_by_method: Mapping[str, np.ndarray],
    path: str | os.PathLike,
    replan_times: Sequence[float] | None = None,
    ylabel: str = "translation error (cm)",
    title: str | None = None,
) -> Path:
    """Per method: individual episodes as transparent lines, their (NaN-ignoring) mean solid; grey dashed
    vertical lines at the replan times. Each curve array is (N_episodes, T) over the shared ``time`` (T,)."""
    t = np.asarray(time, dtype=float)
    if t.ndim != 1:
        raise InvalidInputError(f"time must be 1-D, got shape {t.shape}")
    if not curves_by_method:
        raise InvalidInputError("plot_error_vs_time needs at least one method")
    fig = Figure(figsize=(6.4, 3.6))
    ax = fig.add_subplot()
    for i, (name, curves) in enumerate(curves_by_method.items()):
        c = np.atleast_2d(np.asarray(curves, dtype=float))
        if c.shape[1] != t.size:
            raise InvalidInputError(f"{name}: curves must be (N, {t.size}), got {c.shape}")
        style = _line_style(i)
        for row in c:
            ax.plot(t, row, color=style["color"], alpha=0.15, lw=0.7)
        with np.errstate(invalid="ignore"):
            valid = np.isfinite(c).any(axis=0)
            mean = np.full(t.size, np.nan)
            mean[valid] = np.nanmean(c[:, valid], axis=0)
        ax.plot(t, mean, lw=2.0, label=f"{name} (mean of {c.shape[0]})", **style)
    for k, tr in enumerate(replan_times or ()):
        ax.axvline(tr, color="0.5", ls="--", lw=0.8, label="replan" if k == 0 else None)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return _save(fig, path)


def plot_episode(
    time: np.ndarray,
    translation_err: np.ndarray,
    rotation_err: np.ndarray,
    path: str | os.PathLike,
    events: Sequence[tuple[float, str]] | None = None,
    title: str | None = None,
) -> Path:
    """One reach run: palm translation (m → cm, left axis) and rotation (rad → deg, right axis) errors over
    time, with labelled vertical markers for events such as replans or the grasp trigger."""
    t = np.asarray(time, dtype=float)
    e_t = np.asarray(translation_err, dtype=float)
    e_r = np.asarray(rotation_err, dtype=float)
    if t.ndim != 1 or e_t.shape != t.shape or e_r.shape != t.shape:
        raise InvalidInputError("time, translation_err and rotation_err must be 1-D arrays of equal length")
    fig = Figure(figsize=(6.4, 3.6))
    ax = fig.add_subplot()
    ax.plot(t, 100.0 * e_t, color="C0", label="translation (cm)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("translation error (cm)", color="C0")
    ax.set_ylim(bottom=0.0)
    ax2 = ax.twinx()
    ax2.plot(t, np.rad2deg(e_r), color="C1", label="rotation (deg)")
    ax2.set_ylabel("rotation error (deg)", color="C1")
    ax2.set_ylim(bottom=0.0)
    styles = {"replan": ("0.5", "--")}
    seen: set[str] = set()
    for te, label in events or ():
        color, ls = styles.get(label.split()[0].lower() if label else "", ("C2", "-."))
        ax.axvline(te, color=color, ls=ls, lw=0.9, label=label if label not in seen else None)
        seen.add(label)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return _save(fig, path)
