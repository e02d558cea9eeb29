"""Head-camera calibration on the twin (paper appendix, Fig. 9e): a person holds the ArUco board with MOCAP
markers in 60–70 poses in front of the standing robot's head camera; Tsai–Lenz gives T_base_camera, judged
against the twin's hidden camera mount (its passive neck pitch).

Outputs ``extrinsic.json`` (T_base_camera, and T_torso_camera: the robot's calibrated belief of its camera mount,
which perception then back-projects depth with — ``estimation.camera.CameraExtrinsicBelief.from_calibration``; the
simulated camera stays where the twin's hidden mount puts it), ``summary.json`` and ``report.md``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from hero.errors import InvalidInputError
from hero.geometry import inverse, make_pose, matrix_from_rpy, pose_error

PAPER_POSES = (60, 70)  # paper appendix: "60-70 diverse poses"
TARGET_TRANSLATION_M = 0.003  # the project's target: within 3 mm
TARGET_ROTATION_RAD = np.deg2rad(0.5)  # and 0.5°


@dataclass(frozen=True)
class CameraCalibrationConfig:
    robot: str = "twin-a"
    poses: int = 65
    distance: tuple[float, float] = (0.35, 0.75)  # m from the camera along its axis (our choice)
    tilt: float = np.deg2rad(35.0)  # board tilt about its own x and y (our choice)
    spin: float = np.deg2rad(30.0)
    seed: int = 0

    def __post_init__(self) -> None:
        if not 3 <= self.poses <= 1000:
            raise InvalidInputError(f"poses must lie in [3, 1000], got {self.poses}")
        if not 0.15 <= self.distance[0] < self.distance[1] <= 3.0:
            raise InvalidInputError(f"board distance range must lie within [0.15, 3] m, got {self.distance}")


def run_camera_calibration(cfg: CameraCalibrationConfig, out: Path, command: str = "") -> dict:
    from tqdm import tqdm

    from hero.estimation.camera import CameraExtrinsicBelief
    from hero.estimation.handeye import board_pose_in_camera, solve_camera_extrinsic
    from hero.kinematics.fk import Kinematics
    from hero.sim import Plant, PlantConfig, SceneConfig
    from hero.sim.aruco_board import ArucoBoardConfig, ArucoBoardMount, BoardHolder
    from hero.sim.camera import HeadCameraConfig, HeadCameraMount
    from hero.sim.mocap import Mocap
    from hero.sim.twin import DigitalTwin
    from hero.tasks.judging import CameraJudge

    out.mkdir(parents=True, exist_ok=True)
    board_cfg = ArucoBoardConfig()
    cam_cfg = HeadCameraConfig()
    plant = Plant(
        PlantConfig(
            twin=DigitalTwin(cfg.robot),
            scene=SceneConfig(builders=(HeadCameraMount(cam_cfg), ArucoBoardMount(board_cfg))),
        )
    )
    mocap = Mocap(plant)
    holder = BoardHolder(plant)
    kin = Kinematics()
    rng = np.random.default_rng(cfg.seed)
    obs = plant.read()
    nominal = CameraExtrinsicBelief(kin)  # what the software believes before calibration
    T_pelvis_torso = kin.T_pelvis_body(nominal.parent_body, obs.q)
    T_pelvis_cam_nominal = nominal.T_base_camera(obs)
    board = board_cfg.opencv_board()
    K = cam_cfg.intrinsics.K
    views_base, views_cam, used = [], [], []
    cam = plant.head_camera
    for i in tqdm(range(cfg.poses), desc="board poses", unit="pose"):
        d = rng.uniform(*cfg.distance)
        half_w = 0.6 * d * np.tan(np.deg2rad(cam_cfg.intrinsics.fovx_deg / 2)) - 0.1
        half_h = 0.6 * d * np.tan(np.deg2rad(cam_cfg.intrinsics.fovy_deg / 2)) - 0.08
        p = np.array([rng.uniform(-1, 1) * max(half_w, 0.0), rng.uniform(-1, 1) * max(half_h, 0.0), d])
        # board z toward the camera, tilted and spun at random
        R = np.diag([1.0, -1.0, -1.0]) @ matrix_from_rpy(
            rng.uniform(-cfg.tilt, cfg.tilt), rng.uniform(-cfg.tilt, cfg.tilt), rng.uniform(-cfg.spin, cfg.spin)
        )
        T_world_board = holder.hold(T_pelvis_cam_nominal @ make_pose(R, p))
        seen = board_pose_in_camera(cam.capture().rgb, K, board)
        if seen is None:
            continue
        pel = mocap.link_pose("pelvis").T_room_link
        brd = mocap.board_pose(T_world_board).T_room_link  # markers on the board where it truly is
        views_base.append(inverse(pel) @ brd)
        views_cam.append(seen[0])
        used.append(i)
    T_true = CameraJudge(plant).true_T_base_camera()  # the hidden truth (judging only)
    plant.close()
    T_est = solve_camera_extrinsic(views_base, views_cam)
    te, re = pose_error(T_est, T_true)
    te0, re0 = pose_error(T_pelvis_cam_nominal, T_true)
    T_torso_cam = inverse(T_pelvis_torso) @ T_est
    (out / "extrinsic.json").write_text(
        json.dumps(
            {
                "T_base_camera": T_est.tolist(),
                "T_torso_camera": T_torso_cam.tolist(),
                "note": "T_torso_camera = T_base_camera in the torso frame of nominal FK from the encoders at calibration: "
                "the robot's calibrated camera mount (hero grasp --camera-calibration)",
                "command": command,
            },
            indent=2,
        )
    )
    summary = {
        "command": command,
        "config": asdict(cfg),
        "views_used": len(used),
        "views_total": cfg.poses,
        "error_mm": 1e3 * te,
        "error_deg": float(np.rad2deg(re)),
        "nominal_extrinsic_error_mm": 1e3 * te0,
        "nominal_extrinsic_error_deg": float(np.rad2deg(re0)),
        "target_met": bool(te <= TARGET_TRANSLATION_M and re <= TARGET_ROTATION_RAD),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "report.md").write_text(
        "\n".join(
            [
                "# Head-camera calibration on the twin (ArUco board + MOCAP, Tsai–Lenz)",
                "",
                f"Command: `{command}`",
                "",
                "| extrinsic | translation error (mm) | rotation error (deg) |",
                "|---|---|---|",
                f"| nominal mount (before calibration) | {1e3 * te0:.2f} | {np.rad2deg(re0):.2f} |",
                f"| calibrated ({len(used)} of {cfg.poses} views) | {1e3 * te:.2f} | {np.rad2deg(re):.3f} |",
                "",
                f"Target: within {TARGET_TRANSLATION_M * 1e3:.0f} mm / {np.rad2deg(TARGET_ROTATION_RAD):.1f}° of the "
                f"twin's hidden camera pose — {'met' if summary['target_met'] else '**missed**'}.",
                "",
            ]
        )
    )
    return summary
