"""Batched IK: many palm targets at once for one arm, waist enabled (17 DoF) or locked (14), on CPU.

The workspace analysis (paper appendix "Whole-Body Reaching Workspace Analysis", Table 7) and the quick
"can this be reached?" checks of the reach and grasp commands solve IK for thousands of targets per call.
The solver is a Levenberg–Marquardt iteration vectorised over targets (NumPy, one BLAS thread):

- joint limits are hard box constraints handled by an active set, not by clipping alone: a joint at a
  bound whose descent direction points outward is removed from the step, so the other joints take the
  full Gauss–Newton step instead of stalling against the clipped one; the step is then projected on the box;
- a trial step is kept only if it lowers the error (else the damping grows), so the error never increases;
- a start stops when it converges, stalls (no relative progress over a few iterations) or uses up the
  fixed iteration budget; several starts per target, solutions checked for self-collision
  (:mod:`hero.kinematics.spheres`), a target is reached by the first converged collision-free start.

Position-only (3 residuals) and full-pose (6, rotation weighted) modes. "14 / 17 DoF" follows the paper:
the upper-body joints without / with the waist; the other arm's 7 joints cannot move this palm, so a solve
for one palm varies the waist (when enabled) and that arm's 7 joints, the other arm held in its idle pose.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from threadpoolctl import threadpool_limits

from hero.errors import InvalidInputError
from hero.kinematics.ik import IkConfig, mirrored_arm_pose
from hero.kinematics.serial_chain import SerialChain, VirtualJoint
from hero.kinematics.spheres import SelfCollision, SphereSet, fit_spheres
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.model import RobotModel


@dataclass(frozen=True)
class BatchedIkConfig:
    """Tolerances, iteration budget, starts and step control of :class:`BatchedIK`."""

    # The paper's "preset tolerance" on the EE position residual is not stated (appendix, Table 7);
    # 5 mm and 0.05 rad are cuRobo's IK defaults (position_threshold, rotation_threshold).
    position_tolerance: float = 0.005  # m
    rotation_tolerance: float = 0.05  # rad (full-pose mode)
    max_iterations: int = 40  # the "fixed iteration budget" of one start
    starts: int = 6  # starts per target
    rotation_weight: float = 0.3  # m of error per rad in full-pose mode
    damping: float = 1e-4  # initial Levenberg–Marquardt damping (m²)
    damping_range: tuple[float, float] = (1e-8, 1e2)
    max_step: float = 0.5  # rad (or m), largest joint change per iteration
    collision_retry_starts: int = 10  # more starts for targets reached only in self-collision
    nullspace_starts: int = 10  # then starts from their colliding solutions moved along the null space
    nullspace_step: float = 0.8  # rad, size of that move
    stall_iterations: int = 6  # a start stops after this many iterations ...
    stall_improvement: float = 0.01  # ... without lowering its error by this fraction
    self_collision: bool = True
    collision_clearance: float = 0.0  # m between spheres (the spheres already contain the links)
    chunk: int = 4096  # targets per vectorised block (cache-sized)

    def __post_init__(self) -> None:
        for name in (
            "position_tolerance",
            "rotation_tolerance",
            "rotation_weight",
            "damping",
            "max_step",
            "stall_improvement",
            "nullspace_step",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise InvalidInputError(f"BatchedIkConfig.{name} must be a finite number > 0, got {v}")
        if not self.position_tolerance <= 0.1:
            raise InvalidInputError(
                f"BatchedIkConfig.position_tolerance must lie in (0, 0.1] m, got {self.position_tolerance}"
            )
        for name, lo, hi in (
            ("max_iterations", 1, 10_000),
            ("starts", 1, 64),
            ("collision_retry_starts", 0, 64),
            ("nullspace_starts", 0, 64),
            ("stall_iterations", 1, 1000),
            ("chunk", 16, 1_000_000),
        ):
            v = getattr(self, name)
            if int(v) != v or not lo <= v <= hi:
                raise InvalidInputError(f"BatchedIkConfig.{name} must be an integer in [{lo}, {hi}], got {v}")
        a, b = self.damping_range
        if not (0 < a <= self.damping <= b):
            raise InvalidInputError(f"BatchedIkConfig.damping must lie in damping_range {self.damping_range}")
        if not 0.0 <= self.collision_clearance <= 0.1:
            raise InvalidInputError(
                f"BatchedIkConfig.collision_clearance must lie in [0, 0.1] m, got {self.collision_clearance}"
            )


@dataclass(frozen=True)
class BatchResult:
    """Per target: the final configuration, residuals, whether it converged (and is collision-free in
    :meth:`BatchedIK.solve_multistart`), the start that did, and the iterations spent."""

    q: NDArray[np.float64]  # (N, n)
    position_error: NDArray[np.float64]  # (N,) m
    rotation_error: NDArray[np.float64]  # (N,) rad (0 in position-only mode)
    converged: NDArray[np.bool_]  # (N,)
    iterations: NDArray[np.int_]  # (N,) summed over the starts tried
    start: NDArray[np.int_] = field(default_factory=lambda: np.zeros(0, int))  # (N,) -1 when none

    @property
    def n(self) -> int:
        return len(self.converged)


def _solve3(A: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Batched 3×3 symmetric solve A x = b by the adjugate (A is SPD: J Jᵀ + λI)."""
    a, bb, c = A[:, 0, 0], A[:, 0, 1], A[:, 0, 2]
    d, e, f = A[:, 1, 1], A[:, 1, 2], A[:, 2, 2]
    c00, c01, c02 = d * f - e * e, c * e - bb * f, bb * e - c * d
    c11, c12, c22 = a * f - c * c, bb * c - a * e, a * d - bb * bb
    det = a * c00 + bb * c01 + c * c02
    x0 = c00 * b[:, 0] + c01 * b[:, 1] + c02 * b[:, 2]
    x1 = c01 * b[:, 0] + c11 * b[:, 1] + c12 * b[:, 2]
    x2 = c02 * b[:, 0] + c12 * b[:, 1] + c22 * b[:, 2]
    return np.stack([x0, x1, x2], axis=1) / det[:, None]


