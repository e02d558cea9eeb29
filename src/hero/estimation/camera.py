"""Where the robot believes its head camera is: the believed extrinsic that perception back-projects depth with.

T_base_camera = FK(torso | encoders) · T_torso_camera, with the nominal D435i mount of the G1's URDF or the one
``hero calibrate camera`` estimated (its ``extrinsic.json``); the up direction comes from the IMU's tilt. The
camera itself stays wherever it truly is — on a twin, pitched by a passive neck the robot cannot sense.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from hero.errors import InvalidInputError, ModelNotFoundError
from hero.estimation.self_filter import SelfFilter
from hero.geometry import matrix_from_quat
from hero.kinematics.fk import Kinematics
from hero.robot import g1
from hero.robot.camera import RGBDFrame, RGBDImage, d435i_mount
from hero.robot.interface import Proprioception


class CameraExtrinsicBelief:
    """The camera's pose in the base frame as the robot computes it (see the module docstring)."""

    def __init__(
        self,
        kinematics: Kinematics,
        T_parent_camera: np.ndarray | None = None,
        parent_body: str = g1.TORSO_BODY,
        source: str = "nominal",
        mask_robot: bool = True,
    ):
        T = d435i_mount() if T_parent_camera is None else np.asarray(T_parent_camera, dtype=float)
        if (
            T.shape != (4, 4)
            or not np.all(np.isfinite(T))
            or not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6)
        ):
            raise InvalidInputError("the camera mount must be a finite rigid 4×4 pose")
        self.kinematics = kinematics
        self.T_parent_camera = T
        self.parent_body = parent_body
        self.source = source  # "nominal" or the calibration file it came from
        self.mask_robot = mask_robot  # frames mark the pixels on the robot's own arms and hands
        self._self_filter: SelfFilter | None = None

    @classmethod
    def from_calibration(cls, kinematics: Kinematics, path: str | os.PathLike) -> CameraExtrinsicBelief:
        """The mount ``hero calibrate camera`` wrote (``extrinsic.json``: ``T_torso_camera``)."""
        p = Path(path).expanduser()
        if p.is_dir():
            p = p / "extrinsic.json"
        if not p.is_file():
            raise ModelNotFoundError(f"camera calibration not found: {p} (write one with `hero calibrate camera`)")
        try:
            T = np.asarray(json.loads(p.read_text())["T_torso_camera"], dtype=float)
        except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"{p} is not a camera calibration (a JSON file with T_torso_camera): {exc}"
            ) from None
        return cls(kinematics, T, source=str(p))

    def T_base_camera(self, obs: Proprioception) -> np.ndarray:
        return self.kinematics.T_pelvis_body(self.parent_body, obs.q) @ self.T_parent_camera

    @staticmethod
    def up_base(obs: Proprioception) -> np.ndarray:
        """Gravity-aligned up in the pelvis frame from the IMU (its yaw does not matter)."""
        return matrix_from_quat(obs.quat_imu).T @ np.array([0.0, 0.0, 1.0])

    def frame(self, image: RGBDImage, obs: Proprioception) -> RGBDFrame:
        """The image with the robot's belief of where it was taken (``obs`` read at the capture) and, with
        ``mask_robot``, of which pixels show its own body."""
        T = self.T_base_camera(obs)
        mask = None
        if self.mask_robot:
            if self._self_filter is None:
                self._self_filter = SelfFilter(self.kinematics)
            mask = self._self_filter.pixel_mask(image.depth, image.intrinsics.K, T, obs.q)
        return RGBDFrame.from_image(image, T, self.up_base(obs), mask)
