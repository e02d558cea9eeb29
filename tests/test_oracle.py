"""MOCAP-oracle estimators and the odometries' anchoring: they follow the twin's true links, and a reset
without a pose (the HERO loop's next goal) keeps the current estimate instead of jumping back to the start."""

import numpy as np
import pytest

from hero.estimation import LegOdometry
from hero.estimation.oracle import MocapEndEffector, MocapOdometry
from hero.geometry import inverse, pose_error
from hero.kinematics.fk import Kinematics
from hero.robot.g1 import Hand
from hero.robot.interface import JointCommand
from hero.sim import Plant, PlantConfig
from hero.sim.mocap import Mocap
from hero.sim.twin import DigitalTwin


@pytest.fixture(scope="module")
def twin_plant():
    return Plant(PlantConfig(twin=DigitalTwin("twin-a")))


def _sink(plant: Plant, seconds: float = 0.6) -> None:
    """Bend the knees and hips a little: the pelvis moves down and back."""
    q = plant.read().q.copy()
    for i in (3, 9):  # knees
        q[i] += 0.25
    for i in (0, 6, 4, 10):  # hip pitch, ankle pitch
        q[i] -= 0.12
    for _ in range(int(seconds / plant.control_dt)):
        plant.send(JointCommand(q_target=q))


def test_mocap_end_effector_measures_the_twins_true_palm(twin_plant):
    plant = twin_plant
    plant.reset()
    obs = plant.read()
    est = MocapEndEffector(Mocap(plant))
    kin = Kinematics()
    for h in Hand:
        T_true = inverse(plant.privileged.pelvis_pose()) @ plant.privileged.palm_pose(h)
        te, re = pose_error(est.T_pelvis_palm(h, obs), T_true)
        assert te < 0.0015 and re < np.deg2rad(0.5)
        # analytical FK on the twin's encoders misses the true palm by millimetres (the gap the oracle closes)
        assert pose_error(kin.T_pelvis_palm(h, obs.q), T_true)[0] > 2 * te


def test_mocap_odometry_follows_the_pelvis_and_keeps_its_estimate_across_resets(twin_plant):
    plant = twin_plant
    plant.reset()
    odo = MocapOdometry(Mocap(plant), Kinematics(), plant.privileged.pelvis_pose())
    odo.reset(plant.read())
    _sink(plant)
    obs = plant.read()
    moved = odo.T_heading_pelvis(obs)
    assert pose_error(moved, plant.privileged.pelvis_pose())[0] < 0.0015
    assert np.linalg.norm(moved[:3, 3] - odo._T_heading_pelvis0[:3, 3]) > 0.01  # it did move
    odo.reset(obs)  # a new goal: the estimate must not jump back to the start pose
    assert pose_error(odo.T_heading_pelvis(obs), moved)[0] < 0.0015


def test_leg_odometry_reset_keeps_the_current_estimate():
    plant = Plant()
    kin = Kinematics()
    odo = LegOdometry(kin, plant.privileged.pelvis_pose())
    odo.reset(plant.read())
    _sink(plant)
    obs = plant.read()
    moved = odo.T_heading_pelvis(obs)
    # a PD-only sink, with no balance controller, rocks the feet by degrees: the soles are no longer where leg
    # odometry holds them, so only centimetre accuracy can be asked of it here
    T0 = odo._anchor.T_heading_pelvis0
    assert pose_error(moved, plant.privileged.pelvis_pose())[0] < 0.015
    assert np.linalg.norm(moved[:3, 3] - plant.privileged.pelvis_pose()[:3, 3]) < np.linalg.norm(
        moved[:3, 3] - T0[:3, 3]
    )
    odo.reset(obs)  # re-anchored with the soles levelled onto the floor: the estimate moves by micrometres at most
    np.testing.assert_allclose(odo.T_heading_pelvis(obs), moved, atol=1e-5)