def _rotation_error(R_target: NDArray[np.float64], R: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 3) rotation vectors of R_target · Rᵀ (world frame), exact for angles below π."""
    E = np.matmul(R_target, R.transpose(0, 2, 1))
    w = np.stack([E[:, 2, 1] - E[:, 1, 2], E[:, 0, 2] - E[:, 2, 0], E[:, 1, 0] - E[:, 0, 1]], axis=1)
    s = 0.5 * np.linalg.norm(w, axis=1)
    c = 0.5 * (E[:, 0, 0] + E[:, 1, 1] + E[:, 2, 2] - 1.0)
    ang = np.arctan2(s, c)
    scale = np.where(s > 1e-9, ang / np.maximum(2.0 * s, 1e-18), 0.5)
    return w * scale[:, None]


class BatchedIK:
    """Vectorised IK for one palm over a chosen set of joints (see the module docstring).

    ``waist`` enables the 3 waist joints (17-DoF setting) or holds them at ``q_body_fixed`` (14-DoF).
    ``virtual`` prepends base joints (the reach command's relaxation). The other arm is held at the IK's
    idle-arm pose, the legs at the default pose (they only matter for self-collision).
    """

    def __init__(
        self,
        hand: Hand,
        waist: bool = True,
        config: BatchedIkConfig | None = None,
        robot: RobotModel | None = None,
        virtual: Sequence[VirtualJoint] = (),
        spheres: SphereSet | None = None,
        model_file: str | None = None,
        narrower_limits: Mapping[str, tuple[float, float]] | None = None,
    ):
        """``narrower_limits`` intersects the model's range of named chain joints with the given one."""
        self.hand = Hand(hand)
        self.waist = bool(waist)
        self.config = config or BatchedIkConfig()
        self.robot = robot if robot is not None else _robot(model_file)
        variables = (list(g1.WAIST_JOINTS) if self.waist else []) + list(g1.ARM_JOINTS[self.hand])
        self.q_body_ref = reference_body_pose(self.hand)
        self.chain = SerialChain(self.robot, g1.PALM_SITE[self.hand], variables, self.q_body_ref, virtual)
        for name, (lo, hi) in (narrower_limits or {}).items():
            if name not in self.chain.names:
                raise InvalidInputError(f"narrower_limits: {name!r} is not a variable of this chain")
            i = self.chain.names.index(name)
            lo, hi = max(lo, self.chain.lower[i]), min(hi, self.chain.upper[i])
            if not lo <= hi:
                raise InvalidInputError(f"narrower_limits: empty range for {name!r}")
            self.chain.lower[i], self.chain.upper[i] = lo, hi
        idx = {n: i for i, n in enumerate(g1.BODY_JOINTS)}
        self.body_index = np.array([idx[n] for n in variables])  # chain variable (after virtual) -> BODY_JOINTS
        self.num_virtual = len(tuple(virtual))
        self.collision = None
        if self.config.self_collision:
            s = spheres if spheres is not None else _spheres(model_file)
            self.collision = SelfCollision(
                self.robot, self.chain, self.hand, self.q_body_ref, clearance=self.config.collision_clearance, spheres=s
            )
        q0 = np.clip(
            self.q_body_ref[self.body_index], self.chain.lower[self.num_virtual :], self.chain.upper[self.num_virtual :]
        )
        self.q_default = (
            np.concatenate([np.clip(0.0, [v.lower for v in virtual], [v.upper for v in virtual]), q0])
            if self.num_virtual
            else q0.copy()
        )

    @property
    def dof(self) -> int:
        return self.chain.n

    def q_body(self, q: ArrayLike) -> NDArray[np.float64]:
        """(N, 29) body configurations of chain solutions (virtual joints dropped)."""
        q = self.chain.check_q(q)
        out = np.tile(self.q_body_ref, (q.shape[0], 1))
        out[:, self.body_index] = q[:, self.num_virtual :]
        return out

    def in_collision(self, q: ArrayLike) -> NDArray[np.bool_]:
        """(N,) self-collision of chain configurations (all False when the check is off)."""
        q = self.chain.check_q(q)
        if self.collision is None:
            return np.zeros(q.shape[0], dtype=bool)
        with threadpool_limits(1):
            out = np.zeros(q.shape[0], dtype=bool)
            for a in range(0, q.shape[0], self.config.chunk):
                sl = slice(a, a + self.config.chunk)
                out[sl] = self.collision.in_collision(self.chain.fk(q[sl], bodies=True))
            return out

    # ------------------------------------------------------------------ one start per target
    def solve(
        self,
        p_target: ArrayLike,
        q0: ArrayLike,
        R_target: ArrayLike | None = None,
        position_tolerance: float | None = None,
    ) -> BatchResult:
        """One start per target: targets (N, 3) [and rotations (N, 3, 3)] in the pelvis frame from q0 (N, n);
        ``position_tolerance`` overrides the configured one for this call."""
        p_t, R_t = self._check_targets(p_target, R_target)
        q0 = self.chain.check_q(q0)
        if q0.shape[0] != p_t.shape[0]:
            raise InvalidInputError(f"q0 has {q0.shape[0]} rows for {p_t.shape[0]} targets")
        if np.any(q0 < self.chain.lower - 1e-9) or np.any(q0 > self.chain.upper + 1e-9):
            raise InvalidInputError("q0 lies outside the joint limits")
        N = p_t.shape[0]
        q = np.empty((N, self.dof))
        pe, re = np.empty(N), np.zeros(N)
        conv, its = np.empty(N, bool), np.empty(N, int)
        with threadpool_limits(1):
            for a in range(0, N, self.config.chunk):
                sl = slice(a, a + self.config.chunk)
                q[sl], pe[sl], re[sl], conv[sl], its[sl] = self._solve_block(
                    p_t[sl], None if R_t is None else R_t[sl], q0[sl], position_tolerance
                )
        return BatchResult(q, pe, re, conv, its, np.where(conv, 0, -1))

    def _check_targets(self, p_target, R_target):
        p_t = np.asarray(p_target, dtype=float)
        if p_t.ndim == 1:
            p_t = p_t[None]
        if p_t.ndim != 2 or p_t.shape[1] != 3 or not np.all(np.isfinite(p_t)):
            raise InvalidInputError(f"targets must be finite with shape (N, 3), got {p_t.shape}")
        R_t = None
        if R_target is not None:
            R_t = np.asarray(R_target, dtype=float)
            if R_t.ndim == 2:
                R_t = R_t[None]
            if R_t.shape != (p_t.shape[0], 3, 3) or not np.all(np.isfinite(R_t)):
                raise InvalidInputError(f"target rotations must have shape ({p_t.shape[0]}, 3, 3), got {R_t.shape}")
        return p_t, R_t

    def _errors(self, fk, p_t, R_t):
        e_p = p_t - fk.p
        if R_t is None:
            return e_p, np.linalg.norm(e_p, axis=1), np.zeros(len(e_p))
        e_r = _rotation_error(R_t, fk.R)
        e = np.concatenate([e_p, self.config.rotation_weight * e_r], axis=1)
        return e, np.linalg.norm(e_p, axis=1), np.linalg.norm(e_r, axis=1)

    def _solve_block(self, p_t, R_t, q0, position_tolerance=None):
        cfg, ch = self.config, self.chain
        tol_p = cfg.position_tolerance if position_tolerance is None else position_tolerance
        full = R_t is not None
        rows = slice(0, 6) if full else slice(0, 3)
        N = len(p_t)
        q_out, pe_out, re_out = q0.copy(), np.zeros(N), np.zeros(N)
        conv_out, it_out = np.zeros(N, bool), np.zeros(N, int)
        act = np.arange(N)
        q = q0.copy()
        fk = ch.fk(q, jacobian=True)
        e, pe, re = self._errors(fk, p_t, R_t)
        J = fk.jacobian[:, rows]
        if full:
            J = J.copy()
            J[:, 3:] *= cfg.rotation_weight
        cost = (e * e).sum(axis=1)
        lam = np.full(N, cfg.damping)
        best = cost.copy()
        since = np.zeros(N, int)
        lo_b, hi_b = ch.lower, ch.upper
        lam_lo, lam_hi = cfg.damping_range
        eye = np.eye(6 if full else 3)
        for it in range(cfg.max_iterations + 1):
            done = (pe <= tol_p) & (re <= cfg.rotation_tolerance)
            stop = done | (since >= cfg.stall_iterations) | (it == cfg.max_iterations)
            if np.any(stop):
                k = act[stop]
                q_out[k], pe_out[k], re_out[k], conv_out[k], it_out[k] = q[stop], pe[stop], re[stop], done[stop], it
                keep = ~stop
                act, q, e, pe, re, J, cost, lam, best, since = (
                    x[keep] for x in (act, q, e, pe, re, J, cost, lam, best, since)
                )
                if act.size == 0:
                    break
            # active set: a joint at a bound whose descent direction (Jᵀe) points outward does not move
            g = np.matmul(e[:, None, :], J)[:, 0]
            blocked = ((q <= lo_b + 1e-10) & (g < 0)) | ((q >= hi_b - 1e-10) & (g > 0))
            Jf = J * ~blocked[:, None, :]
            A = np.matmul(Jf, Jf.transpose(0, 2, 1)) + lam[:, None, None] * eye
            y = _solve3(A, e) if not full else np.linalg.solve(A, e[..., None])[..., 0]
            dq = np.matmul(y[:, None, :], Jf)[:, 0]
            big = np.abs(dq).max(axis=1)
            dq *= np.minimum(1.0, cfg.max_step / np.maximum(big, 1e-12))[:, None]
            q_try = np.clip(q + dq, lo_b, hi_b)
            fk_t = ch.fk(q_try, jacobian=True)
            p_ref = p_t[act]
            e_t, pe_t, re_t = self._errors(fk_t, p_ref, None if R_t is None else R_t[act])
            cost_t = (e_t * e_t).sum(axis=1)
            ok = cost_t < cost
            q[ok], e[ok], pe[ok], re[ok], cost[ok] = q_try[ok], e_t[ok], pe_t[ok], re_t[ok], cost_t[ok]
            J_t = fk_t.jacobian[ok][:, rows]
            if full:
                J_t[:, 3:] *= cfg.rotation_weight
            J[ok] = J_t
            lam = np.clip(np.where(ok, lam * 0.3, lam * 10.0), lam_lo, lam_hi)
            improved = cost < best * (1.0 - cfg.stall_improvement) ** 2
            best = np.where(improved, cost, best)
            since = np.where(improved, 0, since + 1)
        return q_out, pe_out, re_out, conv_out, it_out

    # ------------------------------------------------------------------ several starts per target
    def solve_multistart(
        self,
        p_target: ArrayLike,
        seeds: ArrayLike,
        R_target: ArrayLike | None = None,
        rng: np.random.Generator | None = None,
    ) -> BatchResult:
        """Targets (N, 3) from the starts ``seeds`` (K, N, n): a target is done at its first start that
        converges to a collision-free configuration; the best residual is kept otherwise. Starts beyond
        ``config.starts`` are tried only for targets whose converged solutions all collided; those still
        only reached in collision then get ``config.nullspace_starts`` starts from their colliding solution
        moved along the task's null space (the self-motion that swings an elbow out of the torso)."""
        p_t, R_t = self._check_targets(p_target, R_target)
        seeds = np.asarray(seeds, dtype=float)
        N = p_t.shape[0]
        if seeds.ndim != 3 or seeds.shape[1:] != (N, self.dof):
            raise InvalidInputError(f"seeds must have shape (K, {N}, {self.dof}), got {seeds.shape}")
        K = seeds.shape[0]
        q = seeds[0].copy()
        pe, re = np.full(N, np.inf), np.full(N, np.inf)
        ok, its, start = np.zeros(N, bool), np.zeros(N, int), np.full(N, -1)
        # Round 1: the first start of every target. Round 2: all other starts of the targets left, at once
        # (two vectorised rounds instead of K; a target takes its lowest-index successful start).
        todo = np.arange(N)
        collided = np.zeros(N, dtype=bool)  # converged somewhere, but only in self-collision
        q_coll = np.zeros((N, self.dof))
        S = min(K, self.config.starts)
        M = self.config.nullspace_starts if self.collision is not None else 0
        rng = rng if rng is not None else np.random.default_rng(0)
        for rnd, ks in enumerate(([0], list(range(1, S)), list(range(S, K)), list(range(K, K + M)))):
            if rnd >= 2:  # starts beyond config.starts: only for targets that failed by self-collision
                todo = todo[collided[todo]]
            if todo.size == 0 or not ks:
                continue
            tt = np.tile(todo, len(ks))
            kk = np.repeat(ks, todo.size)
            if rnd < 3:
                r = self.solve(p_t[tt], seeds[kk, tt], None if R_t is None else R_t[tt])
            else:  # self-motion away from the colliding solution, aiming 0.7 tol off the target (any side)
                q0 = self._self_motion(q_coll[tt], p_t[tt], R_t is not None, rng)
                tol = self.config.position_tolerance
                u = rng.normal(size=(len(tt), 3))
                # the first tries move the aim away from the body: radially out, forward, to the arm's side
                side = 1.0 if self.hand is Hand.LEFT else -1.0
                radial = p_t[tt] * [1.0, 1.0, 0.0]
                radial /= np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), 1e-9)
                j = kk - K
                for d, vec in enumerate((radial, np.array([1.0, 0.0, 0.0]), np.array([0.0, side, 0.0]))):
                    u[j == d] = np.broadcast_to(vec, u.shape)[j == d]
                nu = np.linalg.norm(u, axis=1, keepdims=True)
                u = np.where(nu > 1e-6, u / np.maximum(nu, 1e-12), [0.0, 0.0, 1.0])  # on the z axis: up
                shifted = p_t[tt] + 0.7 * tol * u
                r = self.solve(shifted, q0, None if R_t is None else R_t[tt], position_tolerance=0.25 * tol)
                pe_true = np.linalg.norm(self.chain.fk(r.q).p - p_t[tt], axis=1)
                r = BatchResult(
                    r.q,
                    pe_true,
                    r.rotation_error,
                    (pe_true <= tol) & (r.rotation_error <= self.config.rotation_tolerance),
                    r.iterations,
                )
            good = r.converged.copy()
            if np.any(good):
                good[good] = ~self.in_collision(r.q[good])
            hit = r.converged & ~good
            q_coll[tt[hit]] = r.q[hit]
            collided[tt[hit]] = True
            np.add.at(its, tt, r.iterations)
            score = r.position_error + (0 if R_t is None else 0.3 * r.rotation_error)
            # per target: the first good start, else the best residual
            order = np.lexsort((kk, np.where(good, -1.0, score), tt))  # by target, good first, then start
            first = order[np.r_[True, tt[order][1:] != tt[order][:-1]]]
            t = tt[first]
            prev = pe[t] + (0 if R_t is None else 0.3 * re[t])
            take = good[first] | (score[first] < prev)
            t_take, f_take = t[take], first[take]
            q[t_take], pe[t_take], re[t_take] = r.q[f_take], r.position_error[f_take], r.rotation_error[f_take]
            g = first[good[first]]
            ok[tt[g]] = True
            start[tt[g]] = kk[g]
            todo = todo[~ok[todo]]
        return BatchResult(q, pe, re, ok, its, start)

    def _self_motion(
        self, q: NDArray[np.float64], p_t: NDArray[np.float64], full: bool, rng: np.random.Generator
    ) -> NDArray[np.float64]:
        """Random steps of ``config.nullspace_step`` rad along the null space of the palm task at q."""
        J = self.chain.fk(q, jacobian=True).jacobian[:, : (6 if full else 3)]
        xi = rng.normal(size=q.shape)
        xi *= self.config.nullspace_step / np.maximum(np.linalg.norm(xi, axis=1, keepdims=True), 1e-12)
        A = np.matmul(J, J.transpose(0, 2, 1)) + 1e-9 * np.eye(J.shape[1])
        Jxi = np.matmul(J, xi[..., None])[..., 0]
        y = _solve3(A, Jxi) if not full else np.linalg.solve(A, Jxi[..., None])[..., 0]
        step = xi - np.matmul(y[:, None, :], J)[:, 0]
        return self.chain.clip(q + step)

    # ------------------------------------------------------------------ seeds
    def seed_library(self, samples: int, rng: np.random.Generator) -> SeedLibrary:
        """Random collision-free configurations and their palm positions, for nearest-neighbour starts."""
        if not 1 <= samples <= 5_000_000:
            raise InvalidInputError(f"seed samples must lie in [1, 5000000], got {samples}")
        q = self.chain.random_q(samples, rng)
        q = q[~self.in_collision(q)] if self.collision is not None else q
        if len(q) == 0:
            q = self.q_default[None].copy()
        with threadpool_limits(1):
            p = np.concatenate(
                [self.chain.fk(q[a : a + self.config.chunk]).p for a in range(0, len(q), self.config.chunk)]
            )
        return SeedLibrary(q, p, self.q_default.copy())


