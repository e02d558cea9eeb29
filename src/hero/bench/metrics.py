"""Reach-benchmark metrics: per-episode window means, success flags and aggregates (facts §7 "Metrics").

An episode is judged on the active hand's palm: world translation error (m), geodesic rotation error (rad)
and the upper-body joint error (mean |Δq| over the 14 arm joints, or 17 with the waist). Open-loop runs are
judged on the hold window [reach_end, hold_end); closed-loop runs on the final window, the last second
before the padded end. Success flags are fail-free:

- S7.5: hold mean ≤ 7.5 cm and ≤ 15°;   S5: hold mean ≤ 5 cm and ≤ 10°;
- C3: final-window mean ≤ 3 cm and ≤ 15°.

Rates carry Wilson 95 % score intervals. This module only reads arrays; it knows nothing of the controller.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hero.errors import InvalidInputError

# facts §7 "Success"
S75_TRANSLATION, S75_ROTATION = 0.075, np.deg2rad(15.0)
S5_TRANSLATION, S5_ROTATION = 0.05, np.deg2rad(10.0)
C3_TRANSLATION, C3_ROTATION = 0.03, np.deg2rad(15.0)
FINAL_WINDOW_LENGTH = 1.0  # s, facts §7 "Windows": the last 1 s before the padded end
PERCENTILES = (50, 80, 90)  # the paper's CDF appendix quotes the 80 % and 90 % points


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval for k successes out of n (z = 1.96: 95 %). n = 0 gives the vacuous (0, 1)."""
    if n < 0 or not 0 <= k <= n:
        raise InvalidInputError(f"need 0 ≤ k ≤ n, got k={k}, n={n}")
    if not (np.isfinite(z) and z > 0):
        raise InvalidInputError(f"z must be a positive finite number, got {z}")
    if n == 0:
        return 0.0, 1.0
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if k == 0 else max(0.0, centre - half)  # exact ends: rounding must not exclude p̂ = 0 or 1
    hi = 1.0 if k == n else min(1.0, centre + half)
    return float(lo), float(hi)


@dataclass(frozen=True)
class Window:
    """A half-open time window [start, end) in seconds."""

    start: float
    end: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.start) and np.isfinite(self.end) and self.end > self.start):
            raise InvalidInputError(f"window needs finite start < end, got [{self.start}, {self.end})")

    @classmethod
    def final(cls, end_time: float, length: float = FINAL_WINDOW_LENGTH) -> "Window":
        """The closed-loop final window: the last ``length`` seconds before ``end_time``."""
        return cls(end_time - length, end_time)

    def mask(self, time: np.ndarray) -> np.ndarray:
        return (time >= self.start) & (time < self.end)


