"""The robot's own arms in its depth image are found from the encoders and kept out of the point clouds."""

from __future__ import annotations

import numpy as np

from hero.estimation.camera import CameraExtrinsicBelief
from hero.estimation.self_filter import SelfFilter
from hero.kinematics.fk import Kinematics
from hero.robot import g1
from hero.sim import Plant, PlantConfig, SceneConfig
from hero.sim.camera import HeadCameraMount
from hero.sim.objects import object_of_body


def test_points_on_the_links_are_on_the_robot_and_points_away_are_not():
    kin = Kinematics()
    f = SelfFilter(kin)
    q = g1.default_body_pose()
    palm = kin.T_pelvis_palm(g1.Hand.RIGHT, q)[:3, 3]
    on = f.on_robot(np.array([palm, palm + [0.5, 0.0, 0.0], [1.0, 1.0, 1.0]]), q)
    assert on.tolist() == [True, False, False]


def test_the_pixel_mask_covers_the_hand_in_view_and_nothing_else():
    plant = Plant(PlantConfig(scene=SceneConfig(builders=(HeadCameraMount(),))))
    q = g1.default_body_pose()
    q[g1.BODY_JOINTS.index("right_shoulder_pitch_joint")] = -0.9  # the right hand up in front of the camera
    plant.reset(q)
    frame = capture_frame_with(plant)
    seg = plant.head_camera.segmentation()  # the simulator's truth, for judging the mask
    model = plant.privileged.model
    robot_px = np.isin(
        seg,
        [
            g
            for g in range(model.ngeom)
            if model.geom_bodyid[g] != 0 and object_of_body(model, int(model.geom_bodyid[g])) is None
        ],
    )
    robot_px &= frame.depth > 0
    mask = frame.robot_mask
    assert robot_px.sum() > 1000, "precondition: the hand is in view"
    assert (mask & robot_px).sum() / robot_px.sum() > 0.95  # the arm's pixels are found
    assert (mask & ~robot_px).sum() / max(1, mask.sum()) < 0.05  # and hardly anything else
    plant.close()


def capture_frame_with(plant):
    from hero.tasks.perceive import capture_frame

    return capture_frame(plant, CameraExtrinsicBelief(Kinematics()))