@dataclass(frozen=True)
class SeedLibrary:
    """Configurations ``q`` (M, n) with palm positions ``p`` (M, 3); starts for a target are the default
    pose and the configurations whose palms lie nearest the target."""

    q: NDArray[np.float64]
    p: NDArray[np.float64]
    q_default: NDArray[np.float64]

    def seeds(self, targets: ArrayLike, starts: int, retry: int = 0) -> NDArray[np.float64]:
        """(starts + retry, N, n): the starts−1 nearest samples' configurations, the default pose, then the
        next ``retry`` nearest (the collision retries of :meth:`BatchedIK.solve_multistart`)."""
        t = np.asarray(targets, dtype=float).reshape(-1, 3)
        if starts < 1 or retry < 0:
            raise InvalidInputError(f"need starts ≥ 1 and retry ≥ 0, got {starts}, {retry}")
        k = max(1, min(starts - 1 + retry, len(self.q)))
        _, nn = cKDTree(self.p).query(t, k=k)
        nn = np.asarray(nn).reshape(len(t), k)
        near = [self.q[nn[:, j]] for j in range(k)]
        default = np.broadcast_to(self.q_default, (len(t), self.q.shape[1]))
        out = near[: starts - 1] + [default] + near[starts - 1 :]
        while len(out) < starts + retry:  # fewer samples than starts: repeat the default
            out.append(default)
        return np.stack(out[: starts + retry])


