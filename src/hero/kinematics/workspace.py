"""Reachable-workspace analysis on the paper's grid (appendix "Whole-Body Reaching Workspace Analysis").

Frame: the robot base frame = the pelvis (base link) frame, the pelvis fixed upright as in the authors'
fixed-base IK scene (the authors' assets/robots/g1_modified/scene_g1_29dof_freebase_fixed_dex3.xml); x forward, y left, z up. A grid
point is reachable by one palm if the batched IK (:mod:`hero.kinematics.batched_ik`) brings the palm
within the position tolerance inside the iteration budget from one of its starts, with joint limits as
constraints and a collision-free solution. Volume = reachable count × resolution³ (the paper's voxel
count). Settings: arms-only (the 14 arm joints; the waist held at 0) and arms + waist (17), one arm and
both arms (the union of the two palms' sets).

Before any IK a conservative geometric bound rejects points no configuration can reach: the palm is at
most R (the sum of the link offsets from the shoulder-pitch origin to the palm, triangle inequality) from
the shoulder, and the shoulder lies within ε of a sampled shoulder position (waist angles on a grid of
step δ; ε = δ/2 · Σ lever arms). A point farther than R + ε + tolerance from every sample is unreachable.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError
from hero.kinematics.batched_ik import BatchedIK, BatchedIkConfig, _robot, _spheres
from hero.robot import g1
from hero.robot.g1 import Hand


@dataclass(frozen=True)
class WorkspaceGrid:
    """The candidate region and its resolution (paper appendix, workspace estimation), pelvis frame, m."""

    x_range: tuple[float, float] = (0.0, 1.0)  # paper: x ∈ [0, 1.0] m
    y_range: tuple[float, float] = (-1.0, 1.0)  # paper: y ∈ [−1.0, 1.0] m
    z_range: tuple[float, float] = (-0.5, 1.0)  # paper: z ∈ [−0.5, 1.0] m
    resolution: float = 0.02  # paper: 0.02 m

    def __post_init__(self) -> None:
        if not (np.isfinite(self.resolution) and 0.005 <= self.resolution <= 0.5):
            raise InvalidInputError(f"resolution must lie in [0.005, 0.5] m, got {self.resolution}")
        for name in ("x_range", "y_range", "z_range"):
            lo, hi = getattr(self, name)
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi and abs(lo) <= 3 and abs(hi) <= 3):
                raise InvalidInputError(f"{name} must satisfy -3 ≤ low < high ≤ 3 m, got {(lo, hi)}")

    def axis(self, k: int) -> NDArray[np.float64]:
        lo, hi = (self.x_range, self.y_range, self.z_range)[k]
        n = int(np.floor((hi - lo) / self.resolution + 1e-9)) + 1
        return lo + self.resolution * np.arange(n)

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(len(self.axis(k)) for k in range(3))  # type: ignore[return-value]

    def points(self) -> NDArray[np.float64]:
        """(nx·ny·nz, 3) grid points, C order (x slowest)."""
        X = np.meshgrid(self.axis(0), self.axis(1), self.axis(2), indexing="ij")
        return np.stack([x.ravel() for x in X], axis=1)

    @property
    def voxel_volume(self) -> float:
        return self.resolution**3


@dataclass(frozen=True)
class WorkspaceConfig:
    """Grid, solver settings and seeding of one workspace analysis."""

    grid: WorkspaceGrid = field(default_factory=WorkspaceGrid)
    ik: BatchedIkConfig = field(default_factory=BatchedIkConfig)
    seed_samples: int = 30_000  # random configurations per solver for nearest-neighbour starts
    bound_step: float = 0.05  # rad, waist-angle sampling of the geometric bound
    block: int = 16_384  # candidates per progress step
    waist_yaw_limit: float | None = None  # rad: narrow the waist yaw to ±this (the model allows ±2.618)
    workers: int = 2  # processes (one per core here); the settings are independent
    seed: int = 0
    model_file: str | None = None

    def __post_init__(self) -> None:
        if int(self.seed_samples) != self.seed_samples or not 1 <= self.seed_samples <= 2_000_000:
            raise InvalidInputError(f"seed_samples must be an integer in [1, 2000000], got {self.seed_samples}")
        if not (np.isfinite(self.bound_step) and 0.005 <= self.bound_step <= 0.5):
            raise InvalidInputError(f"bound_step must lie in [0.005, 0.5] rad, got {self.bound_step}")
        if self.waist_yaw_limit is not None and not (
            np.isfinite(self.waist_yaw_limit) and 0 < self.waist_yaw_limit <= np.pi
        ):
            raise InvalidInputError(f"waist_yaw_limit must lie in (0, π] rad, got {self.waist_yaw_limit}")
        if int(self.workers) != self.workers or not 1 <= self.workers <= 64:
            raise InvalidInputError(f"workers must be an integer in [1, 64], got {self.workers}")
        if int(self.block) != self.block or self.block < 256:
            raise InvalidInputError(f"block must be an integer ≥ 256, got {self.block}")


@dataclass(frozen=True)
class OuterBound:
    """Shoulder positions ``anchors`` (M, 3): every reachable shoulder position lies within ``slack`` of
    ``Rz(ψ)·anchor`` for some anchor and some ψ in ``yaw_range`` (``None``: no yaw, the anchors as they
    are); the palm is at most ``radius`` from the shoulder. Yaw is minimised in closed form. ``coarse``
    (a sparser bound of the same chain) settles most points first."""

    anchors: NDArray[np.float64]
    radius: float
    slack: float
    yaw_range: tuple[float, float] | None = None
    coarse: OuterBound | None = None

    def _min_d2(self, pts: NDArray[np.float64]) -> NDArray[np.float64]:
        """Squared distance from each point to the nearest (yawed) anchor."""
        A = self.anchors
        out = np.empty(len(pts))
        if self.yaw_range is None:
            for a in range(0, len(pts), 4096):
                out[a : a + 4096] = ((pts[a : a + 4096, None] - A[None]) ** 2).sum(axis=2).min(axis=1)
            return out
        lo, hi = self.yaw_range
        rho_a, alpha_a, z_a = np.hypot(A[:, 0], A[:, 1]), np.arctan2(A[:, 1], A[:, 0]), A[:, 2]
        rho, alpha = np.hypot(pts[:, 0], pts[:, 1]), np.arctan2(pts[:, 1], pts[:, 0])
        full_turn = hi - lo >= 2 * np.pi - 1e-12
        for a in range(0, len(pts), 4096):
            sl = slice(a, a + 4096)
            r, z = rho[sl, None], pts[sl, 2:3]
            d2 = (r - rho_a[None]) ** 2 + (z - z_a[None]) ** 2  # the yaw that aligns p and the anchor
            if not full_turn:
                want = np.mod(alpha[sl, None] - alpha_a[None] + np.pi, 2 * np.pi) - np.pi
                off = (want < lo) | (want > hi)
                if np.any(off):  # the nearest yaw limit instead
                    c = np.maximum(np.cos(want - lo), np.cos(want - hi))
                    d2 = np.where(off, r**2 + rho_a[None] ** 2 - 2 * r * rho_a[None] * c + (z - z_a[None]) ** 2, d2)
            out[sl] = d2.min(axis=1)
        return out

    def _limit(self, tolerance: float) -> float:
        return self.radius + self.slack + tolerance + 1e-9

    def may_reach(self, points: NDArray[np.float64], tolerance: float) -> NDArray[np.bool_]:
        """False only for points no configuration brings the palm within ``tolerance`` of."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.zeros(len(pts), dtype=bool)
        A = self.anchors
        if self.yaw_range is not None:  # any yaw: the distance from (ρ, z) to the anchors' (ρ, z) box
            rho, rho_a = np.hypot(pts[:, 0], pts[:, 1]), np.hypot(A[:, 0], A[:, 1])
            gap_r = np.maximum(0.0, np.maximum(rho - rho_a.max(), rho_a.min() - rho))
            gap_z = np.maximum(0.0, np.maximum(pts[:, 2] - A[:, 2].max(), A[:, 2].min() - pts[:, 2]))
            todo = np.flatnonzero(gap_r**2 + gap_z**2 <= self._limit(tolerance) ** 2)
        else:
            todo = np.arange(len(pts))
        if self.coarse is not None and todo.size:
            d2c = self.coarse._min_d2(pts[todo])
            sure_in = d2c <= (self.radius + tolerance) ** 2  # within reach of a real shoulder position
            out[todo[sure_in]] = True
            todo = todo[~sure_in & (d2c <= self.coarse._limit(tolerance) ** 2)]
        if todo.size:
            out[todo] = self._min_d2(pts[todo]) <= self._limit(tolerance) ** 2
        return out


