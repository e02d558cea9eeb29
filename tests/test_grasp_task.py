"""The grasp episode: its stages, what it refuses before motion, the world it plans in (from depth), visual
replanning for a moving object, a whole grasp, and bad input.

Tests about how a grasp is executed run with ``--perception oracle`` so that they do not depend on what the
recogniser sees; the default chain is tested end to end by the coke-can trial.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hero.cli.main import main
from hero.errors import InvalidInputError
from hero.sim.grasp_scenes import GraspSetup
from hero.sim.objects import ObjectPlacement
from hero.sim.scene import TableConfig
from hero.tasks.grasp import FAILURES, PHASES, GraspConfig, GraspEpisode, GraspResult, GraspStrategy
from hero.tasks.perceive import PerceptionChoice

ORACLE = PerceptionChoice("oracle")


def _result(ep: GraspEpisode) -> GraspResult:
    return GraspResult(scene=ep.setup.name, query=ep.query, target=ep.setup.target)


@pytest.fixture(scope="module")
def coke_trial():
    episode = GraspEpisode(GraspConfig(scene="standard", object="coke_can", seed=0))
    z0 = episode.judge.object_pose()[2, 3]
    result, log, perception, frame = episode.run()
    yield episode, z0, result, log, perception
    episode.plant.close()


def test_the_coke_can_is_picked_up_and_held(coke_trial):
    episode, z0, result, log, perception = coke_trial
    assert result.success, result.failure_detail
    assert result.failure_reason is None and result.detected_target
    assert result.perception == episode.cfg.perception.label and result.odometry == "leg_fk"
    # the simulator's object really is up, and the hold lasted over 2 s with the object above 5 cm
    assert episode.judge.object_pose()[2, 3] - z0 >= 0.05
    hold = np.array(log.phase) == 5
    assert hold.sum() * episode.plant.control_dt > 2.0
    lift = np.array(log.object_world)[hold, 2] - z0
    assert lift[-1] >= 0.05 and lift.min() > 0.03  # up, and never dropped back towards the table
    assert result.hold_in_hand_fraction == 1.0  # touching the hand at every step of the hold
    # the hand closed only once the palm was near the grasp (the trigger), as the true pose confirms
    assert result.translation_error_cm is not None and result.translation_error_cm <= 3.0
    assert not result.fell
    # the can stopped the fingers: the closing held a squeeze past contact instead of the full preset
    closing = np.array(log.closure)[np.array(log.phase) == 3]
    assert 0.2 < closing[-1] < perception.dex3.closure


def test_the_loaded_hand_is_not_replanned_once_it_has_settled_on_the_lift(coke_trial):
    """The grasp loop skips due replans while the settled palm is within δ (LoopConfig.replan_only_beyond)."""
    episode, *_ = coke_trial
    assert episode.cfg.loop.replan_only_beyond == pytest.approx(episode.cfg.loop.grasp_threshold)
    assert episode.loop.events.replans == []  # the events of the last goal: the lift


def test_the_world_the_planners_see_comes_from_depth():
    """After the first look, the reach planner's only obstacle is the table fitted to the depth image (within a
    centimetre or two of the scene's), and the way to the pre-grasp also avoids the object's perceived points."""
    ep = GraspEpisode(GraspConfig(scene="standard", object="chip_can", seed=1, perception=ORACLE))
    perceived = ep.perceive(_result(ep))
    assert ep.plant.time == 0.0  # nothing moved
    ((centre, half),) = ep.reach_planner.world.obstacles
    table = ep.setup.table  # the scene's truth, for judging the fit
    assert abs(centre[2] + half[2] - table.height) < 0.01 and abs(centre[2] - half[2]) < 1e-9  # top, floor
    assert abs(centre[0] - half[0] - table.edge_x) < 0.02
    columns = ep.pregrasp_planner.world.obstacles[1:]
    assert columns, "the object's columns are obstacles on the way to the pre-grasp"
    T = perceived.T_heading_pelvis
    pts = perceived.result.object_cloud.points @ T[:3, :3].T + T[:3, 3]
    pts = pts[pts[:, 2] > table.height + 0.005]
    inside = np.zeros(len(pts), bool)
    for c, h in columns:
        inside |= np.all(np.abs(pts - c) <= np.asarray(h) + 1e-9, axis=1)
    assert inside.mean() > 0.99
    blind = GraspEpisode(
        GraspConfig(
            scene="standard",
            object="chip_can",
            seed=1,
            perception=ORACLE,
            strategy=GraspStrategy(pregrasp_avoids_object=False),
        )
    )
    blind.perceive(_result(blind))
    assert blind.pregrasp_planner is blind.reach_planner
    for e in (ep, blind):
        e.plant.close()


def test_the_chosen_grasp_is_checked_before_any_motion():
    ep = GraspEpisode(GraspConfig(scene="standard", object="hand_soap", seed=2, perception=ORACLE))
    res = _result(ep)
    plan = ep.choose(ep.perceive(res), res)
    assert ep.plant.time == 0.0
    assert plan.candidates_tried >= 1 and res.hand == plan.hand.value
    sol = ep._solve(plan.T_grasp, plan.hand, ep.plant.read(), ep.loop.odometry.T_heading_pelvis(ep.plant.read()))
    assert sol.success and not ep._in_collision(sol)
    if plan.dex3.pregrasp_required:  # the pre-grasp lies back along the approach, at most the retarget's back-off
        back = np.linalg.norm(plan.T_pregrasp[:3, 3] - plan.T_grasp[:3, 3])
        assert 0.0 < back <= ep.pipeline.retarget.pregrasp_distance + 1e-9
    ep.plant.close()


def test_visual_replanning_follows_an_object_slid_along_the_table():
    """A person slides the can 10–15 cm along the table while the robot reaches: perception runs again at the
    replan, the goal follows it and the can is lifted; without visual replanning the hand closes where the can
    was."""
    cfg = GraspConfig(scene="moving_coke_can", seed=0, perception=ORACLE)
    ep = GraspEpisode(cfg)
    result, *_ = ep.run()
    assert result.retargets >= 1
    assert result.success, result.failure_detail
    blind = GraspEpisode(
        GraspConfig(scene="moving_coke_can", seed=0, perception=ORACLE, strategy=GraspStrategy(replan_perception=False))
    )
    missed, *_ = blind.run()
    assert missed.retargets == 0 and not missed.success
    for e in (ep, blind):
        e.plant.close()


def test_an_object_moved_during_the_approach_is_approached_again_from_its_new_pre_grasp():
    """The bottle is slid while the hand approaches where it stood: the hand retreats the way it came, goes to the
    new grasp's pre-grasp around the bottle and lifts it; going straight on to the new grasp from beside where the
    bottle stood does not get the hand there."""

    def trial(back_offs: int):
        strategy = GraspStrategy(max_back_offs=back_offs)
        ep = GraspEpisode(GraspConfig(scene="moving_water_bottle", seed=7, perception=ORACLE, strategy=strategy))
        result, log, *_ = ep.run()
        ep.plant.close()
        return result, [PHASES[i] for i in log.phase]

    result, phases = trial(2)
    stages = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    assert stages[:4] == ["pregrasp", "approach", "pregrasp", "approach"]
    assert result.success, result.failure_detail
    straight_on, _ = trial(0)
    assert not straight_on.success and straight_on.failure_reason in ("not_reached", "knocked_over")


def test_a_query_that_matches_nothing_is_refused_before_any_motion():
    episode = GraspEpisode(GraspConfig(scene="standard", query="purple giraffe", seed=0))
    q0 = episode.plant.read().q.copy()
    result, log, perception, frame = episode.run()
    assert not result.success and result.failure_reason == "no_match"
    assert perception is None and log.time == [] and frame is not None
    assert episode.plant.time == 0.0
    np.testing.assert_array_equal(episode.plant.read().q, q0)


def test_an_object_out_of_reach_is_reported_before_any_motion():
    table = TableConfig(height=0.74, edge_x=0.30, depth=1.0)
    far = GraspSetup("far", "coke can", "coke_can", table, (ObjectPlacement("coke_can", 0.80, -0.30, 0.74),))
    episode = GraspEpisode(GraspConfig(seed=0, perception=ORACLE), setup=far)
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
    with pytest.raises(InvalidInputError, match="models folder"):
        GraspConfig(odometry="learned")
    with pytest.raises(InvalidInputError, match="controller"):
        GraspConfig(controller="magic")
    with pytest.raises(InvalidInputError, match=r"max_back_offs must lie in \[0, 10\]"):
        GraspStrategy(max_back_offs=-1)
    with pytest.raises(InvalidInputError, match=r"max_raise_narrowing must lie in \[0, 1\]"):
        GraspStrategy(max_raise_narrowing=1.5)
    assert set(FAILURES) >= {"no_match", "no_grasp", "unreachable", "slipped", "knocked_over", "robot_fell"}


def test_a_result_says_which_oracles_it_used():
    assert GraspConfig().oracles == [] or GraspConfig().perception.perception == "oracle"
    assert set(GraspConfig(perception=ORACLE, odometry="ground_truth").oracles) == {
        "perception=oracle",
        "odometry=ground_truth",
    }


def test_cli_grasp_refuses_bad_input_with_exit_2(capsys, tmp_path):
    assert main(["grasp", "--scene", "nowhere", "--out", str(tmp_path)]) == 2
    assert "valid scenes" in capsys.readouterr().err
    assert main(["grasp", "red apple", "--table-height", "5", "--out", str(tmp_path)]) == 2
    assert main(["grasp", "red apple", "--perception", "grounding-dino", "--out", str(tmp_path)]) == 2
    assert "--detector-model" in capsys.readouterr().err


def test_cli_grasp_reports_no_match_with_a_non_zero_exit(capsys, tmp_path):
    assert main(["grasp", "purple giraffe", "--out", str(tmp_path)]) == 3
    err = capsys.readouterr().err
    assert "no_match" in err and "purple giraffe" in err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["success"] is False and summary["failure_reason"] == "no_match"
    assert summary["perception"] and summary["odometry"] == "leg_fk" and summary["ee"] == "analytical"
    assert (tmp_path / "camera.png").exists()


def test_cli_scenes_lists_scenes_and_objects(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    assert "clutter_cans" in out and "coke_can" in out and "office_kitchen" in out
