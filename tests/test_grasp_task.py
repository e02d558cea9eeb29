"""One grasp episode end to end in simulation, the failure classification before motion, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hero.cli.main import main
from hero.errors import InvalidInputError
from hero.sim.grasp_scenes import GraspSetup
from hero.sim.objects import ObjectPlacement
from hero.sim.scene import TableConfig
from hero.tasks.grasp import FAILURES, GraspConfig, GraspEpisode


@pytest.fixture(scope="module")
def coke_trial():
    episode = GraspEpisode(GraspConfig(scene="standard", object="coke_can", seed=0))
    z0 = episode.object_pose()[2, 3]
    result, log, perception, frame = episode.run()
    return episode, z0, result, log, perception


def test_the_coke_can_is_picked_up_and_held(coke_trial):
    episode, z0, result, log, perception = coke_trial
    assert result.success, result.failure_detail
    assert result.failure_reason is None
    assert result.detected == "coke_can" and result.hand in ("left", "right")
    # the simulator's object really is up, and the hold lasted over 2 s with the object above 5 cm
    assert episode.object_pose()[2, 3] - z0 >= 0.05
    hold = np.array(log.phase) == 5
    assert hold.sum() * episode.plant.control_dt > 2.0
    lift = np.array(log.object_world)[hold, 2] - z0
    assert lift[-1] >= 0.05 and lift.min() > 0.03  # up, and never dropped back towards the table
    assert result.hold_in_hand_fraction == 1.0  # touching the hand at every step of the hold
    # the hand closed only once the palm was within δ of the grasp (the trigger), as the true pose confirms
    assert result.translation_error_cm is not None and result.translation_error_cm <= 100 * 0.015 + 0.5
    assert perception.perception_time < 5.0
    assert not result.fell
    # the can stopped the fingers: the closing held a squeeze past contact instead of the full preset
    closing = np.array(log.closure)[np.array(log.phase) == 3]
    assert 0.2 < closing[-1] < perception.dex3.closure


def test_the_loaded_hand_is_not_replanned_once_it_has_settled_on_the_lift(coke_trial):
    """The grasp loop skips due replans while the settled palm is within δ (LoopConfig.replan_only_beyond): the
    paper's schedule replanned at the end of the lift reference (t ≈ 7.5 s) under the loaded hand."""
    episode, z0, result, log, perception = coke_trial
    assert episode.cfg.loop.replan_only_beyond == pytest.approx(episode.cfg.loop.grasp_threshold)
    assert episode.loop.events.replans == []  # the events of the last goal: the lift


def test_a_query_that_matches_nothing_is_refused_before_any_motion():
    episode = GraspEpisode(GraspConfig(scene="standard", query="purple giraffe", seed=0))
    q0 = episode.plant.read().q.copy()
    result, log, perception, _ = episode.run()
    assert not result.success and result.failure_reason == "no_match"
    assert perception is None and log.time == []
    assert episode.plant.time == 0.0
    np.testing.assert_array_equal(episode.plant.read().q, q0)


def test_an_object_out_of_reach_is_reported_before_any_motion():
    table = TableConfig(height=0.74, edge_x=0.30, depth=1.0)
    far = GraspSetup("far", "coke can", "coke_can", table, (ObjectPlacement("coke_can", 0.80, -0.30, 0.74),))
    episode = GraspEpisode(GraspConfig(seed=0), setup=far)
    result, log, perception, _ = episode.run()
    assert result.failure_reason == "unreachable" and "did not move" in result.failure_detail, result.failure_detail
    assert perception is not None and perception.detection.label == "coke_can"  # it was seen
    assert log.time == [] and episode.plant.time == 0.0


def test_config_and_scene_errors_are_clear():
    with pytest.raises(InvalidInputError, match="valid scenes"):
        GraspEpisode(GraspConfig(scene="moon_base"))
    with pytest.raises(InvalidInputError, match="lift height"):
        GraspConfig(lift_height=1.0)
    with pytest.raises(InvalidInputError):
        GraspConfig(query="   ")
    with pytest.raises(InvalidInputError, match="stall trigger distance"):
        GraspConfig(stall_trigger_distance=0.01)  # inside δ: the paper's trigger would fire first
    assert set(FAILURES) >= {"no_match", "no_grasp", "unreachable", "slipped", "knocked_over", "robot_fell"}


