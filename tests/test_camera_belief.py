"""The camera extrinsic perception uses is a belief: nominal, or what ``hero calibrate camera`` estimated; the
simulated camera stays where the twin's hidden mount puts it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hero.errors import InvalidInputError, ModelNotFoundError
from hero.estimation.camera import CameraExtrinsicBelief
from hero.geometry import pose_error
from hero.kinematics.fk import Kinematics
from hero.perception.table import fit_table
from hero.sim import Plant, PlantConfig, SceneConfig, TableConfig
from hero.sim.camera import HeadCameraMount
from hero.sim.twin import DigitalTwin
from hero.tasks.camera_calibration import CameraCalibrationConfig, run_camera_calibration
from hero.tasks.perceive import capture_frame


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    out = tmp_path_factory.mktemp("calib")
    summary = run_camera_calibration(CameraCalibrationConfig(robot="twin-a", poses=20), out)
    return out, summary


def test_the_calibrated_belief_puts_the_table_where_it_is_and_the_camera_stays(calibration):
    out, summary = calibration
    assert summary["error_deg"] < summary["nominal_extrinsic_error_deg"]
    table = TableConfig(height=0.74, edge_x=0.33)
    plant = Plant(
        PlantConfig(twin=DigitalTwin("twin-a"), scene=SceneConfig(tables=(table,), builders=(HeadCameraMount(),)))
    )
    kin = Kinematics()
    T_heading_pelvis = kin.standing_pelvis_pose(plant.read().q)
    camera_before = plant.head_camera.T_world_camera()
    errors = {}
    for name, belief in (
        ("nominal", CameraExtrinsicBelief(kin)),
        ("calibrated", CameraExtrinsicBelief.from_calibration(kin, out)),
    ):
        frame = capture_frame(plant, belief)
        seen = fit_table(frame, floor_height=-T_heading_pelvis[2, 3]).in_heading(T_heading_pelvis)
        errors[name] = abs(seen.height - table.height) + abs(seen.edge_x - table.edge_x)
    # the twin's neck pitch puts the nominal table centimetres off; the calibrated belief takes most of it away
    assert errors["calibrated"] < 0.5 * errors["nominal"], errors
    assert pose_error(plant.head_camera.T_world_camera(), camera_before) == (0.0, 0.0)  # the camera never moved
    plant.close()


def test_a_calibration_file_that_is_missing_or_malformed_is_refused(tmp_path):
    kin = Kinematics()
    with pytest.raises(ModelNotFoundError, match="calibrate camera"):
        CameraExtrinsicBelief.from_calibration(kin, tmp_path / "nothing.json")
    bad = tmp_path / "extrinsic.json"
    bad.write_text(json.dumps({"T_base_camera": np.eye(4).tolist()}))
    with pytest.raises(InvalidInputError, match="T_torso_camera"):
        CameraExtrinsicBelief.from_calibration(kin, tmp_path)
    bad.write_text("not json")
    with pytest.raises(InvalidInputError, match="not a camera calibration"):
        CameraExtrinsicBelief.from_calibration(kin, bad)
    bad.write_text(json.dumps({"T_torso_camera": (2 * np.eye(4)).tolist()}))
    with pytest.raises(InvalidInputError, match="rigid"):
        CameraExtrinsicBelief.from_calibration(kin, bad)
