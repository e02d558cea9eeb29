"""The web viewer: the robot is drawn where its encoders and odometry put it, the overlays appear and go, the
sources hand out what the robot measured or recorded, the loop follower draws the loop's belief and plan, and
a headless Chromium connects, sees the robot and saves a screenshot."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hero.deploy.viewer import (
    ROBOT_NODE,
    LoopFollower,
    Pacer,
    ProprioceptionSource,
    ReplaySource,
    RobotState,
    Viewer,
    ViewerConfig,
    check_bindable,
    replay,
    show_perception,
    simulator_truth,
    transform_points,
)
from hero.errors import InvalidInputError
from hero.geometry import make_pose, matrix_from_rpy
from hero.kinematics.fk import Kinematics
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.sim.scene import TableConfig


@pytest.fixture(scope="module")
def viewer():
    v = Viewer(ViewerConfig(port=0))
    yield v
    v.close()


@pytest.fixture(scope="module")
def kinematics():
    return Kinematics()


@pytest.fixture(scope="module")
def reach_run(viewer, kinematics, tmp_path_factory):
    """A 1.5 s reach with the loop follower on leg odometry (so the estimate differs from the truth)."""
    from hero.tasks.reach import ReachConfig, ReachEpisode

    episode = ReachEpisode(ReachConfig(seconds=1.5, odometry="leg_fk"), kinematics)
    follower = LoopFollower(viewer, episode.loop, speed=0.0)
    since = viewer.update_count
    log = episode.run(frame_callback=follower)
    follower.draw()
    path = tmp_path_factory.mktemp("reach") / "log.npz"
    log.save_npz(path)
    return episode, log, path, since


# ---------------------------------------------------------------------- configuration and state
@pytest.mark.parametrize(
    "kw, needle",
    [
        ({"port": 70000}, "[0, 65535]"),
        ({"port": -1}, "[0, 65535]"),
        ({"host": " "}, "host"),
        ({"max_rate_hz": 0.0}, "[1, 1000] Hz"),
        ({"max_rate_hz": float("nan")}, "[1, 1000] Hz"),
        ({"lighting": "disco"}, "lighting"),
    ],
)
def test_config_refuses_bad_values(kw, needle):
    with pytest.raises(InvalidInputError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        ViewerConfig(**kw)


def test_an_address_this_computer_does_not_have_is_refused():
    check_bindable("127.0.0.1")
    with pytest.raises(InvalidInputError, match="cannot listen on '192.0.2.1'"):
        check_bindable("192.0.2.1")  # TEST-NET-1, never a local address


def test_robot_state_validates_shapes_and_fills_missing_hands():
    s = RobotState(time=0.0, q=np.zeros(29), q_hands={Hand.LEFT: np.ones(7)}, T_world_pelvis=np.eye(4))
    assert np.array_equal(s.q_hands[Hand.LEFT], np.ones(7)) and np.array_equal(s.q_hands[Hand.RIGHT], np.zeros(7))
    with pytest.raises(InvalidInputError, match="29 finite"):
        RobotState(time=0.0, q=np.zeros(28), q_hands={}, T_world_pelvis=np.eye(4))
    with pytest.raises(InvalidInputError, match="T_world_pelvis"):
        RobotState(time=0.0, q=np.zeros(29), q_hands={}, T_world_pelvis=np.full((4, 4), np.nan))
    with pytest.raises(InvalidInputError, match="q_hands"):
        RobotState(time=0.0, q=np.zeros(29), q_hands={Hand.RIGHT: np.zeros(3)}, T_world_pelvis=np.eye(4))


# ---------------------------------------------------------------------- the robot
def test_the_robot_has_a_mesh_node_per_moving_body(viewer):
    nodes = viewer.robot_nodes
    assert nodes and all(n.startswith(ROBOT_NODE + "/") for n in nodes)
    for body in ("pelvis", "torso_link", "right_wrist_yaw_link", "left_hand_index_1_link", "right_ankle_roll_link"):
        assert any(f"/{body}/" in n for n in nodes), body


def test_the_robot_is_drawn_at_the_given_base_pose_and_joints(viewer, kinematics):
    q = g1.default_body_pose()
    q[25] = 1.2  # right elbow
    T = make_pose(matrix_from_rpy(0.0, 0.1, 0.7), [1.0, -0.5, 0.8])
    viewer.update_robot(q, {}, T)
    p, wxyz = viewer.drawn_body_pose("pelvis")
    assert np.allclose(p, T[:3, 3], atol=1e-5)
    assert abs(abs(np.dot(wxyz, [np.cos(0.35), 0, 0, np.sin(0.35)])) - 1) < 0.01  # mostly the 0.7 rad yaw
    # the wrist sits where FK of the same joints on the same base puts it
    T_wrist = T @ kinematics.T_pelvis_body("right_wrist_yaw_link", q)
    assert np.allclose(viewer.drawn_body_pose("right_wrist_yaw_link")[0], T_wrist[:3, 3], atol=1e-4)
    # a bent elbow moves the wrist
    q[25] = 0.0
    viewer.update_robot(q, {}, T)
    assert np.linalg.norm(viewer.drawn_body_pose("right_wrist_yaw_link")[0] - T_wrist[:3, 3]) > 0.05


def test_finger_angles_move_the_fingers(viewer):
    q, T = g1.default_body_pose(), np.eye(4)
    viewer.update_robot(q, {Hand.LEFT: g1.hand_pose(Hand.LEFT, 0.0)}, T)
    open_tip = viewer.drawn_body_pose("left_hand_index_1_link")[0]
    viewer.update_robot(q, {Hand.LEFT: g1.hand_pose(Hand.LEFT, 1.0)}, T)
    closed_tip = viewer.drawn_body_pose("left_hand_index_1_link")[0]
    assert np.linalg.norm(closed_tip - open_tip) > 0.01


def test_updates_are_counted_and_capped(viewer):
    n0 = viewer.update_count
    for _ in range(5):
        viewer.update_robot(g1.default_body_pose(), {}, np.eye(4))
    assert viewer.update_count == n0 + 5
    rate = viewer.update_rate(n0)
    assert rate["updates"] == 5 and rate["median_hz"] > 0 and rate["p10_hz"] <= rate["median_hz"] * 1.0001
    assert not viewer.ready()  # right after an update, a 60 Hz cap says wait
    time.sleep(1.0 / viewer.cfg.max_rate_hz + 0.005)
    assert viewer.ready()


# ---------------------------------------------------------------------- overlays
def test_overlays_appear_replace_and_go(viewer):
    viewer.show_table(TableConfig(height=0.6), name="/t/table")
    viewer.show_cloud("/t/cloud", np.random.default_rng(0).normal(size=(50, 3)), (255, 0, 0))
    viewer.show_path("/t/path", np.linspace([0, 0, 0], [1, 1, 1], 10))
    viewer.show_frame("/t/frame", np.eye(4), label="a frame")
    viewer.show_frame("/t/frame", make_pose(None, [0.1, 0.2, 0.3]))  # moved, not duplicated
    for name in ("/t/table/box0", "/t/cloud", "/t/path", "/t/frame", "/t/frame/label"):
        assert viewer.has_node(name), name
    assert np.allclose(viewer._handles["/t/frame"].position, [0.1, 0.2, 0.3])
    viewer.show_path("/t/path", np.zeros((1, 3)))  # fewer than two points: no path
    assert not viewer.has_node("/t/path")
    viewer.remove("/t")
    assert not any(viewer.has_node(n) for n in ("/t/table/box0", "/t/cloud", "/t/frame", "/t/frame/label"))


def test_overlays_refuse_bad_input(viewer):
    with pytest.raises(InvalidInputError, match="N×3"):
        viewer.show_cloud("/bad", np.zeros((5, 3)), np.zeros((4, 3), np.uint8))
    with pytest.raises(InvalidInputError, match="uint8"):
        viewer.show_image(np.zeros((4, 4, 3), float))
    with pytest.raises(InvalidInputError, match="4×4"):
        viewer.show_frame("/bad", np.eye(3))


def test_cloud_drops_points_without_depth(viewer):
    pts = np.array([[0, 0, 1.0], [np.nan, 0, 0], [1, 1, 1]])
    viewer.show_cloud("/t2/cloud", pts, np.array([[1, 2, 3], [4, 5, 6], [7, 8, 9]], np.uint8))
    h = viewer._handles["/t2/cloud"]
    assert h.points.shape == (2, 3) and h.points.dtype == np.float32 and np.array_equal(h.colors[1], [7, 8, 9])
    viewer.remove("/t2")


def test_pacer_holds_to_real_time_and_zero_means_unpaced():
    t0 = time.perf_counter()
    unpaced = Pacer(0.0)
    for t in np.arange(0.0, 10.0, 0.02):
        unpaced.wait(t)
    fast = time.perf_counter() - t0
    paced = Pacer(20.0)  # 1 s simulated = 50 ms of wall time
    t0 = time.perf_counter()
    paced.wait(0.0)
    paced.wait(1.0)
    assert time.perf_counter() - t0 >= 0.045 and fast < 0.045
    with pytest.raises(InvalidInputError, match="speed"):
        Pacer(-1.0)


def test_pacer_does_not_hurry_after_a_stall():
    pacer = Pacer(1.0, max_lag_s=0.01)
    pacer.wait(0.0)
    time.sleep(0.05)  # a stall: the run is 50 ms behind
    pacer.wait(0.02)  # re-anchors here instead of running on unpaced
    t0 = time.perf_counter()
    pacer.wait(0.06)  # so 40 ms of simulated time take 40 ms again
    assert time.perf_counter() - t0 >= 0.035


def test_the_direct_pose_messages_match_mjvisers_update(viewer):
    q = g1.default_body_pose()
    q[[3, 12, 25]] = 0.4, -0.3, 1.0
    T = make_pose(matrix_from_rpy(0.05, -0.1, 0.4), [0.3, 0.2, 0.75])
    assert viewer._fast_updates
    try:
        viewer._fast_updates = False
        viewer.update_robot(q, {Hand.RIGHT: g1.hand_pose(Hand.RIGHT, 0.7)}, T)
        reference = {
            b: viewer.drawn_body_pose(b) for b in ("pelvis", "right_wrist_yaw_link", "right_hand_thumb_2_link")
        }
        viewer.update_robot(g1.default_body_pose(), {}, np.eye(4))
    finally:
        viewer._fast_updates = True
    viewer.update_robot(q, {Hand.RIGHT: g1.hand_pose(Hand.RIGHT, 0.7)}, T)
    for body, (p_ref, wxyz_ref) in reference.items():
        p, wxyz = viewer.drawn_body_pose(body)
        assert np.allclose(p, p_ref, atol=1e-5), body
        assert abs(abs(np.dot(wxyz, wxyz_ref)) - 1.0) < 1e-5, body


# ---------------------------------------------------------------------- the loop, live
def test_follower_draws_the_loops_belief_and_plan(viewer, reach_run):
    episode, _, _, since = reach_run
    step = episode.loop.last_step
    assert viewer.update_rate(since)["updates"] >= 10
    # the robot stands where the loop's odometry estimate puts it, not where the simulator has it
    p, _ = viewer.drawn_body_pose("pelvis")
    assert np.allclose(p, step.T_heading_pelvis_est[:3, 3], atol=1e-5)
    # the drawn wrist follows the encoders
    T_wrist = step.T_heading_pelvis_est @ episode.kinematics.T_pelvis_body("right_wrist_yaw_link", step.obs.q)
    assert np.allclose(viewer.drawn_body_pose("right_wrist_yaw_link")[0], T_wrist[:3, 3], atol=1e-4)
    for name in ("/plan/palm_path", "/plan/palm_target", "/plan/palm_command", "/estimate/palm", "/obstacles/box0"):
        assert viewer.has_node(name), name
    assert np.allclose(viewer._handles["/plan/palm_target"].position, episode.T_world_goal[:3, 3])
    # the path is the reference's palm path in the heading frame: it ends at the goal, starts at the palm
    traj = episode.loop.trajectory
    seg = viewer._handles["/plan/palm_path"].points
    assert len(seg) == len(traj) - 1
    end = (traj.T_heading_pelvis[-1] @ traj.T_pelvis_palm[Hand.RIGHT][-1])[:3, 3]
    assert np.allclose(seg[-1, 1], end, atol=1e-4)
    assert not any(n.startswith("/simulator_truth") for n in viewer._handles)


def test_truth_is_drawn_only_when_asked_and_labelled(viewer, reach_run):
    episode = reach_run[0]
    follower = LoopFollower(viewer, episode.loop, speed=0.0, truth=lambda: simulator_truth(episode.plant))
    follower.draw()
    assert viewer.has_node("/simulator_truth/pelvis") and viewer.has_node("/simulator_truth/pelvis/label")
    assert np.allclose(
        viewer._handles["/simulator_truth/pelvis"].position, episode.plant.privileged.pelvis_pose()[:3, 3]
    )
    assert "simulator truth" in viewer._handles["/simulator_truth/palm_right/label"].text
    viewer.remove("/simulator_truth")


# ---------------------------------------------------------------------- sources
def test_replay_source_hands_out_the_recorded_belief(viewer, reach_run):
    _, log, path, _ = reach_run
    src = ReplaySource(path.parent)
    assert len(src) == len(log.time) and src.estimated_base
    s = src.state(10)
    assert np.array_equal(s.q, log.q_measured[10]) and np.array_equal(s.T_world_pelvis, log.pelvis_estimated[10])
    assert np.array_equal(s.q_hands[Hand.RIGHT], log.q_hands[10, 7:])
    palm = src.palm_path(Hand.RIGHT)
    assert palm.shape == (len(src), 3) and np.linalg.norm(palm[-1] - log.palm_world[-1]) < 0.05
    n0 = viewer.update_count
    assert replay(viewer, src, speed=0.0) == len(src) and viewer.update_count == n0 + len(src)
    assert src() is not None  # callable form: one state per call until the end
    assert np.allclose(viewer.drawn_body_pose("pelvis")[0], log.pelvis_estimated[-1][:3, 3], atol=1e-5)


def test_replay_of_an_old_log_draws_the_recorded_position_upright(reach_run, tmp_path):
    _, log, path, _ = reach_run
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k not in ("pelvis_estimated", "q_hands", "q_measured")}
    np.savez(tmp_path / "log.npz", **arrays)
    src = ReplaySource(tmp_path / "log.npz")
    assert not src.estimated_base
    s = src.state(3)
    assert np.array_equal(s.T_world_pelvis[:3, 3], log.pelvis_world[3]) and np.array_equal(
        s.T_world_pelvis[:3, :3], np.eye(3)
    )
    assert np.array_equal(s.q, log.q[3])


def test_replay_refuses_what_is_not_a_reach_log(tmp_path):
    with pytest.raises(InvalidInputError, match="no recorded run"):
        ReplaySource(tmp_path)
    np.savez(tmp_path / "log.npz", time=np.zeros(3), palm_world=np.zeros((3, 3)))
    with pytest.raises(InvalidInputError, match="lacks q"):
        ReplaySource(tmp_path)
    (tmp_path / "log.npz").write_text("not an npz")
    with pytest.raises(InvalidInputError, match="not a readable NPZ"):
        ReplaySource(tmp_path)


def test_proprioception_source_follows_a_robot_interface(viewer, kinematics):
    from hero.estimation import LegOdometry
    from hero.robot.interface import JointCommand
    from hero.sim import Plant

    plant = Plant()
    src = ProprioceptionSource(plant, LegOdometry(kinematics, plant.privileged.pelvis_pose()))
    s = src()
    assert s is not None and np.array_equal(s.q, plant.read().q)
    assert np.allclose(s.T_world_pelvis[:3, 3], plant.privileged.pelvis_pose()[:3, 3], atol=0.01)
    assert src() is None  # nothing new until the robot has moved on
    plant.send(JointCommand(q_target=plant.read().q))
    assert src() is not None
    assert viewer.follow(src, rate_hz=100.0, duration=0.1) == 0  # the plant was not stepped meanwhile
    with pytest.raises(InvalidInputError, match="follow rate"):
        viewer.follow(src, rate_hz=0.0)


# ---------------------------------------------------------------------- perception
def test_perception_is_drawn_fixed_in_the_world(viewer):
    from _perception_scene import pipeline_for, rendered

    setup, _, frame = rendered("standard")
    perception = pipeline_for("standard").run(frame, setup.query)
    T_world_base = make_pose(matrix_from_rpy(0.0, 0.0, 0.3), [0.2, 0.1, 0.78])
    show_perception(viewer, perception, frame, T_world_base)
    cloud = viewer._handles["/perception/object_cloud"]
    expected = transform_points(T_world_base, perception.object_cloud.points)
    assert np.allclose(cloud.points, expected[np.all(np.isfinite(expected), axis=1)], atol=1e-5)
    assert np.allclose(
        viewer._handles["/perception/dex3_palm"].position, (T_world_base @ perception.dex3.T_base_palm)[:3, 3]
    )
    for name in ("/perception/grasp", "/perception/camera", "/perception/dex3_palm/label"):
        assert viewer.has_node(name), name
    assert viewer._image is not None and viewer._image.image.shape == frame.rgb.shape
    viewer.remove("/perception")


def test_grasp_hooks_draw_perception_when_perceived_and_the_outcome_at_the_end(viewer, reach_run):
    from _perception_scene import pipeline_for, rendered
    from hero.deploy.viewer import GraspViewerHooks

    setup, _, frame = rendered("standard")
    perception = pipeline_for("standard").run(frame, setup.query)
    hooks = GraspViewerHooks(viewer, reach_run[0].loop, speed=0.0)
    hooks.on_phase("perceive", {"object": "x"})  # the info without the result: nothing drawn
    assert not viewer.has_node("/perception/object_cloud")
    hooks.on_phase("perceive", {"perception": perception, "frame": frame, "T_heading_pelvis": np.eye(4)})
    assert viewer.has_node("/perception/object_cloud") and viewer.has_node("/perception/dex3_palm")
    assert perception.detection.label in viewer._status.content and "perceive done" in viewer._status.content
    hooks.finish("no_match", frame, None)
    assert "finished: no_match" in viewer._status.content
    assert np.array_equal(viewer._image.image, frame.rgb)  # the raw image when perception found nothing
    viewer.remove("/perception")


# ---------------------------------------------------------------------- a browser
@pytest.mark.slow
def test_a_headless_browser_connects_and_sees_the_robot(tmp_path):
    pytest.importorskip("playwright.sync_api", reason="Playwright is not installed (pip install 'hero[test]')")
    from hero.deploy.viewer_bench import HeadlessClient, find_chromium

    if find_chromium() is None:
        pytest.skip("no Chromium installed (scripts/system-deps.sh installs Debian's chromium)")
    with Viewer(ViewerConfig(host="127.0.0.1", port=0, lighting="simple")) as v:
        v.show_table(TableConfig())
        v.set_status("run", "end-to-end test")
        with HeadlessClient(v.url) as client:
            assert v.wait_for_client(30.0) and v.client_count() == 1
            assert v.robot_nodes and all(v.server.scene._handle_from_node_name.get(n) for n in v.robot_nodes)
            with_robot = client.settled_screenshot(tmp_path / "viewer.png").astype(float)
            assert "end-to-end test" in client.text()
            v.set_robot_visible(False)
            without = client.settled_screenshot().astype(float)
    assert (tmp_path / "viewer.png").stat().st_size > 10_000
    assert with_robot.std() > 10.0  # not a blank page
    # the robot's pixels: hiding it changes a few thousand pixels of the 960×600 page
    changed = np.abs(with_robot - without).max(axis=2) > 40
    assert changed.sum() > 2000, changed.sum()
