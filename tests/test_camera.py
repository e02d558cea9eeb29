"""Head camera: D435i intrinsics, the G1 head mount, metric depth, segmentation, the simulated mount as a parameter."""

import numpy as np
import pytest

from _perception_scene import placed, to_world
from hero.errors import InvalidInputError
from hero.geometry import make_pose
from hero.perception.oracle import SceneLabels
from hero.perception.pointcloud import cloud_from_frame
from hero.robot.camera import CameraIntrinsics, d435i_mount
from hero.sim.camera import HeadCamera, HeadCameraConfig
from hero.sim.objects import body_name

CAN = (("coke_can", 0.48, 0.10, 0.0),)
CANS = (
    ("coke_can", 0.45, 0.10, 0.0),
    ("black_can", 0.50, -0.05, 0.0),
    ("chip_can", 0.62, 0.15, 0.0),
    ("water_bottle", 0.60, -0.15, 0.0),
)


def test_d435i_intrinsics_at_640x480():
    k = CameraIntrinsics()
    assert (k.width, k.height, k.fx, k.fy) == (640, 480, 615.0, 615.0)
    assert k.fovx_deg == pytest.approx(54.9, abs=0.1) and k.fovy_deg == pytest.approx(42.6, abs=0.1)
    assert (k.cx, k.cy) == (319.5, 239.5)
    with pytest.raises(InvalidInputError):
        CameraIntrinsics(width=4)


def test_mount_sits_on_the_heads_front_looking_down_at_the_table():
    T = d435i_mount()
    assert 0.03 < T[0, 3] < 0.08 and 0.28 < T[2, 3] < 0.49  # inside the head mesh's front (torso_link frame)
    z = T[:3, 2]  # optical axis: forward and 47.6° down
    assert z[0] > 0 and np.degrees(np.arcsin(-z[2])) == pytest.approx(47.6, abs=0.1)
    assert T[:3, 0] @ [0, -1, 0] == pytest.approx(1.0)  # image x = the robot's right
    with pytest.raises(InvalidInputError, match="rigid"):
        HeadCameraConfig(T_parent_camera=tuple(map(tuple, np.diag([2.0, 1, 1, 1]))))


def test_rendered_depth_backprojects_to_the_table_height():
    setup, plant, frame = placed(CAN)
    assert frame.rgb.shape == (480, 640, 3) and frame.rgb.dtype == np.uint8 and frame.depth.dtype == np.float32
    table = plant.privileged.model.geom("table_0").id
    cloud = cloud_from_frame(frame, plant.head_camera.segmentation() == table)
    p = to_world(plant, cloud.points)
    z = p[:, 2]
    top = z[p[:, 0] > setup.table.edge_x + 0.005]  # the top face (the other table pixels are its front face)
    assert len(top) > 100000
    assert np.abs(top - 0.74).max() < 0.003 and np.median(top) == pytest.approx(0.74, abs=0.001)


def test_segmentation_and_projection_agree_with_the_objects_place():
    setup, plant, frame = placed(CANS)
    labels = SceneLabels.from_model(plant.privileged.model)
    obj = labels.object_image(plant.head_camera.segmentation())
    K = frame.intrinsics.K
    T_world_cam = plant.privileged.pelvis_pose() @ frame.T_base_camera
    for p in setup.placements:
        inside = np.array([p.x, p.y, p.z + 0.5 * p.spec.height, 1.0])  # a point inside the object
        u, v, w = K @ (np.linalg.inv(T_world_cam) @ inside)[:3]
        i = [o.name for o in labels.objects].index(p.name)
        r, c = int(round(v / w)), int(round(u / w))
        assert 0 <= r < 480 and 0 <= c < 640 and (obj[max(0, r - 3) : r + 4, max(0, c - 3) : c + 4] == i).any(), p.name


def test_the_simulated_mount_is_a_parameter():
    setup, plant, frame = placed((("coke_can", 0.47, -0.05, 0.0),))
    cam = plant.head_camera
    can = np.nonzero(plant.privileged.model.geom_bodyid == plant.privileged.model.body(body_name("coke_can")).id)[0]
    seen = np.isin(cam.segmentation(), can).sum()
    T0 = cam.T_base_camera()
    cam.set_mount(d435i_mount() @ make_pose(None, [0.0, 0.0, -0.05]))  # 5 cm back along the optical axis
    try:
        image = cam.capture()
        assert np.allclose((np.linalg.inv(T0) @ cam.T_base_camera())[:3, 3], [0, 0, -0.05], atol=1e-6)
        assert 0 < np.isin(cam.segmentation(), can).sum() < seen  # farther away, smaller in the image
        assert not np.array_equal(image.depth, frame.depth)
    finally:
        cam.set_mount(d435i_mount())
        cam.capture()


def test_scene_without_the_camera_is_refused():
    from hero.sim.plant import Plant

    plant = Plant()
    with pytest.raises(InvalidInputError, match="HeadCameraMount"):
        HeadCamera(plant.privileged.model, plant.privileged.data)
