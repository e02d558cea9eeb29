"""The shared balance layer: planted-feet kinematics, leg IK, CoM balance, contact wrench distribution."""

from __future__ import annotations

import numpy as np
import pytest

from hero.control.balance import GRAVITY, BalanceConfig, BalanceLayer
from hero.control.contact import ContactConfig, ContactWrenchSolver
from hero.control.stance import StanceModel, flat_sole_poses
from hero.errors import InvalidInputError
from hero.geometry.rotations import matrix_from_rpy
from hero.geometry.se3 import make_pose, pose_error
from hero.planning.trajectory import ReferencePoint
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.sim.plant import Plant


def _standing(stance: StanceModel) -> dict[Hand, np.ndarray]:
    q0 = g1.default_body_pose()
    T0 = np.eye(4)
    T0[:3, 3] = stance.robot.standing_qpos(q0)[:3]
    stance.set_configuration(T0, q0)
    return flat_sole_poses(stance)


def test_standing_soles_are_flat_on_the_floor(stance):
    soles = _standing(stance)
    for h in Hand:
        assert soles[h][2, 3] == 0.0
        assert np.allclose(soles[h][:3, :3], np.eye(3), atol=1e-9)
    assert soles[Hand.LEFT][1, 3] > 0.05 > -0.05 > soles[Hand.RIGHT][1, 3]


def test_leg_ik_puts_soles_back_on_their_poses_for_a_lowered_tilted_pelvis(stance):
    soles = _standing(stance)
    T = make_pose(matrix_from_rpy(0.02, 0.05, 0.1), [-0.05, 0.01, 0.62])
    q, worst = stance.solve_legs(T, soles, g1.default_body_pose())
    assert worst < 1e-7
    stance.set_configuration(T, q)
    for h in Hand:
        dp, dr = pose_error(stance.sole_pose(h), soles[h])
        assert dp < 1e-4 and dr < 1e-3
    assert np.all(q >= stance.lower - 1e-12) and np.all(q <= stance.upper + 1e-12)
    assert np.allclose(q[12:], g1.default_body_pose()[12:])  # the upper body is left alone


def test_leg_ik_from_straight_knees_bends_them_instead_of_swinging_the_hips(stance):
    """A robot standing tall with hyperextended knees (measured slightly past the joint limit) is asked to
    lower its pelvis by 1 cm: the legs must bend at the knees, not jump to another IK branch."""
    soles = _standing(stance)
    T_tall, q_tall = stance.balanced_pelvis_pose(g1.default_body_pose(), 0.80, soles)  # as high as legs go
    knees = [g1.BODY_JOINTS.index(f"{h.value}_knee_joint") for h in Hand]
    q_tall[knees] = stance.lower[knees] - 0.003
    T_low = T_tall.copy()
    T_low[2, 3] -= 0.01
    q_low, worst = stance.solve_legs(T_low, soles, q_tall)
    assert worst < 1e-7
    assert np.all(q_low[knees] > 0.0)
    assert np.abs(q_low[:12] - q_tall[:12]).max() < 0.5


def test_balanced_pelvis_pose_centres_the_com_over_the_feet(stance):
    soles = _standing(stance)
    q = g1.default_body_pose()
    q[14] = 0.4  # waist pitch forward: the pelvis must move back
    T, q_full = stance.balanced_pelvis_pose(q, 0.68, soles)
    stance.set_configuration(T, q_full)
    centre = np.mean([soles[h][:2, 3] for h in Hand], axis=0)
    assert np.linalg.norm(stance.com()[:2] - centre) < 1e-4
    assert T[2, 3] == pytest.approx(0.68)
    assert T[0, 3] < centre[0] - 0.05  # pelvis behind the feet to carry the leaning torso


def test_contact_solver_splits_the_weight_and_keeps_the_cop_inside_the_feet(stance):
    soles = _standing(stance)
    solver = ContactWrenchSolver()
    centre = np.mean([soles[h][:3, 3] for h in Hand], axis=0) + [0, 0, 0.67]
    weight = np.array([0, 0, stance.mass * GRAVITY, 0, 0, 0])
    w = solver.solve(weight, centre, soles)
    assert solver.last_exitflag == 1
    assert w[Hand.LEFT][2] == pytest.approx(w[Hand.RIGHT][2], rel=1e-3)
    assert w[Hand.LEFT][2] + w[Hand.RIGHT][2] == pytest.approx(weight[2], rel=1e-3)
    # demand a CoP far beyond the toes: the answer saturates at the foot edge instead of failing
    cfg = ContactConfig()
    ahead = centre + [0.3, 0, 0]
    w = solver.solve(weight, ahead, soles)
    X = cfg.half_length * (1 - cfg.cop_margin)
    for h in Hand:
        f, m = w[h][:3], w[h][3:]
        assert f[2] >= cfg.min_normal_force - 1e-6
        assert abs(m[1]) <= X * f[2] + 1e-6
        assert np.hypot(f[0], f[1]) <= cfg.friction * f[2] + 1e-6