def reference_body_pose(hand: Hand) -> NDArray[np.float64]:
    """The held configuration: default legs, waist and active arm; the other arm at the IK's idle pose."""
    q = g1.default_body_pose()
    idle = Hand(hand).other
    pose = IkConfig().idle_arm_pose
    if pose is not None:
        q[g1.ARM_SLICE[idle]] = mirrored_arm_pose(idle, pose)
    return q


@lru_cache(maxsize=4)
def _robot(model_file: str | None) -> RobotModel:
    return RobotModel.load(model_file)


@lru_cache(maxsize=4)
def _spheres(model_file: str | None) -> SphereSet:
    return fit_spheres(_robot(model_file).model)


# ---------------------------------------------------------------------------------------------- quick check
@dataclass(frozen=True)
class QuickReachConfig:
    """The quick "can this palm pose be reached at all?" test run before whole-body IK and planning.

    The problem is relaxed so that it can only be easier than the whole-body reach (:class:`ReachIK`): the
    pelvis becomes six free base joints boxed by the reach IK's own ranges (height, lean, roll, yaw) and by
    the legs' length (the pelvis stays within leg reach of both planted soles), the CoM and feet constraints
    are dropped, self-collision is not checked. A target is declared unreachable only when no start of the
    relaxed problem comes within the reach IK's tolerances plus these margins."""

    position_margin: float = 0.01  # m added to IkConfig.translation_tolerance
    rotation_margin: float = float(np.deg2rad(5.0))  # rad added to IkConfig.rotation_tolerance
    starts: int = 8
    max_iterations: int = 80
    seed: int = 0

    def __post_init__(self) -> None:
        if not (0 <= self.position_margin <= 0.5 and 0 <= self.rotation_margin <= np.pi):
            raise InvalidInputError("QuickReachConfig margins must lie in [0, 0.5] m and [0, π] rad")
        if not (1 <= self.starts <= 64 and 1 <= self.max_iterations <= 10_000):
            raise InvalidInputError("QuickReachConfig.starts must lie in [1, 64] and max_iterations in [1, 10000]")


