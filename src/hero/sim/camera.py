"""The G1's head RGB-D camera (an Intel RealSense D435i, paper §5 and appendix "Onboard Egocentric RGB-D
Camera"), rendered offscreen on the CPU: colour, metric depth and per-pixel segmentation.

Frames. The camera's optical frame has z forward, x right, y down (DESIGN.md). The mount ``T_torso_camera``
is a parameter (the calibration issue estimates it); by default it is the ``d435_link`` of Unitree's G1
URDF on ``torso_link``, the head being part of the torso link. MuJoCo's own camera frame looks along −z
with y up; ``_R_MJCAM_OPTICAL`` converts between the two.

Depth is what the D435i gives once aligned to its colour stream: z-depth in metres along the optical axis,
0 where there is no return (beyond ``depth_max`` or nearer than ``depth_min``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from hero.errors import HeroError, InvalidInputError
from hero.geometry import inverse, make_pose, matrix_from_rpy, quat_from_matrix
from hero.robot import g1

CAMERA_NAME = "head_camera"
_R_MJCAM_OPTICAL = np.diag([1.0, -1.0, -1.0])  # optical (x right, y down, z fwd) in MuJoCo's (x right, y up, −z fwd)
# ROS-style camera link (x forward, y left, z up) -> optical frame
_R_LINK_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels; pixel (u, v) = (column, row), centres at integer coordinates."""

    width: int = 640
    height: int = 480
    # D435i colour stream at 640 × 480 (depth aligned to it): fx = fy ≈ 615 px, i.e. 55° × 43° FoV,
    # the 4:3 crop of the colour sensor's 69° × 42° at 16:9. MuJoCo renders square pixels with the
    # principal point at the image centre, so cx, cy are (W − 1)/2, (H − 1)/2.
    fy: float = 615.0

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            raise InvalidInputError(f"image size must lie in [16, 4096] px, got {self.width}×{self.height}")
        if not (math.isfinite(self.fy) and self.fy > 1.0):
            raise InvalidInputError(f"focal length must be a finite number above 1 px, got {self.fy}")

    @property
    def fx(self) -> float:
        return self.fy

    @property
    def cx(self) -> float:
        return (self.width - 1) / 2

    @property
    def cy(self) -> float:
        return (self.height - 1) / 2

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def fovy_deg(self) -> float:
        return math.degrees(2 * math.atan(self.height / 2 / self.fy))

    @property
    def fovx_deg(self) -> float:
        return math.degrees(2 * math.atan(self.width / 2 / self.fx))


def d435i_mount() -> np.ndarray:
    """T_torso_camera (optical frame) of the D435i on the G1: the ``d435_joint`` of Unitree's G1 URDF as we
    know it (origin (0.0576235, 0.01753, 0.42987) m on ``torso_link``, pitched 0.8307767 rad = 47.6° down);
    no copy of that URDF is installed here to check it against, but it lies in the front of the head mesh."""
    R_torso_link = matrix_from_rpy(0.0, 0.8307767239493009, 0.0)
    return make_pose(R_torso_link @ _R_LINK_OPTICAL, np.array([0.0576235, 0.01753, 0.42987]))


@dataclass(frozen=True)
class HeadCameraConfig:
    intrinsics: CameraIntrinsics = field(default_factory=CameraIntrinsics)
    parent_body: str = g1.TORSO_BODY
    T_parent_camera: tuple[tuple[float, ...], ...] = tuple(map(tuple, d435i_mount()))
    depth_min: float = 0.105  # m; the D435i's minimum depth at 640 × 480 is about 0.1 m
    depth_max: float = 3.0  # m; beyond this the simulated sensor reports no return (0)

    def __post_init__(self) -> None:
        T = np.asarray(self.T_parent_camera, float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidInputError("T_parent_camera must be a finite 4×4 pose")
        if not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6) or not np.allclose(T[3], [0, 0, 0, 1]):
            raise InvalidInputError("T_parent_camera must be a rigid transform (orthonormal rotation, last row 0 0 0 1)")
        if not 0.0 < self.depth_min < self.depth_max:
            raise InvalidInputError(f"need 0 < depth_min < depth_max, got {self.depth_min}, {self.depth_max}")

    @property
    def T(self) -> np.ndarray:
        return np.asarray(self.T_parent_camera, float)