def test_balance_layer_holds_the_weight_of_a_still_robot(robot):
    plant = Plant()
    obs = plant.read()
    layer = BalanceLayer(robot=robot)
    layer.reset(obs, plant.privileged.pelvis_pose())
    q0 = g1.default_body_pose()
    stance = layer.stance
    T_ref, q_ref = stance.balanced_pelvis_pose(q0, plant.privileged.pelvis_pose()[2, 3], layer.soles)
    ref = ReferencePoint(q_ref, np.zeros(29), float(T_ref[2, 3]), {}, T_ref)
    out = layer.step(obs, ref, plant.privileged.pelvis_pose(), q0[12:])
    fz = sum(out.foot_wrenches[h][2] for h in Hand)
    assert fz == pytest.approx(stance.mass * GRAVITY, rel=0.05)
    # standing with flat soles puts the CoM a few millimetres ahead of the support centre, where the goal is
    assert np.linalg.norm(out.com[:2] - out.com_target[:2]) < 0.008
    assert np.linalg.norm(out.com_velocity) < 1e-6
    est = out.T_heading_pelvis_estimate
    assert np.linalg.norm(est[:3, 3] - plant.privileged.pelvis_pose()[:3, 3]) < 2e-3
    effort = np.array([m.effort for m in g1.BODY_MOTORS])
    assert np.all(np.abs(out.tau_gravity) <= effort)
    assert abs(out.tau_gravity[3]) > 1.0  # knees carry load: the feed-forward is not trivially zero


def test_reset_without_estimate_centres_flat_soles_on_the_origin_for_a_tilted_pelvis(robot):
    plant = Plant()
    obs = plant.read()
    tilt = np.array([np.cos(0.1), 0.0, np.sin(0.1), 0.0])  # pelvis pitched 0.2 rad, as after a bend
    obs = type(obs)(time=obs.time, q=obs.q, dq=obs.dq, q_hands=obs.q_hands, quat_imu=tilt, gyro=obs.gyro)
    layer = BalanceLayer(robot=robot)
    layer.reset(obs)
    ankles = [layer.stance.data.xpos[layer.robot.foot_body[h]] for h in Hand]  # the heading origin lies between them
    assert np.allclose(np.mean(ankles, axis=0)[:2], 0.0, atol=1e-9)
    for h in Hand:
        assert layer.soles[h][2, 3] == 0.0 and np.allclose(layer.soles[h][:3, :3], np.eye(3), atol=1e-9)


def test_measured_com_matches_the_plant(robot):
    plant = Plant()
    obs = plant.read()
    layer = BalanceLayer(robot=robot)
    layer.reset(obs, plant.privileged.pelvis_pose())
    m = layer.measure(obs, plant.privileged.pelvis_pose())
    true_com = plant.privileged.data.subtree_com[plant.privileged.robot.pelvis_body]
    assert np.linalg.norm(m.com - true_com) < 2e-3
    assert np.linalg.norm(m.T_heading_pelvis[:3, 3] - plant.privileged.pelvis_pose()[:3, 3]) < 2e-3


def test_com_goal_stays_near_the_support_centre_for_an_unbalanced_reference(robot):
    plant = Plant()
    obs = plant.read()
    layer = BalanceLayer(robot=robot)
    layer.reset(obs, plant.privileged.pelvis_pose())
    T_ref = plant.privileged.pelvis_pose()
    T_ref[0, 3] -= 0.06  # the reference pelvis 6 cm back: its CoM far behind the support centre
    ref = ReferencePoint(np.array(obs.q), np.zeros(29), float(T_ref[2, 3]), {}, T_ref)
    shifts = []
    for _ in range(5):
        out = layer.step(obs, ref, plant.privileged.pelvis_pose(), obs.q[12:])
        shifts.append(out.pelvis_shift[0])
    centre = layer.support_center()
    assert abs(out.com_target[0] - centre[0]) <= layer.cfg.com_box_x + 1e-9
    assert shifts[-1] > 0.03  # the legs' pelvis target moves forward to carry the CoM over the feet
    assert abs(shifts[-1] - shifts[-2]) < abs(shifts[1] - shifts[0])  # and settles


def test_balance_layer_refuses_to_step_before_reset(robot):
    layer = BalanceLayer(robot=robot)
    plant_obs = Plant().read()
    ref = ReferencePoint(g1.default_body_pose(), np.zeros(29), 0.75, {}, np.eye(4))
    with pytest.raises(InvalidInputError, match="reset"):
        layer.step(plant_obs, ref, np.eye(4), g1.default_body_pose()[12:])


@pytest.mark.parametrize(
    "make",
    [
        lambda: BalanceConfig(com_kp=-1.0),
        lambda: BalanceConfig(support_margin=0.5),
        lambda: ContactConfig(friction=0.0),
        lambda: ContactConfig(cop_margin=1.0),
        lambda: BalanceLayer(control_dt=0.0),
    ],
)
def test_configs_reject_out_of_range_values(make):
    with pytest.raises(InvalidInputError, match="must lie in"):
        make()