def outer_bound(solver: BatchedIK, step: float = 0.05, coarse_factor: int = 4) -> OuterBound:
    """The conservative reach bound of a solver's chain (see the module docstring)."""
    if solver.num_virtual:
        raise InvalidInputError("the geometric bound is defined for chains without virtual joints")
    ch = solver.chain
    m = solver.robot.model
    shoulder = m.body(f"{solver.hand.value}_shoulder_pitch_link").id
    radius = ch.reach_radius(shoulder)
    n_waist = ch.n - len(g1.ARM_JOINTS[solver.hand])
    if n_waist == 0:
        q = solver.q_default[None]
        return OuterBound(ch.fk(q, bodies=True).body_p[shoulder].copy(), radius, 0.0)
    if ch.names[0] != "waist_yaw_joint" or not _yaw_through_origin(solver):
        raise InvalidInputError("the bound expects the waist yaw (about the pelvis z axis) as first joint")
    levers = [ch.reach_radius(int(m.jnt_bodyid[m.joint(n).id]), shoulder) for n in ch.names[:n_waist]]

    def build(st: float) -> OuterBound:
        axes = [np.zeros(1)]  # yaw handled in closed form
        for k in range(1, n_waist):
            lo, hi = ch.lower[k], ch.upper[k]
            axes.append(np.linspace(lo, hi, max(2, int(np.ceil((hi - lo) / st)) + 1)))
        half = [0.0] + [0.5 * (a[1] - a[0]) for a in axes[1:]]
        grid = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
        q = np.tile(solver.q_default, (len(grid), 1))
        q[:, :n_waist] = grid
        anchors = ch.fk(q, bodies=True).body_p[shoulder].copy()
        slack = float(sum(h * r for h, r in zip(half, levers)))
        return OuterBound(anchors, radius, slack, (float(ch.lower[0]), float(ch.upper[0])))

    fine = build(step)
    if coarse_factor <= 1:
        return fine
    return OuterBound(fine.anchors, radius, fine.slack, fine.yaw_range, coarse=build(step * coarse_factor))


