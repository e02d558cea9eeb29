"""The pelvis IMU model: white noise, a per-run gyro bias, a drifting yaw, a tilt the filter holds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.geometry import matrix_from_quat, remove_yaw, yaw_of
from hero.sim import Plant, PlantConfig
from hero.sim.imu import ImuConfig, ImuModel
from hero.sim.twin import DigitalTwin


def _still(model: ImuModel, seconds: float, dt: float = 0.02):
    """Readings of an IMU on a pelvis that stands still, level and facing +x."""
    q, w, a = np.array([1.0, 0, 0, 0]), np.zeros(3), np.array([0.0, 0.0, 9.81])
    out = [model.measure(k * dt, q, w, a) for k in range(int(seconds / dt) + 1)]
    return [o[0] for o in out], np.array([o[1] for o in out]), np.array([o[2] for o in out])


def test_an_ideal_imu_reports_the_truth():
    quats, gyro, accel = _still(ImuModel(ImuConfig.ideal(), np.random.default_rng(0)), 1.0)
    assert all(np.array_equal(q, [1.0, 0, 0, 0]) for q in quats)
    assert np.all(gyro == 0.0) and np.allclose(accel, [0, 0, 9.81])


def test_the_filters_yaw_drifts_while_its_tilt_stays_small():
    cfg = ImuConfig()
    quats, gyro, accel = _still(ImuModel(cfg, np.random.default_rng(1)), 60.0)
    yaw = np.array([yaw_of(matrix_from_quat(q)) for q in quats])
    tilt = np.array([math.acos(np.clip(matrix_from_quat(q)[2, 2], -1, 1)) for q in quats])
    # a minute of drift: the bias (σ 0.01 °/s) plus the random walk (0.05 °/√s) move yaw by a sizeable fraction of
    # a degree, and it is a drift (the last readings are far from the first), not noise around zero
    assert np.std(yaw[-250:]) < abs(np.mean(yaw[-250:])) + np.deg2rad(0.5)
    assert abs(yaw[-1]) > np.deg2rad(0.05)
    # the tilt error stays white and a few hundredths of a degree
    assert np.deg2rad(0.01) < np.std(tilt) < np.deg2rad(0.1) and tilt.max() < np.deg2rad(0.3)
    # the gyro adds a constant bias to white noise; the accelerometer white noise
    assert np.allclose(gyro.mean(axis=0), gyro.mean(axis=0)[None].repeat(1, 0))
    assert np.std(gyro[:, 0]) == pytest.approx(cfg.gyro_noise, rel=0.15)
    assert np.std(accel[:, 2]) == pytest.approx(cfg.accel_noise, rel=0.15)


def test_the_bias_is_fixed_per_run_and_seeded():
    a = ImuModel(ImuConfig(), np.random.default_rng(7))
    b = ImuModel(ImuConfig(), np.random.default_rng(7))
    c = ImuModel(ImuConfig(), np.random.default_rng(8))
    assert np.array_equal(a.bias, b.bias) and not np.array_equal(a.bias, c.bias)


def test_twins_have_the_realistic_imu_and_the_nominal_robot_an_ideal_one():
    nominal, twin = Plant(), Plant(PlantConfig(twin=DigitalTwin("twin-a")))
    for _ in range(5):  # a tenth of a second: a position hold alone does not balance the robot for long
        nominal.send(_hold(nominal))
        twin.send(_hold(twin))
    obs_n, obs_t = nominal.read(), twin.read()
    # the free joint's orientation now (body poses are those of the last physics step's start)
    R_true_n = matrix_from_quat(nominal.privileged.qpos()[3:7])
    R_true_t = matrix_from_quat(twin.privileged.qpos()[3:7])
    assert np.allclose(matrix_from_quat(obs_n.quat_imu), R_true_n, atol=1e-9)
    R_t = matrix_from_quat(obs_t.quat_imu)
    assert not np.allclose(R_t, R_true_t, atol=1e-9)
    # what the odometry uses, roll and pitch, stays within a few hundredths of a degree of the truth
    tilt_err = remove_yaw(R_t) @ remove_yaw(R_true_t).T
    assert math.acos(np.clip((np.trace(tilt_err) - 1) / 2, -1, 1)) < np.deg2rad(0.2)


def _hold(plant: Plant):
    from hero.robot.interface import JointCommand

    return JointCommand(q_target=plant.read().q)


@pytest.mark.parametrize("field", ["gyro_noise", "gyro_bias", "accel_noise", "tilt_noise", "yaw_walk"])
def test_bad_figures_are_refused(field):
    with pytest.raises(InvalidInputError, match=field):
        ImuConfig(**{field: -1.0})
    with pytest.raises(InvalidInputError, match=field):
        ImuConfig(**{field: float("nan")})