@dataclass(frozen=True)
class Reachability:
    """The quick check's verdict with the relaxed problem's best residuals."""

    reachable: bool
    position_residual: float  # m
    rotation_residual: float  # rad (0 for a position-only query)
    seconds: float
    reason: str


def _base_joints(robot: RobotModel, ik: IkConfig) -> tuple[tuple[VirtualJoint, ...], NDArray[np.float64]]:
    """Virtual pelvis joints in the heading frame (x, y, z, yaw, pitch, roll) and the standing pelvis
    position. x, y: within sqrt(L² − h_min²) of both soles, L bounding the pelvis-to-sole distance."""
    import mujoco

    data = mujoco.MjData(robot.model)
    data.qpos[:] = robot.standing_qpos()
    mujoco.mj_kinematics(robot.model, data)
    soles = np.array([data.site_xpos[robot.sole_site[h]] for h in Hand])
    pelvis = data.xpos[robot.pelvis_body].copy()
    L = max(SerialChain(robot, g1.FOOT_SITE[h], g1.LEG_JOINTS[h]).reach_radius(robot.pelvis_body) for h in Hand)
    h_lo, h_hi = ik.base_height_range
    r = float(np.sqrt(max(L**2 - h_lo**2, 0.0)))
    x_lo, x_hi = soles[:, 0].max() - r, soles[:, 0].min() + r
    y_lo, y_hi = soles[:, 1].max() - r, soles[:, 1].min() + r
    p_lo, p_hi = ik.pelvis_pitch_range
    joints = (
        VirtualJoint("base_x", "slide", (1.0, 0.0, 0.0), x_lo, x_hi),
        VirtualJoint("base_y", "slide", (0.0, 1.0, 0.0), y_lo, y_hi),
        VirtualJoint("base_z", "slide", (0.0, 0.0, 1.0), h_lo, h_hi),
        VirtualJoint("base_yaw", "hinge", (0.0, 0.0, 1.0), -ik.pelvis_yaw_max, ik.pelvis_yaw_max),
        VirtualJoint("base_pitch", "hinge", (0.0, 1.0, 0.0), p_lo, p_hi),
        VirtualJoint("base_roll", "hinge", (1.0, 0.0, 0.0), -ik.pelvis_roll_max, ik.pelvis_roll_max),
    )
    return joints, pelvis


