"""Head camera: D435i intrinsics, the G1 head mount, metric depth, segmentation, extrinsic as a parameter."""

import numpy as np
import pytest
from _perception_scene import rendered, to_world

from hero.errors import InvalidInputError
from hero.geometry import make_pose
from hero.perception.pointcloud import cloud_from_frame
from hero.perception.sim_labels import SceneLabels
from hero.sim.camera import CameraIntrinsics, HeadCamera, HeadCameraConfig, d435i_mount
from hero.sim.objects import body_name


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
    setup, plant, frame = rendered("standard")
    assert frame.rgb.shape == (480, 640, 3) and frame.rgb.dtype == np.uint8 and frame.depth.dtype == np.float32
    table = plant.model.geom("table_0").id
    cloud = cloud_from_frame(frame, frame.segmentation == table)
    p = to_world(plant, cloud.points)
    z = p[:, 2]
    top = z[p[:, 0] > setup.table.edge_x + 0.005]  # the top face (the other table pixels are its front face)
    assert len(top) > 100000
    assert np.abs(top - 0.74).max() < 0.003 and np.median(top) == pytest.approx(0.74, abs=0.001)


def test_segmentation_and_projection_agree_with_the_objects_place():
    setup, plant, frame = rendered("clutter_cans")
    labels = SceneLabels.from_model(plant.model)
    obj = labels.object_image(frame.segmentation)
    K = frame.intrinsics.K
    for p in setup.placements:
        top = np.array([p.x, p.y, p.z + 0.5 * p.spec.height])  # a point inside the object
        T_world_cam = plant.true_pelvis_pose() @ frame.T_base_camera
        pc = np.linalg.inv(T_world_cam) @ np.append(top, 1.0)
        u, v, w = K @ pc[:3]
        i = [o.name for o in labels.objects].index(p.name)
        r, c = int(round(v / w)), int(round(u / w))
        if 0 <= r < 480 and 0 <= c < 640 and (obj == i).any():
            window = obj[max(0, r - 3) : r + 4, max(0, c - 3) : c + 4]
            assert (window == i).any() or not np.isin(window, range(len(labels.objects))).all(), p.name


def test_extrinsic_is_a_parameter():
    setup, plant, frame = rendered("standard")
    shifted = d435i_mount() @ make_pose(None, [0.0, 0.0, -0.05])  # 5 cm back along the optical axis
    with HeadCamera(plant.model) as cam:
        cam.set_mount(shifted)
        f2 = cam.capture(plant.data)
        cam.set_mount(d435i_mount())
    delta = np.linalg.inv(frame.T_base_camera) @ f2.T_base_camera
    assert np.allclose(delta[:3, 3], [0, 0, -0.05], atol=1e-6)
    can = plant.model.body(body_name("coke_can")).id
    px = np.isin(frame.segmentation, np.nonzero(plant.model.geom_bodyid == can)[0])
    px2 = np.isin(f2.segmentation, np.nonzero(plant.model.geom_bodyid == can)[0])
    assert 0 < px2.sum() < px.sum()  # farther away, smaller in the image
    override = make_pose(None, [1.0, 2.0, 3.0])
    with HeadCamera(plant.model) as cam:
        assert np.allclose(cam.capture(plant.data, T_base_camera=override).T_base_camera, override)


def test_scene_without_the_camera_is_refused():
    from hero.sim.plant import Plant

    with pytest.raises(InvalidInputError, match="HeadCameraMount"):
        HeadCamera(Plant().model)
