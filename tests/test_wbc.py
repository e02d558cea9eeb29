"""The whole-body controller on the simulated G1: standing, push recovery, whole-body reaching."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hero.bench.rollout import rollout
from hero.control.ramp import interpolated_reference
from hero.control.tracker import TrackerInput
from hero.control.wbc import WBCConfig, WholeBodyController, residual_twist
from hero.errors import InvalidInputError
from hero.geometry.rotations import matrix_from_rpy
from hero.geometry.se3 import inverse_compose, make_pose, pose_error
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.sim.plant import Plant, PlantConfig, PushConfig


@pytest.fixture(scope="module")
def reach_log(robot, stance, reach_ref):
    return rollout(Plant(), WholeBodyController(robot=robot), reach_ref, len(reach_ref), stance=stance)


def test_residual_twist_recovers_the_palm_offset_in_pelvis_axes():
    ee = make_pose(matrix_from_rpy(0.2, -0.4, 0.9), [0.3, -0.2, 0.1])
    offset = np.array([0.01, -0.02, 0.005])
    T_meas = make_pose(ee[:3, :3], ee[:3, 3] + offset)
    e = residual_twist(inverse_compose(T_meas, ee), ee)
    assert np.allclose(e[:3], offset, atol=1e-12)
    assert np.allclose(e[3:], 0.0, atol=1e-12)


def test_stands_still_for_ten_seconds(robot, stance):
    ref = interpolated_reference(stance, g1.default_body_pose(), 0.0, Hand.RIGHT, duration=0.02, hold=10.0)
    log = rollout(Plant(), WholeBodyController(robot=robot), ref, 500, stance=stance)
    assert not log.fell and log.steps == 500
    p = log.T_world_pelvis[:, :3, 3]
    assert np.max(np.linalg.norm(p - p[0], axis=1)) < 0.01
    for h in Hand:
        assert pose_error(log.T_pelvis_palm[h][-1], log.ee_ref[h][-1])[0] < 0.002


def test_survives_a_50_newton_push(robot, stance):
    ref = interpolated_reference(stance, g1.default_body_pose(), 0.0, Hand.RIGHT, duration=0.02, hold=4.0)
    plant = Plant(PlantConfig(push=PushConfig(force=(50.0, 0.0, 0.0), start=1.0, duration=0.2)))
    log = rollout(plant, WholeBodyController(robot=robot), ref, 200, stance=stance)
    assert not log.fell
    p = log.T_world_pelvis[:, :3, 3]
    assert np.max(p[:, 0] - p[0, 0]) > 0.005  # the push really moved the robot
    assert np.linalg.norm(p[-1] - p[0]) < 0.01  # and it came back


def test_survives_a_backward_push_in_the_middle_of_a_reach(robot, stance, reach_ref):
    plant = Plant(PlantConfig(push=PushConfig(force=(-50.0, 0.0, 0.0), start=1.0, duration=0.2)))
    log = rollout(plant, WholeBodyController(robot=robot), reach_ref, len(reach_ref), stance=stance)
    assert not log.fell and log.steps == len(reach_ref)
    h = Hand.RIGHT
    assert pose_error(log.T_pelvis_palm[h][-1], log.ee_ref[h][-1])[0] < 0.01


def test_rejects_a_wrongly_shaped_observation(robot, reach_ref):
    plant = Plant()
    wbc = WholeBodyController(robot=robot)
    obs = plant.read()
    wbc.reset(obs, plant.privileged.pelvis_pose())
    bad = dataclasses.replace(obs, dq=np.zeros(28))
    with pytest.raises(InvalidInputError, match="obs.dq must have shape"):
        wbc.step(TrackerInput(bad, reach_ref.at(0), {h: np.eye(4) for h in Hand}, plant.privileged.pelvis_pose()))


def test_whole_body_reach_tracks_the_palm_in_pelvis_and_world(reach_log, reach_ref):
    log = reach_log
    assert not log.fell and log.steps == len(reach_ref)
    h = Hand.RIGHT
    dp, dr = pose_error(log.T_pelvis_palm[h][-1], log.ee_ref[h][-1])
    assert dp < 0.005 and np.degrees(dr) < 3.0
    dpw, _ = pose_error(log.T_world_palm[h][-1], log.T_world_palm_expected(h)[-1])
    assert dpw < 0.01
    # it really bent, twisted and squatted
    q_end = log.q[-1]
    assert q_end[14] == pytest.approx(0.3, abs=0.02) and q_end[12] == pytest.approx(-0.3, abs=0.02)
    assert log.T_world_pelvis[-1][2, 3] == pytest.approx(reach_ref.base_height[-1], abs=0.01)


def test_commands_stay_within_limits_and_pass_the_hand_closure(robot, stance, reach_ref):
    plant = Plant()
    wbc = WholeBodyController(robot=robot)
    obs = plant.read()
    wbc.reset(obs, plant.privileged.pelvis_pose())
    ref = reach_ref.at(0)
    q_wild = ref.q_body.copy()
    q_wild[12:] += 5.0  # far beyond every joint limit
    ref = dataclasses.replace(ref, q_body=q_wild)
    stance.set_configuration(np.eye(4), obs.q, obs.q_hands)
    delta = {h: inverse_compose(stance.palm_pose_in_pelvis(h), ref.T_pelvis_palm[h]) for h in Hand}
    cmd = wbc.step(TrackerInput(obs, ref, delta, plant.privileged.pelvis_pose(), hand_closure={Hand.RIGHT: 0.7}))
    assert np.all(cmd.q_target <= robot.body_upper_limits + 1e-12)
    assert np.all(cmd.q_target >= robot.body_lower_limits - 1e-12)
    effort = np.array([m.effort for m in g1.BODY_MOTORS])
    assert np.all(np.isfinite(cmd.tau_ff)) and np.all(np.abs(cmd.tau_ff) <= effort)
    assert cmd.hand_closure == {Hand.LEFT: 0.0, Hand.RIGHT: 0.7}


def test_refuses_nan_inputs(robot, reach_ref):
    plant = Plant()
    wbc = WholeBodyController(robot=robot)
    obs = plant.read()
    wbc.reset(obs, plant.privileged.pelvis_pose())
    ref = reach_ref.at(0)
    delta = {h: np.eye(4) for h in Hand}
    bad_obs = dataclasses.replace(obs, q=np.full(29, np.nan))
    with pytest.raises(InvalidInputError, match="obs.q"):
        wbc.step(TrackerInput(bad_obs, ref, delta, plant.privileged.pelvis_pose()))
    bad_delta = {Hand.LEFT: np.eye(4), Hand.RIGHT: np.full((4, 4), np.nan)}
    with pytest.raises(InvalidInputError, match="delta_ee"):
        wbc.step(TrackerInput(obs, ref, bad_delta, plant.privileged.pelvis_pose()))
    with pytest.raises(InvalidInputError, match="T_heading_pelvis"):
        wbc.step(TrackerInput(obs, ref, delta, np.full((4, 4), np.inf)))


@pytest.mark.parametrize("field,value", [("ee_integral_gain", 2.0), ("damping", 0.0), ("waist_damping", -1.0)])
def test_config_rejects_out_of_range_values(field, value):
    with pytest.raises(InvalidInputError, match=field):
        WBCConfig(**{field: value})


def test_limit_aware_correction_gives_a_blocked_waist_share_to_the_other_joints(robot, reach_ref):
    from hero.control.registry import make_tracker

    plant = Plant()
    obs = plant.read()
    T = plant.privileged.pelvis_pose()
    ref0 = reach_ref.at(0)
    delta = {Hand.RIGHT: make_pose(np.eye(3), [0.03, 0.0, -0.03])}  # the palm should move forward and down
    plain = WholeBodyController(WBCConfig(limit_aware_correction=False), robot=robot)
    plain.reset(obs, T)
    plain.balance.measure(obs, T)
    pitch = g1.BODY_JOINTS.index("waist_pitch_joint") - 12
    dq_free = plain._ee_correction_step(TrackerInput(obs, ref0, delta, T))
    assert abs(dq_free[pitch]) > 1e-4  # unconstrained, the step uses the waist pitch
    # put the reference's waist pitch at the limit the step pushes toward
    q_body = ref0.q_body.copy()
    q_body[12 + pitch] = (plain._hi if dq_free[pitch] > 0 else plain._lo)[12 + pitch]
    inp = TrackerInput(obs, dataclasses.replace(ref0, q_body=q_body), delta, T)
    aware = WholeBodyController(WBCConfig(limit_aware_correction=True), robot=robot)
    aware.reset(obs, T)
    aware.balance.measure(obs, T)
    dq_plain, dq_aware = plain._ee_correction_step(inp), aware._ee_correction_step(inp)
    np.testing.assert_allclose(dq_plain, dq_free)  # off (`wbc_plain`), the limit is not looked at
    assert dq_aware[pitch] == 0.0
    # what the anti-windup leaves of the plain step reduces the residual less than the limit-aware step
    J = plain.stance.palm_jacobian(Hand.RIGHT)
    J[3:] *= plain.cfg.ee_rotation_weight
    e = residual_twist(delta[Hand.RIGHT], ref0.T_pelvis_palm[Hand.RIGHT])
    e[3:] *= plain.cfg.ee_rotation_weight
    clipped = dq_plain.copy()
    clipped[pitch] = 0.0
    assert np.linalg.norm(e + J @ dq_aware) < np.linalg.norm(e + J @ clipped)
    assert make_tracker("wbc").cfg.limit_aware_correction and not make_tracker("wbc_plain").cfg.limit_aware_correction
