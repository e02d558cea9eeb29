"""The pelvis IMU as the G1 reports it: an orientation quaternion from its onboard filter, angular velocity and
acceleration, each with the errors of a MEMS IMU.

The onboard filter holds roll and pitch against gravity, so its tilt error stays small and white; its yaw has no
such reference and drifts with the gyro's bias plus a random walk (paper §3.1: "we don't use the IMU yaw as it
is inaccurate"). The gyro adds white noise to a constant per-run bias; the accelerometer adds white noise to the
specific force.

Figures (standard deviations per 50 Hz sample unless said otherwise):
- gyro white noise 0.05 °/s and bias 0.01 °/s per axis, yaw random walk 0.05 °/√s: the authors' benchmark
  odometry noise model (``sim2sim/bench/odometry.py``, preset "so");
- accelerometer white noise 0.01 m/s²: a MEMS IMU of the G1's class (Bosch BMI088 datasheet, 175 µg/√Hz over a
  25 Hz bandwidth ≈ 0.009 m/s²);
- tilt error of the filter 0.03° (ours: gravity-referenced filters hold tilt to a few hundredths of a degree
  when the robot stands still).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hero.errors import InvalidInputError
from hero.geometry import matrix_from_quat, quat_from_matrix


@dataclass(frozen=True)
class ImuConfig:
    gyro_noise: float = math.radians(0.05)  # rad/s, white
    gyro_bias: float = math.radians(0.01)  # rad/s, per-run constant per axis (std)
    accel_noise: float = 0.01  # m/s², white
    tilt_noise: float = math.radians(0.03)  # rad, white error of the filter's roll and pitch
    yaw_walk: float = math.radians(0.05)  # rad/√s, random walk of the filter's yaw on top of the bias drift

    def __post_init__(self) -> None:
        for name in ("gyro_noise", "gyro_bias", "accel_noise", "tilt_noise", "yaw_walk"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise InvalidInputError(f"IMU {name} must lie in [0, 1] (SI units), got {v}")

    @classmethod
    def ideal(cls) -> ImuConfig:
        """No errors at all: the simulator's exact pelvis orientation, rate and specific force."""
        return cls(0.0, 0.0, 0.0, 0.0, 0.0)


class ImuModel:
    """Turns the true pelvis state into what the IMU reports; its random state is seeded per run."""

    def __init__(self, cfg: ImuConfig, rng: np.random.Generator):
        self.cfg = cfg
        self._rng = rng
        self.bias = rng.normal(0.0, cfg.gyro_bias, 3)
        self.yaw_error = 0.0
        self._time: float | None = None

    def measure(
        self, time: float, quat_true: np.ndarray, gyro_true: np.ndarray, accel_true: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(quaternion w, x, y, z; gyro rad/s; accelerometer m/s²) at ``time``; yaw drift accumulates between calls."""
        c, rng = self.cfg, self._rng
        dt = 0.0 if self._time is None else max(time - self._time, 0.0)
        self._time = time
        R = matrix_from_quat(quat_true)
        # the filter's yaw integrates the gyro's bias about the vertical, plus a random walk
        yaw_rate_bias = float(R[2] @ self.bias)
        self.yaw_error += yaw_rate_bias * dt + (c.yaw_walk * math.sqrt(dt) * rng.normal() if dt and c.yaw_walk else 0.0)
        gyro = gyro_true + self.bias + (rng.normal(0.0, c.gyro_noise, 3) if c.gyro_noise else 0.0)
        accel = accel_true + (rng.normal(0.0, c.accel_noise, 3) if c.accel_noise else 0.0)
        if self.yaw_error == 0.0 and not c.tilt_noise:
            return np.asarray(quat_true, float).copy(), gyro, accel
        cy, sy = math.cos(self.yaw_error), math.sin(self.yaw_error)
        Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        R_meas = Rz @ R
        if c.tilt_noise:
            rx, ry = rng.normal(0.0, c.tilt_noise, 2)
            R_meas = _rot_x(rx) @ _rot_y(ry) @ R_meas  # tilt error about the world's horizontal axes
        q = quat_from_matrix(R_meas)
        return q if q[0] >= 0 else -q, gyro, accel


def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
