"""Kinematic calibration recovers known geometric errors from synthetic poses (arm and leg)."""

import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.estimation.calibration import CalibratedEndEffector, calibrate_arm, calibrate_leg
from hero.estimation.chain import ChainParameters, arm_chain, leg_chain
from hero.geometry import inverse
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.interface import Proprioception


def _true_params(n: int, rng) -> ChainParameters:
    return ChainParameters(rng.normal(0, np.deg2rad(1.0), n), rng.normal(0, 0.002, (n, 3)), rng.normal(0, 0.003, 3))


def test_arm_calibration_removes_a_geometric_error():
    rng = np.random.default_rng(1)
    chain = arm_chain(Hand.RIGHT)
    p_true = _true_params(chain.n, rng)
    x = rng.uniform(-0.8, 0.8, (400, 10))
    T_true = chain.forward(x, p_true)
    res = calibrate_arm(x, T_true, Hand.RIGHT, max_iterations=30)
    x_val = rng.uniform(-0.8, 0.8, (200, 10))
    err_before = np.linalg.norm(chain.forward(x_val)[:, :3, 3] - chain.forward(x_val, p_true)[:, :3, 3], axis=1)
    err_after = np.linalg.norm(
        chain.forward(x_val, res.params)[:, :3, 3] - chain.forward(x_val, p_true)[:, :3, 3], axis=1
    )
    assert err_before.mean() > 0.005
    assert err_after.mean() < 0.0005 and res.cost_after < 0.01 * res.cost_before
    q = g1.default_body_pose()
    obs = Proprioception(0.0, q, np.zeros(29), {}, np.array([1.0, 0, 0, 0]), np.zeros(3))
    T = CalibratedEndEffector({Hand.RIGHT: res.params}).T_pelvis_palm(Hand.RIGHT, obs)
    assert T.shape == (4, 4)


def test_leg_calibration_reduces_odometry_error():
    rng = np.random.default_rng(2)
    chain = leg_chain(Hand.LEFT)
    p_true = _true_params(chain.n, rng)
    q0 = g1.default_body_pose()[:6]
    y0 = q0 + rng.normal(0, 0.15, (300, 6))
    yt = q0 + rng.normal(0, 0.15, (300, 6))
    O_true = chain.forward(y0, p_true) @ inverse(chain.forward(yt, p_true))
    res = calibrate_leg(yt, y0, O_true, Hand.LEFT, max_iterations=30)
    O_fk = chain.forward(y0) @ inverse(chain.forward(yt))
    O_cal = chain.forward(y0, res.params) @ inverse(chain.forward(yt, res.params))
    before = np.linalg.norm(O_fk[:, :3, 3] - O_true[:, :3, 3], axis=1).mean()
    after = np.linalg.norm(O_cal[:, :3, 3] - O_true[:, :3, 3], axis=1).mean()
    assert after < 0.2 * before


def test_calibration_refuses_bad_shapes():
    with pytest.raises(InvalidInputError):
        calibrate_arm(np.zeros((5, 10)), np.zeros((5, 4, 4)), Hand.LEFT)