@dataclass(frozen=True)
class EpisodeLog:
    """Per-step errors of one reach episode (active hand), sampled at the control rate."""

    time: np.ndarray  # (T,) s, increasing
    translation_error: np.ndarray  # (T,) m, world palm position error
    rotation_error: np.ndarray  # (T,) rad, geodesic palm rotation error
    joint_error: np.ndarray  # (T,) rad, mean |Δq| over the arm (and waist) joints
    fell: bool | np.ndarray = False  # whether (or per step, when) the episode failed

    def __post_init__(self) -> None:
        t = np.asarray(self.time, dtype=float)
        if t.ndim != 1 or t.size == 0:
            raise InvalidInputError(f"time must be a non-empty 1-D array, got shape {t.shape}")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InvalidInputError("time must be finite and strictly increasing")
        object.__setattr__(self, "time", t)
        for name in ("translation_error", "rotation_error", "joint_error"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != t.shape:
                raise InvalidInputError(f"{name} must have the shape of time {t.shape}, got {v.shape}")
            if np.any(v < 0):
                raise InvalidInputError(f"{name} must be non-negative (NaN marks missing samples)")
            object.__setattr__(self, name, v)
        f = np.asarray(self.fell, dtype=bool)
        if f.ndim != 0 and f.shape != t.shape:
            raise InvalidInputError(f"fell must be a bool or an array shaped like time {t.shape}, got {f.shape}")
        object.__setattr__(self, "fell", f)

    @property
    def any_fell(self) -> bool:
        return bool(np.any(self.fell))


@dataclass(frozen=True)
class EpisodeMetrics:
    """The judged numbers of one episode. Headline errors are the final window when there is one, else hold."""

    hold_translation: float  # m
    hold_rotation: float  # rad
    hold_joint: float  # rad
    final_translation: float | None  # m, closed loop only
    final_rotation: float | None
    final_joint: float | None
    fell: bool
    meta: Mapping[str, Any] = field(default_factory=dict, compare=False)

    @property
    def has_final(self) -> bool:
        return self.final_translation is not None

    @property
    def translation_error(self) -> float:
        return self.final_translation if self.final_translation is not None else self.hold_translation

    @property
    def rotation_error(self) -> float:
        return self.final_rotation if self.final_rotation is not None else self.hold_rotation

    @property
    def joint_error(self) -> float:
        return self.final_joint if self.final_joint is not None else self.hold_joint

    @property
    def s75(self) -> bool:
        return _ok(self.fell, self.hold_translation, self.hold_rotation, S75_TRANSLATION, S75_ROTATION)

    @property
    def s5(self) -> bool:
        return _ok(self.fell, self.hold_translation, self.hold_rotation, S5_TRANSLATION, S5_ROTATION)

    @property
    def c3(self) -> bool:
        if self.final_translation is None or self.final_rotation is None:
            return False
        return _ok(self.fell, self.final_translation, self.final_rotation, C3_TRANSLATION, C3_ROTATION)


_BOUNDARY_TOL = 1e-9  # m / rad: thresholds are inclusive; this absorbs the rounding of a window mean


def _ok(fell: bool, trans: float, rot: float, max_trans: float, max_rot: float) -> bool:
    # NaN (no samples in the window) compares False, so an empty window never succeeds
    return (not fell) and bool(trans <= max_trans + _BOUNDARY_TOL) and bool(rot <= max_rot + _BOUNDARY_TOL)


def _window_mean(values: np.ndarray, mask: np.ndarray) -> float:
    sel = values[mask]
    sel = sel[np.isfinite(sel)]
    return float(sel.mean()) if sel.size else float("nan")


def episode_metrics(
    log: EpisodeLog,
    hold_window: Window | tuple[float, float],
    final_window: Window | tuple[float, float] | None = None,
    meta: Mapping[str, Any] | None = None,
) -> EpisodeMetrics:
    """Window means of one episode. A window without samples (e.g. after an early fall) gives NaN."""
    hold = hold_window if isinstance(hold_window, Window) else Window(*hold_window)
    m = hold.mask(log.time)
    final: tuple[float | None, float | None, float | None] = (None, None, None)
    if final_window is not None:
        fw = final_window if isinstance(final_window, Window) else Window(*final_window)
        f = fw.mask(log.time)
        final = (_window_mean(log.translation_error, f), _window_mean(log.rotation_error, f),
                 _window_mean(log.joint_error, f))
    return EpisodeMetrics(
        hold_translation=_window_mean(log.translation_error, m),
        hold_rotation=_window_mean(log.rotation_error, m),
        hold_joint=_window_mean(log.joint_error, m),
        final_translation=final[0], final_rotation=final[1], final_joint=final[2],
        fell=log.any_fell, meta=dict(meta or {}),
    )


def _summary(values: np.ndarray) -> dict[str, float]:
    v = values[np.isfinite(values)]
    if v.size == 0:
        nan = float("nan")
        return {"mean": nan, "std": nan, **{f"p{p}": nan for p in PERCENTILES}, "n": 0}
    out = {"mean": float(v.mean()), "std": float(v.std())}  # population std (ddof = 0)
    out.update({f"p{p}": float(np.percentile(v, p)) for p in PERCENTILES})
    out["n"] = int(v.size)
    return out


def _rate(flags: Sequence[bool], missing: int = 0) -> dict[str, Any]:
    """k of n with a Wilson 95 % interval; ``missing`` episodes count as failures (n grows, k does not)."""
    k, n = int(sum(flags)), len(flags) + missing
    lo, hi = wilson_interval(k, n)
    return {"k": k, "n": n, "rate": (k / n) if n else float("nan"), "ci95": [lo, hi]}


def aggregate(
    episodes: Iterable[EpisodeMetrics],
    n_expected: int | None = None,
    include_fallen: bool = False,
    missing_as_failures: bool = True,
) -> dict[str, Any]:
    """Benchmark summary: error statistics in cm / deg / rad, success rates with Wilson 95 % CIs, fall rate.

    Error statistics use the headline errors of episodes that did not fall (all episodes with
    ``include_fallen``); success and fall rates count every episode. ``n_expected`` is how many targets
    the protocol asked for, so missed targets stay visible (``n_missing``); with ``missing_as_failures``
    they count as failed S7.5 / S5 attempts (and as failed C3 attempts when any episode is closed loop).
    """
    eps = list(episodes)
    if n_expected is not None and n_expected < len(eps):
        raise InvalidInputError(f"n_expected ({n_expected}) is smaller than the number of episodes ({len(eps)})")
    judged = [e for e in eps if include_fallen or not e.fell]
    trans = np.array([e.translation_error for e in judged], dtype=float)
    rot = np.array([e.rotation_error for e in judged], dtype=float)
    joint = np.array([e.joint_error for e in judged], dtype=float)
    n_fell = sum(e.fell for e in eps)
    closed = [e for e in eps if e.has_final]
    n_missing = (n_expected - len(eps)) if n_expected is not None else 0
    miss = n_missing if missing_as_failures else 0
    return {
        "n": len(eps),
        "n_expected": n_expected if n_expected is not None else len(eps),
        "n_missing": n_missing,
        "n_fell": int(n_fell),
        "fall_rate": _rate([e.fell for e in eps]),
        "errors_include_fallen": include_fallen,
        "translation_cm": _summary(100.0 * trans),
        "rotation_deg": _summary(np.rad2deg(rot)),
        "joint_rad": _summary(joint),
        "S7.5": _rate([e.s75 for e in eps], miss),
        "S5": _rate([e.s5 for e in eps], miss),
        "C3": _rate([e.c3 for e in closed], miss if closed else 0),
    }


def aggregate_by(
    episodes: Iterable[EpisodeMetrics], key: Callable[[EpisodeMetrics], str], **kwargs: Any
) -> dict[str, dict[str, Any]]:
    """:func:`aggregate` per group (e.g. per table height or hand), groups in first-seen order."""
    groups: dict[str, list[EpisodeMetrics]] = {}
    for e in episodes:
        groups.setdefault(key(e), []).append(e)
    return {k: aggregate(v, **kwargs) for k, v in groups.items()}
