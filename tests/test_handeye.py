"""Camera calibration: Tsai–Lenz on synthetic poses recovers the extrinsic; the rendered ArUco board is
detected and the full procedure on the twin meets 3 mm / 0.5° with a handful of views."""

import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.estimation.handeye import CalibrationError, solve_camera_extrinsic
from hero.geometry import inverse, make_pose, matrix_from_rpy, pose_error

pytest.importorskip("cv2")


def test_tsai_recovers_a_known_extrinsic():
    rng = np.random.default_rng(0)
    T_base_cam = make_pose(matrix_from_rpy(-1.9, 0.05, -1.6), [0.06, 0.02, 0.45])
    T_board_grid = make_pose(matrix_from_rpy(0.0, 0.0, 0.1), [-0.1, 0.08, 0.002])  # MOCAP frame ≠ printed grid
    base, cam = [], []
    for _ in range(12):
        T_base_board = make_pose(
            matrix_from_rpy(*rng.uniform(-0.6, 0.6, 3)), rng.uniform([0.3, -0.3, 0.0], [0.8, 0.3, 0.6])
        )
        base.append(T_base_board)
        cam.append(inverse(T_base_cam) @ T_base_board @ T_board_grid)
    te, re = pose_error(solve_camera_extrinsic(base, cam), T_base_cam)
    assert te < 1e-6 and re < 1e-6
    with pytest.raises(CalibrationError):
        solve_camera_extrinsic(base[:2], cam[:2])
    with pytest.raises(InvalidInputError):
        solve_camera_extrinsic(base, cam[:3])


def test_calibration_on_the_twin_finds_the_hidden_mount(tmp_path):
    from hero.tasks.camera_calibration import CameraCalibrationConfig, run_camera_calibration

    s = run_camera_calibration(CameraCalibrationConfig(poses=12), tmp_path)
    assert s["views_used"] >= 10
    assert s["nominal_extrinsic_error_deg"] > 1.0  # the twin's neck pitch is really hidden
    assert s["error_mm"] < 3.0 and s["error_deg"] < 0.5
    from hero.estimation.handeye import load_camera_extrinsic

    T_base, T_torso = load_camera_extrinsic(tmp_path / "extrinsic.json")
    assert T_base.shape == T_torso.shape == (4, 4)
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(InvalidInputError):
        load_camera_extrinsic(tmp_path / "bad.json")