def test_cli_grasp_refuses_bad_input_with_exit_2(capsys, tmp_path):
    assert main(["grasp", "--scene", "nowhere", "--out", str(tmp_path)]) == 2
    assert "valid scenes" in capsys.readouterr().err
    assert main(["grasp", "red apple", "--table-height", "5", "--out", str(tmp_path)]) == 2


def test_cli_grasp_reports_no_match_with_a_non_zero_exit(capsys, tmp_path):
    assert main(["grasp", "purple giraffe", "--out", str(tmp_path)]) == 3
    err = capsys.readouterr().err
    assert "no_match" in err and "purple giraffe" in err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["success"] is False and summary["failure_reason"] == "no_match"
    assert (tmp_path / "camera.png").exists()


def test_cli_scenes_lists_scenes_and_objects(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    assert "clutter_cans" in out and "coke_can" in out and "office_kitchen" in out


def _perceive_and_choose(cfg: GraspConfig):
    """Perception from the first frame and the execution's feasible-grasp choice, before anything moves."""
    from hero.robot.g1 import Hand
    from hero.sim.camera import HeadCamera

    episode = GraspEpisode(cfg)
    with HeadCamera(episode.plant.model, episode.camera_cfg) as camera:
        frame = episode.capture(camera)
    obs = episode.plant.read()
    palms = {h: episode.kinematics.T_pelvis_palm(h, obs.q)[:3, 3] for h in Hand}
    perception = episode.pipeline.run(frame, episode.query, palm_positions_base=palms)
    episode.loop.odometry.reset(obs)
    return perception, episode._feasible_grasp(perception, palms, obs, episode.loop.odometry.T_heading_pelvis(obs))


def test_a_grasp_near_the_table_is_approached_more_steeply_instead_of_raised():
    # the green apple of office_kitchenette seed 1 (bench): the selected level grasp would put the hand inside
    # the table's clearance; 15° steeper, the same contacts clear it, where raising moved them above the equator
    perception, choice = _perceive_and_choose(GraspConfig(scene="office_kitchenette", seed=1))
    dex3, T_grasp, T_pre, raised, pitch, tried = choice
    assert pitch > 0 and raised == 0.0
    level = perception.dex3.grasp
    assert np.allclose(dex3.grasp.position, level.position) and np.allclose(dex3.grasp.closing_axis, level.closing_axis)
    up = perception.geometry.up
    assert dex3.grasp.approach @ up < level.approach @ up - 0.2  # steeper, about 15°


def test_a_wide_plush_toy_that_creeps_in_the_hand_is_followed_and_held():
    """The toy dog of office_lounge seed 2 (bench) stops the fingers early; under the lift's load it creeps
    along the palm and the fingers close on. The closing command follows them (control.fingers follow_lag)
    and the dog is still held after the hold (with a 0.2 squeeze it turned out of the hand)."""
    episode = GraspEpisode(GraspConfig(scene="office_lounge", seed=2))
    result, log, perception, _ = episode.run()
    assert result.success, result.failure_detail
    phase, closure = np.array(log.phase), np.array(log.closure)
    closed = closure[phase == 3][-1]
    assert closed < episode.cfg.fingers.follow_below + episode.cfg.fingers.squeeze  # an early stop
    assert closure[phase == 5][-1] > closed + 0.05  # the command followed the fingers while held


def test_the_other_hand_is_tried_when_no_grasp_is_reachable_with_the_first(monkeypatch):
    """Spam on the 0.87 m kitchen table (bench office_kitchen seed 2), with the IK's shoulder bound off (the
    bound finds the left hand a solution): the object's side picks the left hand, whose pre-grasps all
    collide; the right hand's grasp is reachable and lifts it (before the fallback: unreachable)."""
    import hero.tasks.grasp as grasp_task

    monkeypatch.setattr(grasp_task, "GRASP_SHOULDER_ABDUCTION", None)
    result, _, perception, _ = GraspEpisode(GraspConfig(scene="office_kitchen", seed=2)).run()
    assert perception.dex3.hand.value == "left"
    assert result.success and result.hand == "right", result.failure_detail


def test_the_light_wide_bottle_is_held_with_the_grasp_contact_model(monkeypatch):
    """The 80 g, 9.5 cm olive-oil bottle (bench standard seed 1): held through the hold with the grasp
    scenes' elliptic cone and impratio; with MuJoCo's default pyramidal cone and impratio 1 the friction is
    as soft as the contact and the same grasp creeps out of the fingers while lifting."""
    import hero.sim.grasp_scenes as grasp_scenes

    cfg = GraspConfig(scene="standard", object="olive_oil_bottle", seed=1)
    held, _, _, _ = GraspEpisode(cfg).run()
    assert held.success, held.failure_detail
    monkeypatch.setattr(grasp_scenes, "GRASP_FRICTION_CONE", "pyramidal")
    monkeypatch.setattr(grasp_scenes, "GRASP_IMPRATIO", 1.0)
    soft, _, _, _ = GraspEpisode(cfg).run()
    assert soft.failure_reason == "slipped"


def test_without_a_reachable_pre_grasp_the_grasp_is_approached_directly(monkeypatch):
    """The red apple of clutter_fruit seed 1 (bench), with the IK's shoulder bound off: no ranked grasp of
    either hand has a collision-free pre-grasp, so the grasps are tried again without one
    (DIRECT_APPROACH_FALLBACK). With the bound its pre-grasp is reachable (bench: now lifted)."""
    import hero.tasks.grasp as grasp_task

    monkeypatch.setattr(grasp_task, "GRASP_SHOULDER_ABDUCTION", None)
    perception, choice = _perceive_and_choose(GraspConfig(scene="clutter_fruit", seed=1))
    assert perception.dex3.pregrasp_required
    assert not isinstance(choice, str), choice
    dex3, T_grasp, T_pre, *_ = choice
    assert not dex3.pregrasp_required


def test_an_approach_stalled_against_the_object_triggers_the_grasp():
    """The standing purple book of building_den seed 3 (held-out bench seed): a finger comes to rest on the
    book 2.8 cm short of the grasp, so the δ trigger never fires; the stall trigger closes the hand there
    and the book is lifted (before: not reached)."""
    result, _, _, _ = GraspEpisode(GraspConfig(scene="building_den", seed=3)).run()
    assert result.grasp_trigger == "stall"
    assert result.success, result.failure_detail
    plain, _, _, _ = GraspEpisode(GraspConfig(scene="building_den", seed=3, stall_trigger_distance=None)).run()
    assert plain.failure_reason == "not_reached"


def test_the_way_to_the_pre_grasp_avoids_the_object_as_perception_sees_it(monkeypatch):
    """The toy helicopter of robotics_lab seed 3 (held-out bench seed): its 39 cm rotor spans the way to the
    pre-grasp; planned against the table alone, the hand came to rest on the rotor 5 cm above the pre-grasp
    and never reached the grasp. With the perceived object's columns in the pre-grasp planner's world it is
    lifted. (The IK's shoulder bound is off here: with it, the arm takes another way that also clears the
    rotor.)"""
    import hero.tasks.grasp as grasp_task

    monkeypatch.setattr(grasp_task, "GRASP_SHOULDER_ABDUCTION", None)
    result, _, _, _ = GraspEpisode(GraspConfig(scene="robotics_lab", seed=3)).run()
    assert result.success, result.failure_detail
    monkeypatch.setattr(grasp_task, "PREGRASP_AVOIDS_OBJECT", False)
    blind, _, _, _ = GraspEpisode(GraspConfig(scene="robotics_lab", seed=3)).run()
    assert blind.failure_reason == "not_reached"


def test_the_perceived_object_is_kept_clear_by_a_margin_on_the_way_to_the_pre_grasp(monkeypatch):
    """The standing purple book of building_den seed 1 (bench seed), grasped from above: planned 2 mm over
    the book's top (the hand's obstacle clearance), a tracked middle finger caught it on the way to the
    pre-grasp and toppled it. With the object's columns grown by OBJECT_COLUMN_MARGIN it is lifted."""
    import hero.tasks.grasp as grasp_task

    result, _, _, _ = GraspEpisode(GraspConfig(scene="building_den", seed=1)).run()
    assert result.success, result.failure_detail
    monkeypatch.setattr(grasp_task, "OBJECT_COLUMN_MARGIN", 0.0)
    tight, _, _, _ = GraspEpisode(GraspConfig(scene="building_den", seed=1)).run()
    assert tight.failure_reason == "knocked_over"
