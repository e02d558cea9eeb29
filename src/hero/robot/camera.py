"""The head camera as the robot sees it: intrinsics, one RGB-D image, and the frame perception works on.

The G1's head camera is an Intel RealSense D435i (paper §5, appendix "Onboard Egocentric RGB-D Camera"). Whatever
produces the images — the simulator's renderer, the RealSense driver, a recorded file, the DDS simulator server —
hands out :class:`RGBDImage`: colour, depth aligned to it, the intrinsics and the capture time. Nothing else: no
segmentation, no object identities, no true camera pose.

:class:`RGBDFrame` is an image together with what the robot *believes* about where the camera was: the camera's
pose in the base (pelvis) frame, from the encoders and the nominal or calibrated mount, and the gravity-aligned up
direction from the IMU. Perception only ever sees frames.

Frames: the optical frame has z forward, x right, y down (DESIGN.md). Depth is z-depth in metres along the optical
axis, 0 where there is no return.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from hero.errors import InvalidInputError
from hero.geometry import make_pose, matrix_from_rpy

# ROS-style camera link (x forward, y left, z up) -> optical frame
_R_LINK_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def d435i_mount() -> np.ndarray:
    """The nominal T_torso_camera (optical frame) of the D435i on the G1: the ``d435_joint`` of Unitree's G1 URDF as we
    know it (origin (0.0576235, 0.01753, 0.42987) m on ``torso_link``, pitched 0.8307767 rad = 47.6° down);
    no copy of that URDF is installed here to check it against, but it lies in the front of the head mesh."""
    R_torso_link = matrix_from_rpy(0.0, 0.8307767239493009, 0.0)
    return make_pose(R_torso_link @ _R_LINK_OPTICAL, np.array([0.0576235, 0.01753, 0.42987]))


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels; pixel (u, v) = (column, row), centres at integer coordinates."""

    width: int = 640
    height: int = 480
    # D435i colour stream at 640 × 480 (depth aligned to it): fx = fy ≈ 615 px, i.e. 55° × 43° FoV,
    # the 4:3 crop of the colour sensor's 69° × 42° at 16:9.
    fy: float = 615.0
    fx_: float | None = None  # None: square pixels (fx = fy)
    cx_: float | None = None  # None: the image centre, (W − 1) / 2
    cy_: float | None = None  # None: (H − 1) / 2

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            raise InvalidInputError(f"image size must lie in [16, 4096] px, got {self.width}×{self.height}")
        for name in ("fy", "fx_"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 1.0):
                raise InvalidInputError(f"focal length must be a finite number above 1 px, got {v}")
        for name, limit in (("cx_", self.width), ("cy_", self.height)):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and 0.0 <= v <= limit):
                raise InvalidInputError(f"principal point {name.rstrip('_')} must lie in [0, {limit}] px, got {v}")

    @property
    def fx(self) -> float:
        return self.fy if self.fx_ is None else float(self.fx_)

    @property
    def cx(self) -> float:
        return (self.width - 1) / 2 if self.cx_ is None else float(self.cx_)

    @property
    def cy(self) -> float:
        return (self.height - 1) / 2 if self.cy_ is None else float(self.cy_)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def fovy_deg(self) -> float:
        return math.degrees(2 * math.atan(self.height / 2 / self.fy))

    @property
    def fovx_deg(self) -> float:
        return math.degrees(2 * math.atan(self.width / 2 / self.fx))


@dataclass
class RGBDImage:
    """One capture: colour (H×W×3 uint8), depth (H×W float32, metres, 0 = no return), the intrinsics and the
    capture time (s, the robot's clock)."""

    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: CameraIntrinsics = field(default_factory=CameraIntrinsics)
    time: float = 0.0

    def __post_init__(self) -> None:
        h, w = self.intrinsics.height, self.intrinsics.width
        rgb, depth = np.asarray(self.rgb), np.asarray(self.depth)
        if rgb.shape != (h, w, 3) or depth.shape != (h, w):
            raise InvalidInputError(f"image arrays must be {h}×{w}: rgb {rgb.shape}, depth {depth.shape}")
        if rgb.dtype != np.uint8:
            raise InvalidInputError(f"rgb must be uint8, got {rgb.dtype}")
        self.rgb = rgb
        self.depth = depth.astype(np.float32, copy=False)


@dataclass
class RGBDFrame:
    """An image with the robot's belief of the camera pose: ``T_base_camera`` (optical frame in the pelvis frame,
    from encoder FK and the believed mount) and ``up_base`` (gravity-aligned up in the pelvis frame, from the IMU)."""

    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: CameraIntrinsics
    T_base_camera: np.ndarray
    up_base: np.ndarray
    time: float = 0.0
    robot_mask: np.ndarray | None = None  # H×W bool: pixels on the robot's own body (from encoder FK), or unknown

    def __post_init__(self) -> None:
        h, w = self.intrinsics.height, self.intrinsics.width
        if self.robot_mask is not None and np.shape(self.robot_mask) != (h, w):
            raise InvalidInputError(f"robot_mask must be {h}×{w}, got {np.shape(self.robot_mask)}")
        if np.shape(self.rgb) != (h, w, 3) or np.shape(self.depth) != (h, w):
            raise InvalidInputError(
                f"frame arrays must be {h}×{w}: rgb {np.shape(self.rgb)}, depth {np.shape(self.depth)}"
            )
        T = np.asarray(self.T_base_camera, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidInputError("T_base_camera must be a finite 4×4 pose")
        up = np.asarray(self.up_base, dtype=float)
        if up.shape != (3,) or not np.all(np.isfinite(up)) or np.linalg.norm(up) < 1e-6:
            raise InvalidInputError("up_base must be a finite non-zero 3-vector")
        self.T_base_camera, self.up_base = T, up / np.linalg.norm(up)

    @classmethod
    def from_image(
        cls, image: RGBDImage, T_base_camera: np.ndarray, up_base: np.ndarray, robot_mask: np.ndarray | None = None
    ) -> RGBDFrame:
        return cls(image.rgb, image.depth, image.intrinsics, T_base_camera, up_base, image.time, robot_mask)


class Camera(Protocol):
    """A head camera: each call returns the latest RGB-D image (simulated, RealSense, served, or replayed)."""

    intrinsics: CameraIntrinsics

    def capture(self) -> RGBDImage: ...

    def close(self) -> None: ...
