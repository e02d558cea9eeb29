"""The G1's head RGB-D camera (an Intel RealSense D435i, paper §5 and appendix "Onboard Egocentric RGB-D
Camera") in simulation, rendered offscreen on the CPU: colour and metric depth as the robot gets them, and the
per-pixel segmentation as simulator truth.

Frames. The camera's optical frame has z forward, x right, y down (DESIGN.md). The simulated mount
``T_torso_camera`` is where the camera truly sits (a twin hides a pitched neck); by default it is the nominal
``d435_link`` of Unitree's G1 URDF on ``torso_link`` (:func:`hero.robot.camera.d435i_mount`). MuJoCo's own camera frame looks along −z
with y up; ``_R_MJCAM_OPTICAL`` converts between the two.

Depth is what the D435i gives once aligned to its colour stream: z-depth in metres along the optical axis,
0 where there is no return (beyond ``depth_max`` or nearer than ``depth_min``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from hero.errors import InvalidInputError
from hero.geometry import inverse, make_pose, quat_from_matrix
from hero.robot import g1
from hero.robot.camera import CameraIntrinsics, RGBDImage, d435i_mount
from hero.sim.privileged import record_read
from hero.sim.rendering import offscreen_renderer

CAMERA_NAME = "head_camera"
_R_MJCAM_OPTICAL = np.diag([1.0, -1.0, -1.0])  # optical (x right, y down, z fwd) in MuJoCo's (x right, y up, −z fwd)


@dataclass(frozen=True)
class HeadCameraConfig:
    intrinsics: CameraIntrinsics = field(default_factory=CameraIntrinsics)
    parent_body: str = g1.TORSO_BODY
    T_parent_camera: tuple[tuple[float, ...], ...] = tuple(map(tuple, d435i_mount()))  # the true mount
    depth_min: float = 0.105  # m; the D435i's minimum depth at 640 × 480 is about 0.1 m
    depth_max: float = 3.0  # m; beyond this the simulated sensor reports no return (0)

    def __post_init__(self) -> None:
        T = np.asarray(self.T_parent_camera, float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidInputError("T_parent_camera must be a finite 4×4 pose")
        if not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6) or not np.allclose(T[3], [0, 0, 0, 1]):
            raise InvalidInputError(
                "T_parent_camera must be a rigid transform (orthonormal rotation, last row 0 0 0 1)"
            )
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
            name=CAMERA_NAME,
            pos=list(pos),
            quat=list(quat),
            fovy=self.cfg.intrinsics.fovy_deg,
        )
        spec.visual.global_.offwidth = max(spec.visual.global_.offwidth, self.cfg.intrinsics.width)
        spec.visual.global_.offheight = max(spec.visual.global_.offheight, self.cfg.intrinsics.height)


class HeadCamera:
    """Renders the head camera of a compiled scene that has a :class:`HeadCameraMount`, at the simulator's state.

    :meth:`capture` gives what the real camera gives (:class:`~hero.robot.camera.RGBDImage`). The rest is
    simulator truth for judging and oracles: :meth:`segmentation` (per-pixel geom ids of the last capture),
    :meth:`T_world_camera` / :meth:`T_base_camera` (where the camera truly is). ``set_mount`` moves the simulated
    camera on its parent body (a twin's hidden mount) without recompiling. Call :meth:`close` (or use ``with``) to
    free the GL context.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, cfg: HeadCameraConfig | None = None):
        self.cfg = cfg or HeadCameraConfig()
        self.intrinsics = self.cfg.intrinsics
        self._model, self._data = model, data
        try:
            self.cam_id = model.camera(CAMERA_NAME).id
        except KeyError:
            raise InvalidInputError(
                f"the scene has no {CAMERA_NAME!r}; add hero.sim.camera.HeadCameraMount to SceneConfig.builders"
            ) from None
        if abs(model.cam_fovy[self.cam_id] - self.cfg.intrinsics.fovy_deg) > 1e-6:
            raise InvalidInputError("the scene's head camera was built with other intrinsics than this config")
        intr = self.cfg.intrinsics
        self._renderer = offscreen_renderer(model, intr.height, intr.width)
        self._pelvis = model.body(g1.PELVIS_BODY).id
        self._last_time: float | None = None
        self._segmentation: np.ndarray | None = None

    def set_mount(self, T_parent_camera: np.ndarray) -> None:
        """Move the simulated camera on its parent body (optical-frame pose); takes effect at the next render."""
        T = np.asarray(T_parent_camera, float)
        HeadCameraConfig(intrinsics=self.cfg.intrinsics, T_parent_camera=tuple(map(tuple, T)))  # validates
        pos, quat = _mj_cam_pose(T)
        self._model.cam_pos[self.cam_id] = pos
        self._model.cam_quat[self.cam_id] = quat

    def capture(self) -> RGBDImage:
        """Render colour and depth (the D435i's aligned streams) at the current state."""
        model, data = self._model, self._data
        mujoco.mj_camlight(model, data)  # camera pose from the current body poses and mount
        r = self._renderer
        r.update_scene(data, camera=self.cam_id)
        rgb = r.render().copy()
        r.enable_depth_rendering()
        r.update_scene(data, camera=self.cam_id)
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        depth[(depth < self.cfg.depth_min) | (depth > self.cfg.depth_max) | ~np.isfinite(depth)] = 0.0
        self._last_time, self._segmentation = float(data.time), None
        return RGBDImage(rgb, depth, self.cfg.intrinsics, float(data.time))

    def segmentation(self) -> np.ndarray:
        """H×W geom id seen at each pixel of the last capture (−1 = background); simulator truth."""
        record_read("segmentation")
        if self._last_time is None:
            raise InvalidInputError("capture an image before asking for its segmentation")
        if self._segmentation is None:
            if float(self._data.time) != self._last_time:
                raise InvalidInputError("the simulation moved on since the last capture; capture again")
            r = self._renderer
            r.enable_segmentation_rendering()
            r.update_scene(self._data, camera=self.cam_id)
            seg = r.render()
            r.disable_segmentation_rendering()
            self._segmentation = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1).astype(
                np.int32
            )
        return self._segmentation

    def T_world_camera(self) -> np.ndarray:
        """The optical frame in the world now; simulator truth."""
        record_read("T_world_camera")
        mujoco.mj_camlight(self._model, self._data)
        R = self._data.cam_xmat[self.cam_id].reshape(3, 3) @ _R_MJCAM_OPTICAL
        return make_pose(R, self._data.cam_xpos[self.cam_id].copy())

    def T_base_camera(self) -> np.ndarray:
        """The optical frame in the true pelvis frame now; simulator truth."""
        record_read("T_base_camera")
        d = self._data
        T_world_base = make_pose(d.xmat[self._pelvis].reshape(3, 3), d.xpos[self._pelvis].copy())
        mujoco.mj_camlight(self._model, d)
        R = d.cam_xmat[self.cam_id].reshape(3, 3) @ _R_MJCAM_OPTICAL
        return inverse(T_world_base) @ make_pose(R, d.cam_xpos[self.cam_id].copy())

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> HeadCamera:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
