"""The paper's PD baseline (§5.2): balances with the shared lower body, its arms sag without compensation."""

from __future__ import annotations

import numpy as np
import pytest

from hero.bench.rollout import rollout
from hero.control.pd import PDTracker
from hero.control.tracker import TrackerInput
from hero.control.wbc import WholeBodyController
from hero.errors import InvalidInputError
from hero.geometry.se3 import inverse_compose, pose_error
from hero.robot.g1 import Hand
from hero.sim.plant import Plant


def test_pd_balances_but_its_palm_error_is_far_larger_than_wbc(robot, stance, reach_ref):
    plant = Plant()
    pd_log = rollout(plant, PDTracker(robot=robot), reach_ref, len(reach_ref), stance=stance)
    plant.reset()
    wbc_log = rollout(plant, WholeBodyController(robot=robot), reach_ref, len(reach_ref), stance=stance)
    assert not pd_log.fell and pd_log.steps == len(reach_ref)
    h = Hand.RIGHT
    pd_err = pose_error(pd_log.T_pelvis_palm[h][-1], pd_log.ee_ref[h][-1])[0]
    wbc_err = pose_error(wbc_log.T_pelvis_palm[h][-1], wbc_log.ee_ref[h][-1])[0]
    assert pd_err > 0.03 and pd_err > 5 * wbc_err
    # the arm sags: the palm ends below where the reference puts it
    assert pd_log.T_world_palm[h][-1][2, 3] < pd_log.T_world_palm_expected(h)[-1][2, 3] - 0.02
    # the shared lower body still brings the pelvis to the reference height
    assert pd_log.T_world_pelvis[-1][2, 3] == pytest.approx(reach_ref.base_height[-1], abs=0.01)


def test_pd_sends_the_reference_joints_with_no_upper_feed_forward(robot, stance, reach_ref):
    plant = Plant()
    pd = PDTracker(robot=robot)
    obs = plant.read()
    pd.reset(obs, plant.privileged.pelvis_pose())
    ref = reach_ref.at(120)
    stance.set_configuration(np.eye(4), obs.q, obs.q_hands)
    delta = {h: inverse_compose(stance.palm_pose_in_pelvis(h), ref.T_pelvis_palm[h]) for h in Hand}
    cmd = pd.step(TrackerInput(obs, ref, delta, plant.privileged.pelvis_pose()))
    assert np.allclose(cmd.q_target[12:], ref.q_upper)
    assert np.all(cmd.tau_ff[12:] == 0.0) and np.all(cmd.dq_target[12:] == 0.0)
    assert np.any(np.abs(cmd.tau_ff[:12]) > 1.0)  # the legs do get the contact-aware feed-forward


def test_pd_refuses_nan_inputs(robot, reach_ref):
    plant = Plant()
    pd = PDTracker(robot=robot)
    obs = plant.read()
    pd.reset(obs, plant.privileged.pelvis_pose())
    import dataclasses

    bad = dataclasses.replace(reach_ref.at(0), base_height=float("nan"))
    with pytest.raises(InvalidInputError, match="base_height"):
        pd.step(TrackerInput(obs, bad, {h: np.eye(4) for h in Hand}, plant.privileged.pelvis_pose()))
