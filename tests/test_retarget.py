"""Dex-3 retargeting (paper §4, appendix "Grasp Retargeting"): 45° about z for thumb opposition, the jaw
orientation nearer the neutral palm, yaw clipped at 70°, grasp point at the hand's grasp centre, pre-grasp."""

import math

import mujoco
import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.geometry import rotation_angle
from hero.perception.grasp_proposer import Grasp
from hero.perception.retarget import RetargetConfig, palm_yaw, retarget_to_dex3
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.model import RobotModel


def side_grasp(yaw_deg=0.0, closing_sign=1.0, position=(0.45, -0.15, 0.06)):
    """A level grasp approaching along yaw (deg), closing horizontally."""
    y = math.radians(yaw_deg)
    a = np.array([math.cos(y), math.sin(y), 0.0])
    c = closing_sign * np.array([-math.sin(y), math.cos(y), 0.0])
    T = np.eye(4)
    T[:3, :3] = np.c_[a, c, np.cross(a, c)]
    T[:3, 3] = position
    return Grasp(T, 0.06, 0.8)


@pytest.mark.parametrize("hand", list(Hand))
def test_rotation_is_45_degrees_about_the_grippers_z(hand):
    g = side_grasp()
    d = retarget_to_dex3(g, hand, None)
    R, Rg = d.T_base_palm[:3, :3], g.T_base_grasp[:3, :3]
    assert abs(R[:, 2] @ Rg[:, 2]) == pytest.approx(1.0)  # about z (either jaw orientation)
    assert math.degrees(math.acos(R[:, 0] @ Rg[:, 0])) == pytest.approx(45.0)
    # the palm normal side (+y right, −y left) turns towards the object: the object is in front of the palm
    normal = R[:, 1] * (1 if hand is Hand.RIGHT else -1)
    assert normal @ g.approach > 0.5


def _thumb_to_fingers_in_palm(hand):
    model = RobotModel.load().model
    r = RobotModel(model)
    data = mujoco.MjData(model)
    data.qpos[:] = r.standing_qpos()
    data.qpos[r.hands[hand].qpos] = g1.hand_pose(hand, 0.5)
    mujoco.mj_kinematics(model, data)
    site = r.palm_site[hand]
    Rp, pp = data.site_xmat[site].reshape(3, 3), data.site_xpos[site]

    def tip(body):
        return (data.xpos[model.body(body).id] - pp) @ Rp

    thumb = tip(f"{hand.value}_hand_thumb_2_link")
    fingers = (tip(f"{hand.value}_hand_index_1_link") + tip(f"{hand.value}_hand_middle_1_link")) / 2
    return thumb, fingers


@pytest.mark.parametrize("hand", list(Hand))
def test_thumb_opposes_the_fingers_along_the_jaws_closing_axis(hand):
    thumb, fingers = _thumb_to_fingers_in_palm(hand)
    g = side_grasp()
    d = retarget_to_dex3(g, hand, None)
    opposition = d.T_base_palm[:3, :3] @ (fingers - thumb)
    ang = math.degrees(math.acos(abs(opposition @ g.closing_axis) / np.linalg.norm(opposition)))
    assert ang < 25.0  # the Dex-3's pinch line lies along the parallel jaw's closing axis
    centre = (thumb + fingers) / 2  # the configured grasp centre sits between thumb and finger pads
    assert np.linalg.norm(centre[:2] - RetargetConfig().grasp_centre(hand)[:2]) < 0.03


def test_of_the_two_jaw_orientations_the_one_nearer_neutral_is_kept():
    a = retarget_to_dex3(side_grasp(closing_sign=1.0), Hand.RIGHT, None)
    b = retarget_to_dex3(side_grasp(closing_sign=-1.0), Hand.RIGHT, None)
    assert np.allclose(a.T_base_palm, b.T_base_palm)
    assert rotation_angle(a.T_base_palm[:3, :3]) <= math.radians(60)


def test_yaw_is_clipped_to_70_degrees_and_the_grasp_point_kept():
    g = side_grasp(yaw_deg=-80.0)  # approaching from the left, to the right
    d = retarget_to_dex3(g, Hand.RIGHT, None)
    assert (
        d.yaw_clipped
        and abs(d.yaw_deg) == pytest.approx(70.0)
        and abs(math.degrees(palm_yaw(d.T_base_palm[:3, :3]))) == pytest.approx(70.0)
    )
    centre = d.T_base_palm[:3, :3] @ RetargetConfig().grasp_centre(Hand.RIGHT) + d.T_base_palm[:3, 3]
    assert np.allclose(centre, g.position)
    free = retarget_to_dex3(side_grasp(yaw_deg=20.0), Hand.RIGHT, None)
    assert not free.yaw_clipped and abs(free.yaw_deg) <= 70.0


def test_pregrasp_backs_off_along_the_approach_and_is_required_only_off_axis():
    g = side_grasp()
    d = retarget_to_dex3(g, Hand.RIGHT, None)
    assert np.allclose(d.T_base_palm[:3, 3] - d.T_base_pregrasp[:3, 3], 0.10 * g.approach)
    assert np.allclose(d.T_base_pregrasp[:3, :3], d.T_base_palm[:3, :3])
    cfg = RetargetConfig(pregrasp_angle_deg=30.0)
    behind = d.T_base_palm[:3, 3] - 0.3 * g.approach + np.array([0.0, 0.0, 0.05])  # about 10° off the approach
    assert not retarget_to_dex3(g, Hand.RIGHT, behind, cfg).pregrasp_required
    beside = d.T_base_palm[:3, 3] + np.array([0.0, -0.3, 0.0])  # coming from the side: would sweep through
    assert retarget_to_dex3(g, Hand.RIGHT, beside, cfg).pregrasp_required
    # the default visits the pre-grasp whenever the hand is not already on the approach line
    assert retarget_to_dex3(g, Hand.RIGHT, behind).pregrasp_required
    assert d.closure == RetargetConfig().closure and 0.0 < d.closure <= 1.0


def test_bad_config():
    with pytest.raises(InvalidInputError):
        RetargetConfig(yaw_limit_deg=-1)
    with pytest.raises(InvalidInputError):
        RetargetConfig(closure=2.0)
