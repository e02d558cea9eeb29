"""Kinematic calibration (paper Table 6, "Kinematic Calibration"): fit the model's geometric parameters —
joint offsets, link (body) offsets, the end site's offset — to MOCAP poses by nonlinear least squares.

- arm: pelvis → waist → arm → palm; residual of FK_θ(x) against the MOCAP palm-in-pelvis pose.
- leg: pelvis → leg → sole; residual of the calibrated odometry O_θ(y_t, y_0) against MOCAP pelvis motion.

A small ridge term keeps parameters that the data cannot see (e.g. offsets along a joint's own axis) at
zero. Geometry only: elasticity and mass errors of the twin are beyond this model by construction, which is
the paper's explanation of why the residual network can beat it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError
from hero.estimation.chain import CalibratedChain, ChainParameters, arm_chain, arm_state, leg_chain, leg_state
from hero.geometry import compose, inverse
from hero.robot.g1 import Hand, Side
from hero.robot.interface import Proprioception

ROTATION_WEIGHT = 0.1  # m per rad in the residual: 1 cm of translation weighs like 5.7° of rotation
RIDGE = 1e-3  # weight of the parameter prior (residual units per parameter unit)


def _rotation_residual(R_est: NDArray, R_true: NDArray) -> NDArray:
    """(N, 3) vee of the skew part of R_trueᵀ·R_est: sin(angle)·axis, accurate for the small errors here."""
    D = np.swapaxes(R_true, -1, -2) @ R_est
    return 0.5 * np.stack([D[:, 2, 1] - D[:, 1, 2], D[:, 0, 2] - D[:, 2, 0], D[:, 1, 0] - D[:, 0, 1]], -1)


def pose_residuals(T_est: NDArray, T_true: NDArray, rotation_weight: float = ROTATION_WEIGHT) -> NDArray:
    """Stacked (N·6,) translation (m) and weighted rotation residuals."""
    dt = T_est[:, :3, 3] - T_true[:, :3, 3]
    dr = rotation_weight * _rotation_residual(T_est[:, :3, :3], T_true[:, :3, :3])
    return np.concatenate([dt, dr], 1).ravel()


@dataclass
class CalibrationResult:
    chain: CalibratedChain
    params: ChainParameters
    cost_before: float
    cost_after: float
    iterations: int

    def to_json(self) -> dict:
        p = self.params
        return {
            "joints": list(self.chain.joints),
            "joint_offset_rad": p.joint_offset.tolist(),
            "body_offset_m": p.body_offset.tolist(),
            "site_offset_m": p.site_offset.tolist(),
            "cost_before": self.cost_before,
            "cost_after": self.cost_after,
            "iterations": self.iterations,
        }


def _solve(chain: CalibratedChain, residual, max_iterations: int) -> CalibrationResult:
    from scipy.optimize import least_squares

    x0 = np.zeros(chain.n_params)
    # parameter scales: 1° for joint offsets, 1 cm for body and site offsets
    scale = np.concatenate([np.full(chain.n, np.deg2rad(1.0)), np.full(3 * chain.n + 3, 0.01)])

    def fun(x: NDArray) -> NDArray:
        return np.concatenate([residual(chain.unpack(x)), RIDGE * x / scale])

    r0 = fun(x0)
    sol = least_squares(fun, x0, x_scale=scale, method="trf", max_nfev=max_iterations, diff_step=1e-6)
    return CalibrationResult(chain, chain.unpack(sol.x), float(0.5 * r0 @ r0), float(sol.cost), int(sol.nfev))


def calibrate_arm(x: NDArray, T_true: NDArray, hand: Hand, max_iterations: int = 50) -> CalibrationResult:
    """Fit the arm chain of ``hand`` to MOCAP poses: x (N, 10) waist + arm encoders, T_true (N, 4, 4)."""
    x, T_true = np.asarray(x, float), np.asarray(T_true, float)
    if x.ndim != 2 or x.shape[1] != 10 or T_true.shape != (len(x), 4, 4) or len(x) < 20:
        raise InvalidInputError(
            f"arm calibration needs ≥ 20 samples of x (N, 10) and poses (N, 4, 4), got {x.shape} and {T_true.shape}"
        )
    chain = arm_chain(hand)
    return _solve(chain, lambda p: pose_residuals(chain.forward(x, p), T_true), max_iterations)


def calibrate_leg(
    y_t: NDArray, y_0: NDArray, O_true: NDArray, leg: Side, max_iterations: int = 50
) -> CalibrationResult:
    """Fit the leg chain to MOCAP pelvis motion over pairs: y_t, y_0 (N, 6), O_true = T_pelvis0_pelvist."""
    y_t, y_0, O_true = (np.asarray(a, float) for a in (y_t, y_0, O_true))
    if (
        y_t.shape != y_0.shape
        or y_t.ndim != 2
        or y_t.shape[1] != 6
        or O_true.shape != (len(y_t), 4, 4)
        or len(y_t) < 20
    ):
        raise InvalidInputError("leg calibration needs ≥ 20 pairs of y_t, y_0 (N, 6) and O_true (N, 4, 4)")
    chain = leg_chain(leg)

    def residual(p: ChainParameters) -> NDArray:
        return pose_residuals(chain.forward(y_0, p) @ inverse(chain.forward(y_t, p)), O_true)

    return _solve(chain, residual, max_iterations)


def save_calibration(result: CalibrationResult, path: str | os.PathLike) -> None:
    Path(path).write_text(json.dumps(result.to_json(), indent=2))


class CalibratedEndEffector:
    """FK of the calibrated arm chains (``EndEffectorEstimator``)."""

    name = "calibrated"

    def __init__(self, params: dict[Hand, ChainParameters]):
        self.params = dict(params)
        self._chains = {h: arm_chain(h) for h in params}

    def T_pelvis_palm(self, hand: Hand, obs: Proprioception) -> NDArray:
        if hand not in self.params:
            raise InvalidInputError(f"no calibration for the {hand.value} hand")
        return self._chains[hand].forward(arm_state(obs.q, hand)[None], self.params[hand])[0]


class CalibratedLegOdometry:
    """Leg odometry with the calibrated leg chain, sole assumed fixed (``BaseOdometry``)."""

    name = "calibrated"

    def __init__(self, params: ChainParameters, leg: Side = Side.LEFT, T_heading_pelvis0: NDArray | None = None):
        self.params, self.leg = params, leg
        self._chain = leg_chain(leg)
        self._T0 = np.eye(4) if T_heading_pelvis0 is None else np.asarray(T_heading_pelvis0, float)
        self._S0: NDArray | None = None

    def reset(self, obs: Proprioception, T_heading_pelvis0: NDArray | None = None) -> None:
        if T_heading_pelvis0 is not None:
            self._T0 = np.asarray(T_heading_pelvis0, float)
        self._S0 = self._chain.forward(leg_state(obs.q, self.leg)[None], self.params)[0]

    def T_heading_pelvis(self, obs: Proprioception) -> NDArray:
        if self._S0 is None:
            raise RuntimeError("CalibratedLegOdometry.reset() must be called before use")
        S = self._chain.forward(leg_state(obs.q, self.leg)[None], self.params)[0]
        return compose(self._T0, self._S0 @ inverse(S))