def _mj_cam_pose(T_parent_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position and wxyz quaternion of MuJoCo's camera frame for an optical-frame mount."""
    R = T_parent_camera[:3, :3] @ _R_MJCAM_OPTICAL
    return T_parent_camera[:3, 3].copy(), quat_from_matrix(R)


@dataclass(frozen=True)
class HeadCameraMount:
    """Scene-builder hook (``SceneConfig.builders``): adds the head camera to its parent body."""

    cfg: HeadCameraConfig = field(default_factory=HeadCameraConfig)

    def __call__(self, spec: mujoco.MjSpec) -> None:
        pos, quat = _mj_cam_pose(self.cfg.T)
        spec.body(self.cfg.parent_body).add_camera(
            name=CAMERA_NAME, pos=list(pos), quat=list(quat), fovy=self.cfg.intrinsics.fovy_deg,
        )
        spec.visual.global_.offwidth = max(spec.visual.global_.offwidth, self.cfg.intrinsics.width)
        spec.visual.global_.offheight = max(spec.visual.global_.offheight, self.cfg.intrinsics.height)


@dataclass
class RGBDFrame:
    """One capture: colour (H×W×3 uint8), depth (H×W float32, metres, 0 = no return), segmentation (H×W
    int32 geom id, −1 = background), the intrinsics, the camera's pose in the base (pelvis) frame and the
    gravity-aligned up direction in the base frame (from the IMU)."""

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray
    intrinsics: CameraIntrinsics
    T_base_camera: np.ndarray
    up_base: np.ndarray

    def __post_init__(self) -> None:
        h, w = self.intrinsics.height, self.intrinsics.width
        if self.rgb.shape != (h, w, 3) or self.depth.shape != (h, w) or self.segmentation.shape != (h, w):
            raise InvalidInputError(
                f"frame arrays must be {h}×{w}: rgb {self.rgb.shape}, depth {self.depth.shape}, "
                f"segmentation {self.segmentation.shape}"
            )


class HeadCamera:
    """Renders the head camera of a compiled scene that has a :class:`HeadCameraMount`.

    ``set_mount`` moves the camera on its parent body (e.g. to a calibrated or perturbed extrinsic) without
    recompiling. Call :meth:`close` (or use ``with``) to free the GL context.
    """

    def __init__(self, model: mujoco.MjModel, cfg: HeadCameraConfig | None = None):
        self.cfg = cfg or HeadCameraConfig()
        self.model = model
        try:
            self.cam_id = model.camera(CAMERA_NAME).id
        except KeyError:
            raise InvalidInputError(
                f"the scene has no {CAMERA_NAME!r}; add hero.sim.camera.HeadCameraMount to SceneConfig.builders"
            ) from None
        if abs(model.cam_fovy[self.cam_id] - self.cfg.intrinsics.fovy_deg) > 1e-6:
            raise InvalidInputError("the scene's head camera was built with other intrinsics than this config")
        intr = self.cfg.intrinsics
        try:
            self._renderer = mujoco.Renderer(model, height=intr.height, width=intr.width)
        except Exception as exc:  # no EGL / OSMesa: say how to fix it
            raise HeroError(
                f"offscreen rendering is unavailable ({exc}); install libegl1 and libgl1-mesa-dri "
                "(MUJOCO_GL=egl) or libosmesa6 (MUJOCO_GL=osmesa)"
            ) from exc
        self._pelvis = model.body(g1.PELVIS_BODY).id

    def set_mount(self, T_parent_camera: np.ndarray) -> None:
        """Move the camera on its parent body (optical-frame pose); takes effect at the next render."""
        T = np.asarray(T_parent_camera, float)
        HeadCameraConfig(intrinsics=self.cfg.intrinsics, T_parent_camera=tuple(map(tuple, T)))  # validates
        pos, quat = _mj_cam_pose(T)
        self.model.cam_pos[self.cam_id] = pos
        self.model.cam_quat[self.cam_id] = quat

    def T_world_camera(self, data: mujoco.MjData) -> np.ndarray:
        """The optical frame in the world, from ``data``'s kinematics (call mj_forward after moving qpos)."""
        mujoco.mj_camlight(self.model, data)
        R = data.cam_xmat[self.cam_id].reshape(3, 3) @ _R_MJCAM_OPTICAL
        return make_pose(R, data.cam_xpos[self.cam_id].copy())

    def T_base_camera(self, data: mujoco.MjData) -> np.ndarray:
        """The optical frame in the base (pelvis) frame: torso-to-pelvis through the waist joints, which the
        encoders measure exactly in simulation, composed with the mount."""
        T_world_base = make_pose(data.xmat[self._pelvis].reshape(3, 3), data.xpos[self._pelvis].copy())
        return inverse(T_world_base) @ self.T_world_camera(data)

    def capture(self, data: mujoco.MjData, T_base_camera: np.ndarray | None = None,
                up_base: np.ndarray | None = None) -> RGBDFrame:
        """Render colour, depth and segmentation at the current state.

        ``T_base_camera`` overrides the extrinsic the frame reports (a calibrated estimate); ``up_base``
        overrides the gravity direction (by default the pelvis orientation, which the IMU measures).
        """
        mujoco.mj_camlight(self.model, data)  # camera pose from the current body poses and mount
        r = self._renderer
        r.update_scene(data, camera=self.cam_id)
        rgb = r.render().copy()
        r.enable_depth_rendering()
        r.update_scene(data, camera=self.cam_id)
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        r.update_scene(data, camera=self.cam_id)
        seg = r.render()
        r.disable_segmentation_rendering()
        geom_ids = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1).astype(np.int32)
        depth[(depth < self.cfg.depth_min) | (depth > self.cfg.depth_max) | ~np.isfinite(depth)] = 0.0
        if up_base is None:
            up_base = data.xmat[self._pelvis].reshape(3, 3).T @ np.array([0.0, 0.0, 1.0])
        T = self.T_base_camera(data) if T_base_camera is None else np.asarray(T_base_camera, float)
        return RGBDFrame(rgb, depth, geom_ids, self.cfg.intrinsics, T, np.asarray(up_base, float))

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> "HeadCamera":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
