"""An ArUco calibration board in the scene (paper appendix, Fig. 9d–e): a thin plate carrying an OpenCV
ArUco grid on its front face and MOCAP markers, on a mocap body that a "person" moves between poses.

The board frame: origin at the plate's centre, z out of the printed face, x along the grid's rows. The
printed grid's own frame (OpenCV's board frame: origin at the grid's top-left corner, z out of the face)
is offset from it; neither the camera calibration nor MOCAP needs that offset, which the hand–eye
formulation absorbs. Needs OpenCV (``opencv-python-headless``, the ``calib`` extra) to draw the texture.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from hero.errors import InvalidInputError

BOARD_BODY = "calibration_board"
BOARD_GEOM = "calibration_board_plate"


@dataclass(frozen=True)
class ArucoBoardConfig:
    """A GridBoard of ``cols`` × ``rows`` markers of side ``marker`` (m) separated by ``gap`` (m)."""

    cols: int = 5
    rows: int = 4
    marker: float = 0.04
    gap: float = 0.01
    margin: float = 0.01  # white border around the grid (m)
    dictionary: str = "DICT_4X4_50"
    pixels_per_m: int = 4000  # texture resolution

    def __post_init__(self) -> None:
        if not (1 <= self.cols <= 20 and 1 <= self.rows <= 20):
            raise InvalidInputError("board needs 1–20 columns and rows of markers")
        if not (0.005 <= self.marker <= 0.5 and 0 <= self.gap <= 0.2 and 0 <= self.margin <= 0.2):
            raise InvalidInputError("marker side must lie in [5 mm, 0.5 m], gap and margin in [0, 0.2] m")

    @property
    def size(self) -> tuple[float, float]:
        """Printed width (x) and height (y) of the plate in metres."""
        w = self.cols * self.marker + (self.cols - 1) * self.gap + 2 * self.margin
        h = self.rows * self.marker + (self.rows - 1) * self.gap + 2 * self.margin
        return w, h

    def opencv_board(self):
        import cv2

        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.GridBoard((self.cols, self.rows), self.marker, self.gap, d)

    def image(self) -> np.ndarray:
        """The printed face as an RGB image (white margin included), pixel (0, 0) at the top-left."""
        w, h = self.size
        px = (int(round(w * self.pixels_per_m)), int(round(h * self.pixels_per_m)))
        m = int(round(self.margin * self.pixels_per_m))
        gray = self.opencv_board().generateImage(px, marginSize=m, borderBits=1)
        return np.repeat(gray[..., None], 3, axis=2)


@dataclass(frozen=True)
class ArucoBoardMount:
    """Scene-builder hook (``SceneConfig.builders``): adds the board on a mocap body."""

    cfg: ArucoBoardConfig = ArucoBoardConfig()
    thickness: float = 0.004

    def __call__(self, spec: mujoco.MjSpec) -> None:
        import cv2

        img = self.cfg.image()
        # The printed face reads like the image when seen from +z (a test checks the detector finds
        # every marker in a render).
        path = Path(tempfile.mkdtemp(prefix="hero_board_")) / "aruco_board.png"
        cv2.imwrite(str(path), np.ascontiguousarray(img))
        spec.add_texture(name="aruco_board_tex", type=mujoco.mjtTexture.mjTEXTURE_2D, file=str(path))
        spec.add_material(name="aruco_board_mat", textures=["", "aruco_board_tex"], texuniform=False, texrepeat=[1, 1])
        w, h = self.cfg.size
        body = spec.worldbody.add_body(name=BOARD_BODY, mocap=True, pos=[1.0, 0.0, 1.0])
        body.add_geom(
            name=BOARD_GEOM,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[w / 2, h / 2, self.thickness / 2],
            material="aruco_board_mat",
            contype=0,
            conaffinity=0,
            rgba=[1, 1, 1, 1],
        )


def set_board_pose(model: mujoco.MjModel, data: mujoco.MjData, T_world_board: np.ndarray) -> None:
    """Place the board's mocap body (then call mj_forward before rendering)."""
    from hero.geometry import quat_from_matrix

    mid = int(model.body_mocapid[model.body(BOARD_BODY).id])
    data.mocap_pos[mid] = T_world_board[:3, 3]
    data.mocap_quat[mid] = quat_from_matrix(T_world_board[:3, :3])


class BoardHolder:
    """The person of the calibration procedure: holds the board at a pose relative to the robot's pelvis (where
    they see the robot's head pointing), so the board lands in the camera's view."""

    def __init__(self, plant):
        self._plant = plant

    def hold(self, T_pelvis_board: np.ndarray) -> np.ndarray:
        """Move the board to ``T_pelvis_board`` of the true pelvis; returns T_world_board."""
        truth = self._plant.privileged
        T_world_board = truth.pelvis_pose() @ np.asarray(T_pelvis_board, float)
        set_board_pose(truth.model, truth.data, T_world_board)
        mujoco.mj_forward(truth.model, truth.data)
        return T_world_board