def _yaw_through_origin(solver: BatchedIK) -> bool:
    """Whether the chain's first joint turns about the pelvis z axis through the pelvis origin."""
    q = np.tile(solver.q_default, (2, 1))
    q[1, 0] += 0.7
    f = solver.chain.fk(q, bodies=True)
    b = solver.chain.path_bodies[0]
    Rz = np.array([[np.cos(0.7), -np.sin(0.7), 0], [np.sin(0.7), np.cos(0.7), 0], [0, 0, 1]])
    return bool(
        np.allclose(Rz @ f.body_p[b][0], f.body_p[b][1], atol=1e-9)
        and np.allclose(Rz @ f.body_R[b][0], f.body_R[b][1], atol=1e-9)
    )


@dataclass(frozen=True)
class SettingResult:
    """One palm in one setting: the reachable mask over the grid and what it cost."""

    hand: Hand
    waist: bool
    reachable: NDArray[np.bool_]  # grid shape
    candidates: int  # points the bound kept
    seconds: float
    iterations: int
    by_start: tuple[int, ...]  # reachable points per start index


@dataclass(frozen=True)
class WorkspaceResult:
    """All settings of one analysis; volumes in m³."""

    config: WorkspaceConfig
    settings: dict[tuple[Hand, bool], SettingResult]
    seconds: float  # wall
    cpu_seconds: float = float("nan")  # user + system, this process and its workers

    def mask(self, waist: bool, hands: tuple[Hand, ...]) -> NDArray[np.bool_]:
        """Union of the palms' reachable masks in a setting."""
        out = np.zeros(self.config.grid.shape, dtype=bool)
        for h in hands:
            out |= self.settings[(h, waist)].reachable
        return out

    def volume(self, waist: bool, hands: tuple[Hand, ...]) -> float:
        return float(self.mask(waist, hands).sum()) * self.config.grid.voxel_volume

    def table(self) -> dict[str, dict[str, float]]:
        """{"arms_only"|"arms_waist": {"single_left", "single_right", "single", "both"}}; "single" = mean."""
        out = {}
        for key, waist in (("arms_only", False), ("arms_waist", True)):
            left, right = self.volume(waist, (Hand.LEFT,)), self.volume(waist, (Hand.RIGHT,))
            out[key] = {
                "single_left": left,
                "single_right": right,
                "single": 0.5 * (left + right),
                "both": self.volume(waist, (Hand.LEFT, Hand.RIGHT)),
            }
        return out


