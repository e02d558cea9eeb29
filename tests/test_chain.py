"""Batched serial-chain FK equals MuJoCo's FK of the nominal model; its parameters move the end site."""

import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.estimation.chain import arm_chain, arm_state, leg_chain, leg_state
from hero.kinematics.fk import Kinematics
from hero.robot import g1
from hero.robot.g1 import Hand


@pytest.fixture(scope="module")
def kin():
    return Kinematics()


def test_chains_match_mujoco_fk(kin):
    rng = np.random.default_rng(0)
    qs = g1.default_body_pose() + rng.normal(0, 0.3, (20, 29))
    for hand in Hand:
        T_arm = arm_chain(hand, kin.robot).forward(arm_state(qs, hand))
        T_leg = leg_chain(hand, kin.robot).forward(leg_state(qs, hand))
        for i, q in enumerate(qs):
            np.testing.assert_allclose(T_arm[i], kin.T_pelvis_palm(hand, q), atol=1e-12)
            np.testing.assert_allclose(T_leg[i], kin.T_pelvis_sole(hand, q), atol=1e-12)


def test_parameters_shift_the_site(kin):
    c = arm_chain(Hand.LEFT, kin.robot)
    x = np.zeros((1, 10))
    p = c.zero()
    p.site_offset[:] = [0.01, 0.0, 0.0]
    d = c.forward(x, p)[0, :3, 3] - c.forward(x)[0, :3, 3]
    assert np.isclose(np.linalg.norm(d), 0.01)
    with pytest.raises(InvalidInputError):
        c.forward(np.zeros((1, 9)))
    with pytest.raises(InvalidInputError):
        c.unpack(np.zeros(3))
