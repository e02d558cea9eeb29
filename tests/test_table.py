"""The table from depth: RANSAC planes, the highest above the floor, its patch and box in the heading frame."""

from __future__ import annotations

import numpy as np
import pytest

from hero.errors import PerceptionError
from hero.estimation.camera import CameraExtrinsicBelief
from hero.kinematics.fk import Kinematics
from hero.perception.table import TableFitConfig, fit_table, horizontal_planes, largest_patch
from hero.sim import Plant, PlantConfig, SceneConfig, TableConfig
from hero.sim.camera import HeadCameraMount
from hero.tasks.perceive import capture_frame


def _frame(tables):
    plant = Plant(PlantConfig(scene=SceneConfig(tables=tables, builders=(HeadCameraMount(),))))
    kin = Kinematics()
    frame = capture_frame(plant, CameraExtrinsicBelief(kin))
    T = kin.standing_pelvis_pose(plant.read().q)
    plant.close()
    return frame, T


@pytest.mark.parametrize("height, edge", [(0.74, 0.33), (0.56, 0.33), (0.87, 0.36)])
def test_the_table_top_and_near_edge_come_out_of_the_depth_image(height, edge):
    frame, T = _frame((TableConfig(height=height, edge_x=edge),))
    table = fit_table(frame, floor_height=-T[2, 3]).in_heading(T)
    assert table.height == pytest.approx(height, abs=0.005)
    assert table.edge_x == pytest.approx(edge, abs=0.01)
    (c, h) = table.box()
    assert c[2] - h[2] == pytest.approx(0.0, abs=1e-9) and c[2] + h[2] == pytest.approx(table.height)
    assert table.far_x > table.edge_x + 0.2 and table.y_max - table.y_min > 0.4


def test_a_floor_alone_is_no_table():
    frame, T = _frame(())
    with pytest.raises(PerceptionError, match="floor"):
        fit_table(frame, floor_height=-T[2, 3])


def test_ransac_finds_horizontal_planes_and_ignores_steep_ones():
    rng = np.random.default_rng(0)
    up = np.array([0.0, 0.0, 1.0])
    floor = np.c_[rng.uniform(0, 2, (3000, 2)), rng.normal(0.0, 0.002, 3000)]
    top = np.c_[rng.uniform(0, 1, (1500, 2)), rng.normal(0.74, 0.002, 1500)]
    wall = np.c_[np.full(2000, 2.0), rng.uniform(0, 2, 2000), rng.uniform(0, 2, 2000)]
    planes = horizontal_planes(np.vstack([floor, top, wall]), up, TableFitConfig(max_planes=3, min_points=500))
    heights = sorted(p.height_of(up) for p in planes)
    assert len(planes) == 2 and heights == pytest.approx([0.0, 0.74], abs=0.005)


def test_the_largest_connected_patch_is_kept():
    rng = np.random.default_rng(1)
    a = np.c_[rng.uniform(0, 1, (20000, 2)), np.zeros(20000)]
    b = np.c_[rng.uniform(3, 3.2, (2000, 2)), np.zeros(2000)]
    kept = largest_patch(np.vstack([a, b]), np.array([0, 0, 1.0]), 0.02)
    assert len(kept) == 20000 and kept[:, 0].max() <= 1.0