def solve_points(
    solver: BatchedIK,
    points: NDArray[np.float64],
    samples: int,
    rng: np.random.Generator,
    block: int = 16_384,
    progress: Callable[[int], None] | None = None,
    candidates: NDArray[np.bool_] | None = None,
    bound_step: float = 0.05,
):
    """Reachability of ``points`` (N, 3) for one solver: bound (unless ``candidates`` is given),
    nearest-sample starts, multistart IK. Returns (reachable (N,), candidates (N,), iterations, reachable
    count per start, best palm residual (N,) in m, inf where the bound rejected)."""
    cfg = solver.config
    cand = (
        outer_bound(solver, bound_step).may_reach(points, cfg.position_tolerance)
        if candidates is None
        else np.asarray(candidates, dtype=bool)
    ).copy()
    if solver.collision is not None and cand.any():  # targets deep inside the static body: no IK needed
        k = np.flatnonzero(cand)
        cand[k[solver.collision.surely_colliding(points[k], cfg.position_tolerance)]] = False
    reach = np.zeros(len(points), dtype=bool)
    residual = np.full(len(points), np.inf)
    idx = np.flatnonzero(cand)
    by_start = np.zeros(cfg.starts + cfg.collision_retry_starts + cfg.nullspace_starts, dtype=int)
    iters = 0
    if idx.size:
        lib = solver.seed_library(samples, rng)
        for a in range(0, idx.size, block):
            k = idx[a : a + block]
            r = solver.solve_multistart(
                points[k], lib.seeds(points[k], cfg.starts, cfg.collision_retry_starts), rng=rng
            )
            reach[k] = r.converged
            residual[k] = r.position_error
            iters += int(r.iterations.sum())
            by_start += np.bincount(r.start[r.converged], minlength=len(by_start))[: len(by_start)]
            if progress is not None:
                progress(len(k))
    return reach, cand, iters, by_start, residual


def analyse_workspace(
    config: WorkspaceConfig | None = None,
    hands: tuple[Hand, ...] = (Hand.LEFT, Hand.RIGHT),
    waist_modes: tuple[bool, ...] = (False, True),
    progress: Callable[[int, int], None] | None = None,
) -> WorkspaceResult:
    """Reachable masks of every (hand, waist) setting on the grid. ``progress(done, total)`` counts
    candidate points solved."""
    cfg = config or WorkspaceConfig()
    t0, cpu0 = time.perf_counter(), _cpu_seconds()
    pts = cfg.grid.points()
    robot, spheres = _robot(cfg.model_file), _spheres(cfg.model_file) if cfg.ik.self_collision else None
    yaw = None if cfg.waist_yaw_limit is None else {"waist_yaw_joint": (-cfg.waist_yaw_limit, cfg.waist_yaw_limit)}
    solvers = {
        (h, w): BatchedIK(h, waist=w, config=cfg.ik, robot=robot, spheres=spheres, narrower_limits=yaw if w else None)
        for w in waist_modes
        for h in hands
    }
    cands = {k: outer_bound(s, cfg.bound_step).may_reach(pts, cfg.ik.position_tolerance) for k, s in solvers.items()}
    total = int(sum(c.sum() for c in cands.values()))
    done = [0]

    def tick(n: int) -> None:
        done[0] += n
        if progress is not None:
            progress(done[0], total)

    keys = list(solvers)
    global _FORK_STATE
    _FORK_STATE = (solvers, pts, cands, cfg)
    try:
        if cfg.workers > 1 and len(keys) > 1 and "fork" in mp.get_all_start_methods():
            # the costliest settings (waist) first, so that two workers finish together
            order = sorted(range(len(keys)), key=lambda i: not keys[i][1])
            with ProcessPoolExecutor(max_workers=min(cfg.workers, len(keys)), mp_context=mp.get_context("fork")) as ex:
                futures = {ex.submit(_solve_setting, i, keys[i], None): i for i in order}
                results = {}
                for f in as_completed(futures):
                    results[futures[f]] = f.result()
                    tick(int(cands[keys[futures[f]]].sum()))
        else:
            results = {i: _solve_setting(i, key, tick) for i, key in enumerate(keys)}
    finally:
        _FORK_STATE = None
    out = {keys[i]: results[i] for i in range(len(keys))}
    return WorkspaceResult(cfg, out, time.perf_counter() - t0, _cpu_seconds() - cpu0)


def _cpu_seconds() -> float:
    """User + system CPU time of this process and its finished children."""
    import resource

    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


_FORK_STATE = None  # (solvers, points, candidates, config) for forked workers of analyse_workspace


def _solve_setting(i: int, key, tick) -> SettingResult:
    solvers, pts, cands, cfg = _FORK_STATE
    t = time.perf_counter()
    rng = np.random.default_rng([cfg.seed, i])
    reach, cand, iters, by_start, _ = solve_points(
        solvers[key], pts, cfg.seed_samples, rng, cfg.block, tick, candidates=cands[key]
    )
    return SettingResult(
        key[0],
        key[1],
        reach.reshape(cfg.grid.shape),
        int(cand.sum()),
        time.perf_counter() - t,
        iters,
        tuple(int(b) for b in by_start),
    )