@lru_cache(maxsize=8)
def _quick_solver(hand: Hand, model_file: str | None, cfg: QuickReachConfig) -> tuple[BatchedIK, NDArray[np.float64]]:
    ik = IkConfig()
    robot = _robot(model_file)
    joints, pelvis = _base_joints(robot, ik)
    bcfg = BatchedIkConfig(
        position_tolerance=ik.translation_tolerance + cfg.position_margin,
        rotation_tolerance=ik.rotation_tolerance + cfg.rotation_margin,
        max_iterations=cfg.max_iterations,
        starts=cfg.starts,
        self_collision=False,
    )
    solver = BatchedIK(hand, waist=True, config=bcfg, robot=robot, virtual=joints)
    rng = np.random.default_rng(cfg.seed)
    q0 = solver.q_default.copy()
    q0[:3] = np.clip(pelvis, solver.chain.lower[:3], solver.chain.upper[:3])
    starts = np.vstack([q0, solver.chain.random_q(cfg.starts - 1, rng)])
    starts[1:, :3] = q0[:3]  # every start from the standing base; the joints differ
    return solver, starts


def quick_reachability(
    hand: Hand, target: ArrayLike, *, config: QuickReachConfig | None = None, model_file: str | None = None
) -> Reachability:
    """Whether a palm target in the heading frame can possibly be reached by the whole-body reach.

    ``target`` is a 4×4 pose (position and orientation) or a position (3,). Used by ``hero reach`` before
    building the plant and planning, and meant for the grasp task to screen grasp candidates. ``False`` is
    a strong answer (a relaxation of the real problem failed from several starts; see
    :class:`QuickReachConfig`); ``True`` only means the reach IK should be tried."""
    import time

    t0 = time.perf_counter()
    cfg = config or QuickReachConfig()
    T = np.asarray(target, dtype=float)
    if T.shape == (4, 4):
        p, R = T[:3, 3], T[:3, :3]
    elif T.shape == (3,):
        p, R = T, None
    else:
        raise InvalidInputError(f"target must be a 4×4 pose or a 3-vector, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise InvalidInputError("target must be finite")
    solver, starts = _quick_solver(Hand(hand), model_file, cfg)
    n = len(starts)
    r = solver.solve(np.tile(p, (n, 1)), starts, None if R is None else np.tile(R, (n, 1, 1)))
    score = r.position_error + (0.0 if R is None else 0.3 * r.rotation_error)
    k = int(np.argmin(np.where(r.converged, -1.0, score)))
    ok = bool(r.converged.any())
    pe, re = float(r.position_error[k]), float(r.rotation_error[k])
    reason = (
        "a relaxed whole-body solve reached it"
        if ok
        else f"no IK solution even with a free base (quick check): best residual {100 * pe:.1f} cm"
        + ("" if R is None else f" / {np.rad2deg(re):.1f}°")
        + f" from {n} starts"
    )
    return Reachability(ok, pe, re, time.perf_counter() - t0, reason)


def standing_T_heading_pelvis(model_file: str | None = None) -> NDArray[np.float64]:
    """T_heading_pelvis of the robot standing in the default pose (soles on z = 0, origin between them)."""
    robot = _robot(model_file)
    qpos = robot.standing_qpos()
    T = np.eye(4)
    T[:3, 3] = qpos[robot.free_qpos : robot.free_qpos + 3]
    return T
