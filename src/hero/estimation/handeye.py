"""Head-camera extrinsic calibration with MOCAP (paper appendix "Calibration with MOCAP"): the ArUco board's
pose in the camera (OpenCV detection + PnP) and in the base (MOCAP), solved for T_base_camera with the
Tsai–Lenz method (OpenCV ``calibrateHandEye``). Needs OpenCV (the ``calib`` extra), imported lazily.

The problem is eye-to-hand: the camera is fixed on the robot and the board moves, with an unknown but
constant offset between the board's MOCAP frame and its printed grid. OpenCV solves it when given the
base's pose in the board frame in place of "gripper to base"; it then returns camera-to-base.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hero.errors import HeroError, InvalidInputError
from hero.geometry import inverse, make_pose

MIN_MARKERS = 4  # markers a view needs for its board pose to be used
MIN_VIEWS = 3  # hand–eye calibration needs at least this many views with distinct rotations


class CalibrationError(HeroError):
    """Too few usable views to calibrate."""


def board_pose_in_camera(rgb: NDArray, K: NDArray, board) -> tuple[NDArray, int] | None:
    """T_camera_grid of an OpenCV ``GridBoard`` seen in an RGB image (no distortion), and the number of
    markers used; None when fewer than MIN_MARKERS are found."""
    import cv2

    gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(board.getDictionary(), params)
    corners, ids, _ = detector.detectMarkers(gray)
    if ids is None or len(ids) < MIN_MARKERS:
        return None
    obj, img = board.matchImagePoints(corners, ids)
    ok, rvec, tvec = cv2.solvePnP(obj, img, np.asarray(K, float), np.zeros(5), flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        return None
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, np.asarray(K, float), np.zeros(5), rvec, tvec)
    R, _ = cv2.Rodrigues(rvec)
    return make_pose(R, tvec.ravel()), int(len(ids))


def solve_camera_extrinsic(T_base_board: list[NDArray], T_camera_grid: list[NDArray]) -> NDArray:
    """T_base_camera from paired views: the board's MOCAP pose in the base and its grid pose in the camera
    (Tsai–Lenz, eye-to-hand)."""
    import cv2

    if len(T_base_board) != len(T_camera_grid):
        raise InvalidInputError("need as many MOCAP board poses as camera board poses")
    if len(T_base_board) < MIN_VIEWS:
        raise CalibrationError(f"hand–eye calibration needs at least {MIN_VIEWS} views, got {len(T_base_board)}")
    T_board_base = [inverse(T) for T in T_base_board]
    R, t = cv2.calibrateHandEye(
        [T[:3, :3] for T in T_board_base],
        [T[:3, 3] for T in T_board_base],
        [T[:3, :3] for T in T_camera_grid],
        [T[:3, 3] for T in T_camera_grid],
        method=cv2.CALIB_HAND_EYE_TSAI,
    )
    return make_pose(R, np.asarray(t).ravel())


def load_camera_extrinsic(path) -> tuple[NDArray, NDArray]:
    """(T_base_camera, T_torso_camera) from a `hero calibrate camera` ``extrinsic.json``; the second is what
    ``hero.sim.camera.HeadCamera.set_mount`` takes."""
    import json
    from pathlib import Path

    p = Path(path)
    if not p.is_file():
        raise InvalidInputError(f"camera extrinsic not found: {p}; run `hero calibrate camera` first")
    try:
        d = json.loads(p.read_text())
        Ts = [np.asarray(d[k], float) for k in ("T_base_camera", "T_torso_camera")]
    except (ValueError, KeyError, TypeError) as exc:
        raise InvalidInputError(f"{p} is not a camera extrinsic file ({exc})") from None
    for T in Ts:
        if T.shape != (4, 4) or not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6):
            raise InvalidInputError(f"{p} holds a pose that is not a rigid 4×4 transform")
    return Ts[0], Ts[1]
