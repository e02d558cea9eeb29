"""The digital twin: its hidden deviations really change what analytical FK gets wrong, per named robot."""

import dataclasses

import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.geometry import inverse, pose_error
from hero.kinematics.fk import Kinematics
from hero.robot.g1 import BODY_MOTORS, Hand
from hero.sim import Plant, PlantConfig
from hero.sim.twin import TWIN_ROBOTS, DigitalTwin, TwinProfile, resolve_seed


@pytest.fixture(scope="module")
def kin():
    return Kinematics()


def _fk_gap(plant: Plant, kin: Kinematics, hand: Hand) -> tuple[float, float]:
    """Analytical FK of the encoders against the simulator's true palm, both in the pelvis frame."""
    T_true = inverse(plant.privileged.pelvis_pose()) @ plant.privileged.palm_pose(hand)
    return pose_error(kin.T_pelvis_palm(hand, plant.read().q), T_true)


def test_nominal_profile_is_the_nominal_robot(kin):
    assert DigitalTwin("nominal").profile == TwinProfile.nominal()
    plant = Plant(PlantConfig(twin=DigitalTwin("twin-a", TwinProfile.nominal())))
    np.testing.assert_allclose(plant.read().q, plant.privileged.data.qpos[plant.privileged.robot.body.qpos], atol=1e-12)
    te, re = _fk_gap(plant, kin, Hand.RIGHT)
    assert te < 1e-9 and re < 1e-9


def test_default_twin_moves_the_palm_away_from_analytical_fk(kin):
    plant = Plant(PlantConfig(twin=DigitalTwin("twin-a")))
    q_enc = plant.read().q
    q_link = plant.privileged.data.qpos[plant.privileged.robot.body.qpos]
    assert np.abs(q_enc - q_link).max() > np.deg2rad(0.5)  # encoders differ from the links
    for hand in Hand:
        te, re = _fk_gap(plant, kin, hand)
        assert 0.003 < te < 0.05 and np.deg2rad(1.0) < re < np.deg2rad(15.0)


def test_elastic_deflection_follows_the_load():
    twin = DigitalTwin(
        "twin-a",
        dataclasses.replace(
            TwinProfile.nominal(), stiffness_ratio={"leg": 10.0, "waist": 10.0, "arm": 10.0, "wrist": 10.0}
        ),
    )
    q = np.zeros(29)
    tau = np.full(29, 2.0)
    deflection = twin.encoder_reading(q, tau) - q
    kp = np.array([m.kp for m in BODY_MOTORS])
    np.testing.assert_allclose(deflection, 2.0 / (10.0 * kp))
    # the motor's PD acts on the encoder: its link-side setpoint moves by −offset − τ/k
    np.testing.assert_allclose(twin.motor_setpoint(q, tau), -deflection)


def test_named_robots_differ_and_repeat():
    a1, a2, b = DigitalTwin("twin-a"), DigitalTwin("twin-a"), DigitalTwin("twin-b")
    np.testing.assert_array_equal(a1.hidden().encoder_offset, a2.hidden().encoder_offset)
    assert not np.allclose(a1.hidden().encoder_offset, b.hidden().encoder_offset)
    assert resolve_seed("twin:7") == 7 and set(TWIN_ROBOTS) >= {"twin-a", "twin-b", "twin-c"}


def test_bad_profiles_and_names_are_refused():
    with pytest.raises(InvalidInputError, match="unknown twin robot"):
        DigitalTwin("robot-z")
    with pytest.raises(InvalidInputError, match="stiffness"):
        TwinProfile(stiffness_ratio={"leg": 0.5, "waist": 10.0, "arm": 10.0, "wrist": 10.0})
    with pytest.raises(InvalidInputError, match="groups"):
        TwinProfile(encoder_offset={"leg": 0.0})
