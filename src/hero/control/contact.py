"""Contact wrench distribution: the two foot wrenches that best produce a desired net wrench on the robot.

A small QP (daqp) over each foot's wrench in its own flat sole frame, with unilateral normal force,
linearised friction pyramid, centre of pressure inside the foot box and a torsional-friction bound. The
desired net wrench is matched in weighted least squares, so a wrench the feet cannot produce saturates at the
support polygon instead of making the problem infeasible.
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np

from hero.errors import InvalidInputError
from hero.geometry import skew
from hero.robot import g1
from hero.robot.g1 import Side


@dataclass(frozen=True)
class ContactConfig:
    """Foot contact model. Foot size and friction from the benchmark box foot (the authors' sim2sim physics_profiles.py "sonic_box")."""

    friction: float = 0.7  # used μ: below the box's 1.0 (the authors' box foot) for a safety margin, pyramid inscribed
    half_length: float = g1.FOOT_BOX_HALF_SIZE[0]  # m, CoP range along the foot (x)
    half_width: float = g1.FOOT_BOX_HALF_SIZE[1]  # m, CoP range across the foot (y)
    cop_margin: float = 0.08  # fraction of the half-sizes kept free of the CoP (toe/heel/edge)
    torsion: float = 0.02  # m, |m_z| ≤ torsion·f_z
    min_normal_force: float = 5.0  # N per foot (keeps both feet loaded: no stepping)
    force_weight: float = 1.0  # weight of the net-force residual (per N)
    vertical_weight: float = 10.0  # weight of the vertical-force residual (carry the weight first)
    moment_weight: float = 3.0  # weight of the net-moment residual (per N·m)
    regularisation: float = 1e-4  # ‖w‖² weight: minimum-norm split, no internal squeezing

    def __post_init__(self) -> None:
        checks = [
            ("friction", 0.05, 2.0),
            ("half_length", 0.01, 0.5),
            ("half_width", 0.005, 0.5),
            ("cop_margin", 0.0, 0.9),
            ("torsion", 0.0, 0.2),
            ("min_normal_force", 0.0, 100.0),
            ("force_weight", 1e-6, 1e6),
            ("vertical_weight", 1e-6, 1e6),
            ("moment_weight", 1e-6, 1e6),
            ("regularisation", 1e-9, 1.0),
        ]
        for name, lo, hi in checks:
            v = getattr(self, name)
            if not (np.isfinite(v) and lo <= v <= hi):
                raise InvalidInputError(f"contact {name} must lie in [{lo}, {hi}], got {v}")


def _foot_constraints(cfg: ContactConfig) -> tuple[np.ndarray, np.ndarray]:
    """Rows C (·w_local ≤ 0 unless stated) for one foot's local wrench [f; m], plus the lower bound row."""
    mu = cfg.friction / np.sqrt(2.0)  # inscribed pyramid
    X = cfg.half_length * (1.0 - cfg.cop_margin)
    Y = cfg.half_width * (1.0 - cfg.cop_margin)
    rows = []
    for axis, bound in ((0, mu), (1, mu)):  # |f_x|, |f_y| ≤ μ f_z
        for sign in (1.0, -1.0):
            r = np.zeros(6)
            r[axis], r[2] = sign, -bound
            rows.append(r)
    # CoP: p_x = −m_y / f_z ∈ [−X, X] → |m_y| ≤ X f_z; p_y = m_x / f_z → |m_x| ≤ Y f_z; |m_z| ≤ γ f_z
    for axis, bound in ((4, X), (3, Y), (5, cfg.torsion)):
        for sign in (1.0, -1.0):
            r = np.zeros(6)
            r[axis], r[2] = sign, -bound
            rows.append(r)
    fz = np.zeros(6)
    fz[2] = 1.0
    return np.array(rows), fz


class ContactWrenchSolver:
    """Distributes a desired net wrench (about a point, heading-frame axes) over two flat feet."""

    def __init__(self, cfg: ContactConfig | None = None):
        self.cfg = cfg or ContactConfig()
        C, fz = _foot_constraints(self.cfg)
        n = C.shape[0]
        A = np.zeros((2 * n + 2, 12))
        A[:n, :6] = C
        A[n : 2 * n, 6:] = C
        A[2 * n, :6] = fz
        A[2 * n + 1, 6:] = fz
        self._A = A
        self._bu = np.concatenate([np.zeros(2 * n), [1e9, 1e9]])
        self._bl = np.concatenate([np.full(2 * n, -1e9), [self.cfg.min_normal_force] * 2])
        self._W = np.diag([self.cfg.force_weight] * 2 + [self.cfg.vertical_weight] + [self.cfg.moment_weight] * 3)
        self._sense = np.zeros(2 * n + 2, dtype=np.int32)
        self.last_exitflag = 1

    def solve(self, desired: np.ndarray, point: np.ndarray, soles: dict[Side, np.ndarray]) -> dict[Side, np.ndarray]:
        """Foot wrenches [f; m] (heading-frame axes, moment about each sole centre) whose sum about ``point``
        best matches ``desired`` = [F; M] within the contact constraints."""
        G = self._wrench_map(point, soles)
        GW = G.T @ self._W
        H = GW @ G
        H[np.diag_indices(12)] += self.cfg.regularisation
        f = -GW @ desired
        x, _, exitflag, _ = daqp.solve(H, f, self._A, self._bu.copy(), self._bl.copy(), self._sense.copy())
        self.last_exitflag = int(exitflag)
        x = np.asarray(x, dtype=float)
        if exitflag < 1 or not np.all(np.isfinite(x)):
            x = self._fallback(desired)
        out = {}
        for k, h in enumerate(Side):
            R = soles[h][:3, :3]
            out[h] = np.concatenate([R @ x[6 * k : 6 * k + 3], R @ x[6 * k + 3 : 6 * k + 6]])
        return out

    def _wrench_map(self, point: np.ndarray, soles: dict[Side, np.ndarray]) -> np.ndarray:
        """6×12 map from the two local foot wrenches to the net wrench about ``point``."""
        G = np.zeros((6, 12))
        for k, h in enumerate(Side):
            R = soles[h][:3, :3]
            c = 6 * k
            G[:3, c : c + 3] = R
            G[3:, c + 3 : c + 6] = R
            G[3:, c : c + 3] = skew(soles[h][:3, 3] - point) @ R
        return G

    def _fallback(self, desired: np.ndarray) -> np.ndarray:
        """Equal split of the vertical load (used only if the QP solver fails)."""
        x = np.zeros(12)
        x[2] = x[8] = max(float(desired[2]) / 2.0, self.cfg.min_normal_force)
        return x
