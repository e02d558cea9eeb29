"""Point clouds: back-projection, invalid depth, voxel thinning, normals, the support height."""

import numpy as np
import pytest

from _perception_scene import placed, truth
from hero.errors import InvalidInputError, PerceptionError
from hero.geometry import make_pose
from hero.perception.pointcloud import (
    backproject,
    cloud_from_frame,
    estimate_normals,
    support_height,
    voxel_downsample,
)
from hero.robot.camera import CameraIntrinsics, RGBDFrame


def _flat_frame(depth_value=1.0):
    k = CameraIntrinsics()
    depth = np.full((480, 640), depth_value, np.float32)
    return RGBDFrame(
        np.zeros((480, 640, 3), np.uint8), depth, k, make_pose(None, [0.1, 0.2, 0.3]), np.array([0.0, 0.0, 1.0])
    )


def test_backprojection_inverts_the_pinhole_model():
    k = CameraIntrinsics()
    p = backproject(np.full((480, 640), 2.0), k)
    assert np.allclose(p[240, 320], [(320 - k.cx) / k.fx * 2, (240 - k.cy) / k.fy * 2, 2.0])
    assert np.allclose(p[0, 0, :2], [-k.cx / k.fx * 2, -k.cy / k.fy * 2])
    with pytest.raises(InvalidInputError):
        backproject(np.ones((10, 10)), k)


def test_holes_and_nans_are_dropped_and_points_land_in_the_base_frame():
    f = _flat_frame()
    f.depth[:10] = 0.0
    f.depth[10:20] = np.nan
    f.depth[20:30] = np.inf
    c = cloud_from_frame(f)
    assert len(c) == 450 * 640 and np.all(np.isfinite(c.points))
    assert np.allclose(c.points[:, 2], 1.3)  # depth 1 m along camera z, camera 0.3 m up in the base
    m = np.zeros((480, 640), bool)
    m[100:110, 200:210] = True
    assert len(cloud_from_frame(f, m)) == 100 and len(cloud_from_frame(f, stride=2)) == 225 * 320


def test_voxel_downsample_and_plane_normals():
    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(0, 0.1, (2000, 2)), np.zeros(2000)]
    keep = voxel_downsample(pts, 0.01)
    assert 90 <= len(keep) <= 100 and len(np.unique(np.floor(pts[keep] / 0.01), axis=0)) == len(keep)
    n, var = estimate_normals(pts[keep], np.array([0.05, 0.05, 1.0]))
    assert np.allclose(n, [0, 0, 1], atol=1e-6) and var.max() < 1e-9  # towards the viewpoint, flat
    with pytest.raises(PerceptionError):
        estimate_normals(pts[:2], np.zeros(3))


def test_support_height_is_the_table_under_the_object():
    setup, plant, frame = placed(
        (
            ("coke_can", 0.45, 0.10, 0.0),
            ("black_can", 0.50, -0.05, 0.0),
            ("chip_can", 0.62, 0.15, 0.0),
            ("water_bottle", 0.60, -0.15, 0.0),
        )
    )
    obj = truth(plant)["coke_can"]
    h = support_height(
        cloud_from_frame(frame, ~obj, stride=2).points, cloud_from_frame(frame, obj).points, frame.up_base
    )
    # along gravity, the table top lies 0.74 m − the pelvis height from the pelvis (the IMU's up, not the base z)
    assert h == pytest.approx(0.74 - plant.privileged.pelvis_pose()[2, 3], abs=0.002)
