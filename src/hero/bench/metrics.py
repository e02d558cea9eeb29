"""Reach-benchmark scoring as the authors score ``hero_bench_v1`` (``sim2sim/bench/summary.py``,
``closed_loop_summary.py``, ``terminations.py``): window means, the fail rule, S7.5 / S5 / C3 and aggregates.

An episode is judged on the active hand's palm: world translation error (m), world rotation error (rad) and the
arm joint error (mean |Δq| over the 14 arm joints against the first plan). Two windows, both relative to the end of
the first reach: the hold window [reach end, + 3 s), where the open loop (no replanning) is judged, and the closed
loop's final window, the last second of the run that ends 7 s after the reach. A failure is the pelvis below 0.30 m
while the reference pelvis is above 0.50 m, or the pelvis more than 0.5 m (xy) from the reference pelvis; a window's
flag counts a failure at any time before the window ends. Success flags are fail-free:

- S7.5: open loop, hold mean ≤ 7.5 cm and ≤ 15°;   S5: open loop, hold mean ≤ 5 cm and ≤ 10°;
- C3: closed loop, final-window mean ≤ 3 cm and ≤ 15°.

Rates carry Wilson 95 % score intervals over every target. Error statistics are taken over every target, with a
separate block over the fail-free ones. This module only reads arrays; it knows nothing of the controller.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hero.bench.protocol import HERO_BENCH_V1, ReachProtocol
from hero.errors import InvalidInputError

S75_TRANSLATION, S75_ROTATION = HERO_BENCH_V1.s75
S5_TRANSLATION, S5_ROTATION = HERO_BENCH_V1.s5
C3_TRANSLATION, C3_ROTATION = HERO_BENCH_V1.c3
FINAL_WINDOW_LENGTH = HERO_BENCH_V1.final_window_s
PERCENTILES = (50, 80, 90)  # the authors' summaries and the paper's CDF appendix quote p50 / p80 / p90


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
    def final(cls, end_time: float, length: float = FINAL_WINDOW_LENGTH) -> Window:
        """The closed-loop final window: the last ``length`` seconds before ``end_time``."""
        return cls(end_time - length, end_time)

    def mask(self, time: np.ndarray) -> np.ndarray:
        return (time >= self.start) & (time < self.end)


def protocol_windows(reach_end: float, protocol: ReachProtocol = HERO_BENCH_V1) -> tuple[Window, Window]:
    """(hold, final) windows of an episode whose first reach ends at ``reach_end`` (s)."""
    a, b = protocol.final_window
    return Window(reach_end, reach_end + protocol.hold_s), Window(reach_end + a, reach_end + b)


def protocol_failures(
    pelvis_world: np.ndarray, reference_pelvis_world: np.ndarray, protocol: ReachProtocol = HERO_BENCH_V1
) -> dict[str, np.ndarray]:
    """Per step, the protocol's fail causes: ``fall`` (pelvis below 0.30 m while the reference pelvis is above
    0.50 m) and ``anchor_xy`` (pelvis xy more than 0.5 m from the reference pelvis)."""
    p = np.asarray(pelvis_world, float)
    r = np.asarray(reference_pelvis_world, float)
    if p.ndim != 2 or p.shape[1] != 3 or r.shape != p.shape:
        raise InvalidInputError(f"pelvis and reference pelvis must both be (T, 3), got {p.shape} and {r.shape}")
    fall = (p[:, 2] < protocol.fall_pelvis_z) & (r[:, 2] > protocol.fall_reference_pelvis_z)
    anchor = np.linalg.norm(p[:, :2] - r[:, :2], axis=1) > protocol.anchor_xy
    return {"fall": fall, "anchor_xy": anchor}


@dataclass(frozen=True)
class EpisodeLog:
    """Per-step errors of one reach episode (active hand), sampled at the control rate."""

    time: np.ndarray  # (T,) s, increasing
    translation_error: np.ndarray  # (T,) m, world palm position error
    rotation_error: np.ndarray  # (T,) rad, world palm rotation error
    joint_error: np.ndarray  # (T,) rad, mean |Δq| over the arm joints
    fell: bool | np.ndarray = False  # whether (or per step, when) the protocol's fail rule fired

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

    def failed_before(self, t_end: float) -> bool:
        """Whether the fail rule fired at any step before ``t_end``."""
        if self.fell.ndim == 0:
            return bool(self.fell)
        return bool(np.any(self.fell[self.time < t_end]))


@dataclass(frozen=True)
class EpisodeMetrics:
    """The judged numbers of one target: the hold window (open loop) and the final window (closed loop), each with
    whether a failure came before its end. Headline errors are the final window's when there is one, else the hold's."""

    hold_translation: float  # m
    hold_rotation: float  # rad
    hold_joint: float  # rad
    final_translation: float | None  # m, closed loop only
    final_rotation: float | None
    final_joint: float | None
    fell: bool  # failed before the end of the headline window
    meta: Mapping[str, Any] = field(default_factory=dict, compare=False)
    hold_fell: bool | None = None  # failed before the hold window's end (None: as ``fell``)
    protocol: ReachProtocol = field(default=HERO_BENCH_V1, compare=False, repr=False)

    @property
    def hold_failed(self) -> bool:
        return self.fell if self.hold_fell is None else self.hold_fell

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
        return _ok(self.hold_failed, self.hold_translation, self.hold_rotation, *self.protocol.s75)

    @property
    def s5(self) -> bool:
        return _ok(self.hold_failed, self.hold_translation, self.hold_rotation, *self.protocol.s5)

    @property
    def c3(self) -> bool:
        if self.final_translation is None or self.final_rotation is None:
            return False
        return _ok(self.fell, self.final_translation, self.final_rotation, *self.protocol.c3)


_BOUNDARY_TOL = 1e-9  # m / rad: thresholds are inclusive; this absorbs the rounding of a window mean


def _ok(fell: bool, trans: float, rot: float, max_trans: float, max_rot: float) -> bool:
    # NaN (no samples in the window) compares False, so an empty window never succeeds
    return (not fell) and bool(trans <= max_trans + _BOUNDARY_TOL) and bool(rot <= max_rot + _BOUNDARY_TOL)


def _window_mean(values: np.ndarray, mask: np.ndarray) -> float:
    sel = values[mask]
    sel = sel[np.isfinite(sel)]
    return float(sel.mean()) if sel.size else float("nan")


def _means(log: EpisodeLog, window: Window) -> tuple[float, float, float]:
    m = window.mask(log.time)
    return (
        _window_mean(log.translation_error, m),
        _window_mean(log.rotation_error, m),
        _window_mean(log.joint_error, m),
    )


def episode_metrics(
    log: EpisodeLog,
    hold_window: Window | tuple[float, float],
    final_window: Window | tuple[float, float] | None = None,
    meta: Mapping[str, Any] | None = None,
    protocol: ReachProtocol = HERO_BENCH_V1,
) -> EpisodeMetrics:
    """Window means of one episode; a failure counts for a window when it came before the window's end. A window
    without samples (e.g. after an early end) gives NaN."""
    hold = hold_window if isinstance(hold_window, Window) else Window(*hold_window)
    final: tuple[float | None, float | None, float | None] = (None, None, None)
    end = hold.end
    if final_window is not None:
        fw = final_window if isinstance(final_window, Window) else Window(*final_window)
        final = _means(log, fw)
        end = fw.end
    return EpisodeMetrics(
        *_means(log, hold),
        *final,
        fell=log.failed_before(end),
        meta=dict(meta or {}),
        hold_fell=log.failed_before(hold.end),
        protocol=protocol,
    )


def protocol_metrics(
    open_loop: EpisodeMetrics | None, closed_loop: EpisodeMetrics | None, meta: Mapping[str, Any] | None = None
) -> EpisodeMetrics:
    """One target's protocol score: the hold window (and its failure flag) of the open-loop run, the final window
    (and its flag) of the closed-loop run. A missing run leaves its half NaN (never a success)."""
    nan = float("nan")
    hold = (
        (nan, nan, nan)
        if open_loop is None
        else (open_loop.hold_translation, open_loop.hold_rotation, open_loop.hold_joint)
    )
    hold_fell = True if open_loop is None else open_loop.hold_failed
    if closed_loop is None or not closed_loop.has_final:
        final, fell = (nan, nan, nan), True
    else:
        final = (closed_loop.final_translation, closed_loop.final_rotation, closed_loop.final_joint)
        fell = closed_loop.fell
    source = closed_loop if closed_loop is not None else open_loop
    protocol = HERO_BENCH_V1 if source is None else source.protocol
    return EpisodeMetrics(*hold, *final, fell=fell, meta=dict(meta or {}), hold_fell=hold_fell, protocol=protocol)


def _summary(values: np.ndarray) -> dict[str, float]:
    v = values[np.isfinite(values)]
    if v.size == 0:
        nan = float("nan")
        return {"mean": nan, "std": nan, **{f"p{p}": nan for p in PERCENTILES}, "n": 0}
    out = {"mean": float(v.mean()), "std": float(v.std())}  # population std (ddof = 0), as the authors'
    out.update({f"p{p}": float(np.percentile(v, p)) for p in PERCENTILES})
    out["n"] = int(v.size)
    return out


def _rate(flags: Sequence[bool], missing: int = 0) -> dict[str, Any]:
    """k of n with a Wilson 95 % interval; ``missing`` episodes count as failures (n grows, k does not)."""
    k, n = int(sum(flags)), len(flags) + missing
    lo, hi = wilson_interval(k, n)
    return {"k": k, "n": n, "rate": (k / n) if n else float("nan"), "ci95": [lo, hi]}


def _error_block(eps: list[EpisodeMetrics], final: bool) -> dict[str, Any]:
    pick = (
        (lambda e: (e.translation_error, e.rotation_error, e.joint_error))
        if final
        else (lambda e: (e.hold_translation, e.hold_rotation, e.hold_joint))
    )
    v = np.array([pick(e) for e in eps], dtype=float).reshape(-1, 3)
    return {
        "n": len(eps),
        "translation_cm": _summary(100.0 * v[:, 0]),
        "rotation_deg": _summary(np.rad2deg(v[:, 1])),
        "joint_rad": _summary(v[:, 2]),
    }


def aggregate(
    episodes: Iterable[EpisodeMetrics],
    n_expected: int | None = None,
    include_fallen: bool = True,
    missing_as_failures: bool = True,
) -> dict[str, Any]:
    """Benchmark summary: error statistics in cm / deg / rad, success rates with Wilson 95 % CIs, fail rates.

    The headline errors (final window when there is one) are taken over every target (over the fail-free ones
    only with ``include_fallen=False``); ``fail_free`` repeats them over the targets without a failure, and
    ``hold`` / ``hold_fail_free`` give the hold window's. ``n_expected`` is how many targets the protocol asked
    for, so missed targets stay visible (``n_missing``); with ``missing_as_failures`` they count as failed
    S7.5 / S5 attempts (and as failed C3 attempts when any episode is closed loop).
    """
    eps = list(episodes)
    if n_expected is not None and n_expected < len(eps):
        raise InvalidInputError(f"n_expected ({n_expected}) is smaller than the number of episodes ({len(eps)})")
    fail_free = [e for e in eps if not e.fell]
    judged = eps if include_fallen else fail_free
    headline = _error_block(judged, final=True)
    closed = [e for e in eps if e.has_final]
    n_missing = (n_expected - len(eps)) if n_expected is not None else 0
    miss = n_missing if missing_as_failures else 0
    return {
        "n": len(eps),
        "n_expected": n_expected if n_expected is not None else len(eps),
        "n_missing": n_missing,
        "n_fell": int(len(eps) - len(fail_free)),
        "fall_rate": _rate([e.fell for e in eps]),
        "hold_fall_rate": _rate([e.hold_failed for e in eps]),
        "errors_include_fallen": include_fallen,
        "translation_cm": headline["translation_cm"],
        "rotation_deg": headline["rotation_deg"],
        "joint_rad": headline["joint_rad"],
        "fail_free": _error_block(fail_free, final=True),
        "hold": _error_block(eps, final=False),
        "hold_fail_free": _error_block([e for e in eps if not e.hold_failed], final=False),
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
