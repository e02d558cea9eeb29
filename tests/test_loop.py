"""The HERO loop's rules (paper §3.3) with fake robot, estimators, IK and planner: replan timing, goal
adjustment (β, radius, clip, stop), grasp trigger, refusal of bad goals."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from hero.control.loop import GoalUpdate, HeroLoop, LoopConfig
from hero.errors import InvalidInputError, PlanningError
from hero.geometry import make_pose
from hero.planning.trajectory import ReferenceTrajectory
from hero.robot.g1 import Hand, default_body_pose
from hero.robot.interface import JointCommand, Proprioception

GOAL = make_pose(p=[0.4, -0.2, 0.85])


class FakeRobot:
    control_dt = 0.02

    def __init__(self):
        self.t = 0.0
        self.sent = 0

    def read(self) -> Proprioception:
        return Proprioception(
            time=self.t,
            q=default_body_pose(),
            dq=np.zeros(29),
            q_hands={h: np.zeros(7) for h in Hand},
            quat_imu=np.array([1.0, 0, 0, 0]),
            gyro=np.zeros(3),
        )

    def send(self, cmd: JointCommand) -> None:
        self.sent += 1
        self.t += self.control_dt


class FakeEE:
    name = "fake"

    def __init__(self, error):
        self.error = np.asarray(error, float)

    def T_pelvis_palm(self, hand, obs):
        return make_pose(p=GOAL[:3, 3] + self.error)


class FakeOdometry:
    name = "identity"

    def reset(self, obs):
        pass

    def T_heading_pelvis(self, obs):
        return np.eye(4)


class FakeIK:
    def __init__(self):
        self.goals = []

    def solve_or_raise(self, T_goal, hand, q, T_pelvis, waist=True, accept=None, base=None):
        self.goals.append(T_goal.copy())
        return SimpleNamespace(q_body=q, T_heading_pelvis=T_pelvis, translation_residual=0.0, rotation_residual=0.0)


class FakePlanner:
    world = SimpleNamespace(in_collision=lambda q, T: False)

    def __init__(self, length):
        self.length = length
        self.calls = 0

    def plan(self, q0, T0, q1, T1, hand, dq0=None):
        self.calls += 1
        n = self.length
        palms = {h: np.repeat(GOAL[None], n, 0) for h in Hand}
        return ReferenceTrajectory(
            dt=0.02,
            q_body=np.repeat(q1[None], n, 0),
            dq_body=np.zeros((n, 29)),
            base_height=np.full(n, 0.75),
            T_pelvis_palm=palms,
            T_heading_pelvis=np.repeat(np.eye(4)[None], n, 0),
            hand=hand,
        )


class FakeTracker:
    name = "fake"

    def reset(self, obs, T_heading_pelvis=None):
        pass

    def step(self, inp):
        return JointCommand(q_target=inp.ref.q_body)


def make_loop(error=(0.0, 0.0, 0.0), length=50, **cfg):
    robot, ik, planner = FakeRobot(), FakeIK(), FakePlanner(length)
    triggered = []
    loop = HeroLoop(
        robot,
        FakeTracker(),
        FakeEE(error),
        FakeOdometry(),
        ik,
        planner,
        LoopConfig(**cfg),
        on_grasp_trigger=lambda lp: triggered.append(lp.robot.t),
    )
    loop.start(GOAL, Hand.RIGHT)
    return loop, robot, ik, planner, triggered


def test_replans_at_reach_end_then_every_k_steps():
    # the paper's schedule (a settled palm on its goal replans too)
    loop, robot, ik, planner, _ = make_loop(length=50, replan_every_steps=30, replan_only_beyond=None)
    replans = [i for i in range(200) if loop.step().replanned]
    # first reach lasts 50 samples, then every 30 steps
    assert replans == [50, 80, 110, 140, 170]
    assert planner.calls == 1 + len(replans)


def test_no_replan_when_disabled():
    loop, robot, ik, planner, _ = make_loop(length=20, replan=False)
    assert not any(loop.step().replanned for _ in range(200))
    assert planner.calls == 1


def test_goal_adjust_clipped_to_5mm_against_original_target():
    e = np.array([0.03, 0.0, 0.0])
    loop, robot, ik, planner, _ = make_loop(error=e, length=10, replan_every_steps=10, goal_adjust_settle_steps=0)
    for _ in range(10 + 10 * 3):
        loop.step()
    # three replans, each moves g by −min(β|e|, 5 mm) along e (β·|e| = 18 mm → clipped)
    moved = GOAL[:3, 3] - loop.T_heading_command[:3, 3]
    assert len(loop.events.goal_adjustments) == 3
    np.testing.assert_allclose(moved, [0.015, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(ik.goals[-1][:3, 3], loop.T_heading_command[:3, 3])
    np.testing.assert_allclose(loop.T_heading_target, GOAL)  # the target itself never moves


def test_goal_adjust_uses_beta_when_small():
    e = np.array([0.0, 0.008, 0.0]) * 2  # 1.6 cm: above the 1.5 cm stop, β·e = 9.6 mm → clipped to 5 mm
    loop, *_ = make_loop(error=e, length=5, replan_every_steps=5, goal_adjust_max_step=0.05, goal_adjust_settle_steps=0)
    for _ in range(6):
        loop.step()
    moved = GOAL[:3, 3] - loop.T_heading_command[:3, 3]
    np.testing.assert_allclose(moved, 0.6 * e, atol=1e-12)


@pytest.mark.parametrize("error", [(0.01, 0, 0), (0.2, 0, 0)])
def test_goal_adjust_inactive_below_stop_and_beyond_radius(error):
    loop, *_ = make_loop(error=error, length=5, replan_every_steps=5, goal_adjust_settle_steps=0)
    for _ in range(30):
        loop.step()
    assert loop.events.goal_adjustments == []
    np.testing.assert_allclose(loop.T_heading_command, GOAL)


def test_goal_adjust_waits_for_a_settled_palm():
    # replans every 10 steps on 10-step references: the palm never rests 25 steps at a reference's end
    loop, *_ = make_loop(error=(0.03, 0, 0), length=10, replan_every_steps=10, goal_adjust_settle_steps=25)
    for _ in range(100):
        loop.step()
    assert loop.events.goal_adjustments == []
    # a long interval lets it settle: adjusted at the second replan (the first is at the reach's end)
    loop, *_ = make_loop(error=(0.03, 0, 0), length=10, replan_every_steps=40, goal_adjust_settle_steps=25)
    adjusted = [i for i in range(100) if loop.step().goal_adjusted]
    assert adjusted == [50, 90]


def test_replan_tells_the_tracker_its_reference_restarted():
    seen = []
    loop, *_ = make_loop(length=10, replan_every_steps=20, replan_only_beyond=None)
    original = loop.tracker.step
    loop.tracker.step = lambda inp: (seen.append(inp.reference_restarted), original(inp))[1]
    for _ in range(40):
        loop.step()
    assert [i for i, r in enumerate(seen) if r] == [10, 30]


def test_goal_adjust_off_in_ablation():
    loop, *_ = make_loop(error=(0.05, 0, 0), length=5, replan_every_steps=5, goal_adjust=False)
    for _ in range(30):
        loop.step()
    assert loop.events.goal_adjustments == []


def test_grasp_trigger_fires_once_at_reference_end_within_delta():
    loop, robot, _, _, triggered = make_loop(error=(0.01, 0, 0), length=20, replan=False)
    flags = [loop.step().grasp_triggered for _ in range(60)]
    assert sum(flags) == 1 and flags.index(True) == 19
    assert len(triggered) == 1


def test_grasp_trigger_not_fired_outside_delta():
    loop, *_, triggered = make_loop(error=(0.02, 0, 0), length=10, replan=False)
    for _ in range(40):
        loop.step()
    assert triggered == [] and loop.events.grasp_trigger is None


def test_bad_goal_refused_before_motion():
    robot = FakeRobot()
    loop = HeroLoop(robot, FakeTracker(), FakeEE((0, 0, 0)), FakeOdometry(), FakeIK(), FakePlanner(5))
    bad = GOAL.copy()
    bad[0, 3] = np.nan
    with pytest.raises(InvalidInputError):
        loop.start(bad, Hand.RIGHT)
    assert robot.sent == 0


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(replan_every_steps=0),
        dict(goal_adjust_gain=0.0),
        dict(grasp_threshold=-1.0),
        dict(replan_only_beyond=0.0),
        dict(replan_only_beyond=float("nan")),
    ],
)
def test_loop_config_validation(kwargs):
    with pytest.raises(InvalidInputError):
        LoopConfig(**kwargs)


class FailingPlanner(FakePlanner):
    """Plans once, then refuses every replan (e.g. the start is within the table clearance)."""

    def plan(self, *args, **kwargs):
        if self.calls >= 1:
            self.calls += 1
            from hero.errors import PlanningError

            raise PlanningError("start configuration in collision")
        return super().plan(*args, **kwargs)


def test_failed_replan_keeps_the_plan_retries_after_k_steps_and_drops_the_goal_adjustment():
    robot, ik, planner = FakeRobot(), FakeIK(), FailingPlanner(10)
    loop = HeroLoop(
        robot,
        FakeTracker(),
        FakeEE((0.03, 0, 0)),
        FakeOdometry(),
        ik,
        planner,
        LoopConfig(replan_every_steps=20, goal_adjust_settle_steps=0),
    )
    loop.start(GOAL, Hand.RIGHT)
    for _ in range(10 + 20 * 3):
        assert not loop.step().replanned
    # attempts at the reach's end (step 10) and every 20 steps after it, not at every step
    assert planner.calls == 1 + 3  # steps 10, 30, 50
    assert len(loop.events.failed_replans) == 3
    assert loop.events.goal_adjustments == []
    np.testing.assert_allclose(loop.T_heading_command, GOAL)


MOVED_GOAL = make_pose(p=[0.4, -0.1, 0.85])


class RefusingPlanner(FakePlanner):
    """Refuses every plan (the object's new place has no verified path from here)."""

    def plan(self, *args, **kwargs):
        self.calls += 1
        raise PlanningError("the straight segment collides")


def _loop_with_goal_source(other, on_adopted):
    """A loop whose goal source always says the object moved, with ``other`` as the planner of the new view."""
    loop, _, _, planner, _ = make_loop(length=10, replan_every_steps=20, goal_adjust=False)
    loop.goal_source = lambda obs: GoalUpdate(MOVED_GOAL, other, on_adopted)
    return loop, planner


def test_a_new_goal_from_the_goal_source_is_adopted_with_its_planner_once_planned():
    adopted = []
    other = FakePlanner(10)
    loop, _ = _loop_with_goal_source(other, lambda: adopted.append(True))
    steps = [loop.step() for _ in range(10)]
    assert steps[-1].replanned and adopted == [True]
    assert loop.planner is other and other.calls == 1
    np.testing.assert_allclose(loop.T_heading_target, MOVED_GOAL)
    np.testing.assert_allclose(loop.T_heading_command, MOVED_GOAL)
    assert len(loop.events.retargets) == 1


def test_a_new_goal_without_a_verified_path_is_dropped_and_the_reference_held():
    """The palm is never pulled toward a goal the planner could not reach: the goal, the planner and the reference
    stay, and the source is asked again k steps later."""
    other, adopted = RefusingPlanner(10), []
    loop, planner = _loop_with_goal_source(other, lambda: adopted.append(True))
    held = [loop.step() for _ in range(10 + 25)]
    assert adopted == [] and loop.events.retargets == []
    assert loop.planner is planner
    np.testing.assert_allclose(loop.T_heading_command, GOAL)
    # once the reference has ended the hold keeps the old goal, not the unplanned one
    np.testing.assert_allclose(held[-1].ref.T_pelvis_palm[Hand.RIGHT], GOAL)
    assert [t for t, _ in loop.events.failed_replans] == pytest.approx([0.18, 0.58])
    assert other.calls == 2 and planner.calls == 1


class ShiftedOdometry(FakeOdometry):
    """The pelvis settled 1 cm to the side of where every plan puts it (the plans assume the identity)."""

    def T_heading_pelvis(self, obs):
        return make_pose(p=[0.0, 0.01, 0.0])


@pytest.mark.parametrize("hold", [True, False])
def test_after_the_reach_the_active_palm_holds_the_goal_seen_from_the_odometry(hold):
    robot, planner = FakeRobot(), FakePlanner(10)
    loop = HeroLoop(
        robot,
        FakeTracker(),
        FakeEE((0, 0, 0)),
        ShiftedOdometry(),
        FakeIK(),
        planner,
        LoopConfig(replan=False, hold_goal_after_reach=hold),
    )
    loop.start(GOAL, Hand.RIGHT)
    steps = [loop.step() for _ in range(15)]
    during, after = steps[5].ref.T_pelvis_palm, steps[12].ref.T_pelvis_palm
    np.testing.assert_allclose(during[Hand.RIGHT], GOAL)  # the plan's ee_t while the reference runs
    np.testing.assert_allclose(after[Hand.LEFT], GOAL)  # the idle hand keeps its reference
    expected = np.linalg.inv(make_pose(p=[0.0, 0.01, 0.0])) @ GOAL if hold else GOAL
    np.testing.assert_allclose(after[Hand.RIGHT], expected, atol=1e-12)


@pytest.mark.slow
def test_holding_the_goal_removes_the_offset_the_paper_loop_leaves_in_simulation():
    from hero.bench.reach import summarise_episode
    from hero.tasks.reach import ReachConfig, ReachEpisode

    err = {}
    for hold in (True, False):  # the default loop against the paper's (bench ablation "paper_loop")
        loop = LoopConfig() if hold else LoopConfig(hold_goal_after_reach=False, replan_only_beyond=None)
        err[hold] = summarise_episode(ReachEpisode(ReachConfig(seconds=14.0, loop=loop)).run())["translation_error_cm"]
    # with the default, honest leg odometry; what is left of the held error is the soles' 0.3 mm sinkage into
    # the floor contact, which leg odometry cannot see
    assert err[True] < 0.05 and err[True] < 0.6 * err[False] and err[False] < 1.0, err  # cm


@pytest.mark.parametrize("error,expected", [((0.01, 0.0, 0.0), []), ((0.03, 0.0, 0.0), [50, 80, 110])])
def test_quiet_replan_skips_replans_only_while_the_settled_palm_is_within_the_limit(error, expected):
    # the default: 1 cm off (within δ = 1.5 cm): no replan ever; 3 cm off: the paper's schedule
    loop, robot, ik, planner, _ = make_loop(error=error, length=50, replan_every_steps=30, goal_adjust=False)
    assert [i for i in range(140) if loop.step().replanned] == expected
