"""ReferencePlanner: collision-free, limit-respecting 50 Hz references with matching palm poses."""

from __future__ import annotations

import numpy as np
import pytest

from hero.errors import InvalidInputError, PlanningError
from hero.kinematics.fk import Kinematics
from hero.planning.collision import CollisionWorld, table_box
from hero.planning.planner import PlannerConfig, ReferencePlanner
from hero.planning.trajectory import ReferenceTrajectory
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.sim.scene import TableConfig

R_SHOULDER_PITCH, R_SHOULDER_ROLL, R_ELBOW = 22, 23, 25


@pytest.fixture(scope="module")
def far_table() -> ReferencePlanner:
    """A table far enough that typical right-arm reaches have a free straight segment."""
    return ReferencePlanner(CollisionWorld([TableConfig(height=0.74, edge_x=0.49)]))


@pytest.fixture(scope="module")
def near_table() -> ReferencePlanner:
    return ReferencePlanner(CollisionWorld([TableConfig(height=0.74, edge_x=0.34)]))


@pytest.fixture(scope="module")
def start() -> tuple[np.ndarray, np.ndarray]:
    q = g1.default_body_pose()
    return q, Kinematics().standing_pelvis_pose(q)


def reach_goal() -> np.ndarray:
    q = g1.default_body_pose()
    q[R_SHOULDER_PITCH], q[R_ELBOW] = -1.0, 0.3
    return q


def assert_valid(traj: ReferenceTrajectory, planner: ReferencePlanner) -> None:
    cfg = planner.config
    q = traj.q_body
    lo, hi = planner.world.robot.body_lower_limits, planner.world.robot.body_upper_limits
    assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
    v = np.abs(np.diff(q, axis=0)) / cfg.dt
    a = np.abs(np.diff(q, n=2, axis=0)) / cfg.dt**2
    assert v.max() <= cfg.max_velocity + 1e-6
    assert a.max() <= cfg.max_acceleration + 1e-6
    assert np.abs(traj.dq_body).max() <= cfg.max_velocity + 1e-6
    for k in range(len(traj)):
        assert not planner.world.in_collision(q[k], traj.T_heading_pelvis[k]), f"sample {k} collides"
    assert np.allclose(traj.base_height, traj.T_heading_pelvis[:, 2, 3])


def test_straight_reach_is_valid_and_matches_start_goal_and_fk(far_table, start):
    q0, T0 = start
    q1 = reach_goal()
    traj = far_table.plan(q0, T0, q1, T0, Hand.RIGHT)
    assert not far_table.last_used_ompl
    assert traj.dt == pytest.approx(0.02) and traj.hand is Hand.RIGHT
    assert_valid(traj, far_table)
    assert np.allclose(traj.q_body[0], q0) and np.allclose(traj.q_body[-1], q1, atol=1e-9)
    assert np.allclose(traj.dq_body[0], 0.0) and np.allclose(traj.dq_body[-1], 0.0, atol=1e-9)
    assert np.allclose(traj.T_heading_pelvis, T0)
    kin = Kinematics()
    for h in Hand:
        assert np.allclose(traj.T_pelvis_palm[h][-1], kin.T_pelvis_palm(h, q1), atol=1e-9)
        assert np.allclose(traj.T_pelvis_palm[h][0], kin.T_pelvis_palm(h, q0), atol=1e-9)
    # the left arm and legs did not move; the right arm moved along the straight joint-space line
    assert np.allclose(traj.q_body[:, :22], q0[:22])
    rel = (traj.q_body - q0) @ (q1 - q0) / ((q1 - q0) @ (q1 - q0))
    assert np.allclose(traj.q_body, q0 + rel[:, None] * (q1 - q0), atol=1e-9)
    assert np.all(np.diff(rel) >= -1e-12)


def test_duration_floor_is_applied(far_table, start):
    q0, T0 = start
    q1 = q0.copy()
    q1[R_ELBOW] += 0.05  # a tiny move: Ruckig alone would take ~0.2 s
    traj = far_table.plan(q0, T0, q1, T0, Hand.RIGHT)
    assert traj.duration >= 1.5 - 1e-9  # T_reach ≥ 1.5 s (data_tools/hero_reach_generator.py)
    cfg = PlannerConfig()
    assert cfg.duration_floor(0.0, 0.0) == pytest.approx(1.5)
    assert cfg.duration_floor(1.0, 0.0) == pytest.approx(2.4)
    assert cfg.duration_floor(0.5, 1.0) == pytest.approx(1.95)
    assert cfg.duration_floor(5.0, 0.0) == pytest.approx(6.0)


def test_legs_and_pelvis_share_the_upper_body_time_scaling(start):
    free_space = ReferencePlanner(CollisionWorld())
    q0, T0 = start
    q1 = reach_goal()
    q1[[0, 6]] -= 0.2  # hips
    q1[[3, 9]] += 0.3  # knees
    T1 = T0.copy()
    T1[2, 3] -= 0.06  # pelvis lowered 6 cm
    T1[:3, :3] = np.array([[np.cos(0.1), -np.sin(0.1), 0], [np.sin(0.1), np.cos(0.1), 0], [0, 0, 1]])
    traj = free_space.plan(q0, T0, q1, T1, Hand.RIGHT)
    assert not free_space.last_used_ompl
    assert_valid(traj, free_space)
    assert np.allclose(traj.T_heading_pelvis[-1], T1, atol=1e-9)
    assert traj.base_height[0] == pytest.approx(T0[2, 3]) and traj.base_height[-1] == pytest.approx(T1[2, 3])
    assert np.all(np.diff(traj.base_height) <= 1e-12)  # monotone descent
    d = q1 - q0
    sigma_upper = (traj.q_body[:, 22] - q0[22]) / d[22]
    sigma_knee = (traj.q_body[:, 3] - q0[3]) / d[3]
    sigma_pelvis = (traj.base_height - T0[2, 3]) / (T1[2, 3] - T0[2, 3])
    assert np.allclose(sigma_upper, sigma_knee, atol=1e-6)
    assert np.allclose(sigma_upper, sigma_pelvis, atol=1e-6)


def test_start_velocity_is_continued_and_limits_hold(far_table, start):
    q0, T0 = start
    dq0 = np.zeros(29)
    dq0[22:29] = [-0.6, 0.2, 0.1, 0.4, -0.3, 0.2, 0.1]
    traj = far_table.plan(q0, T0, reach_goal(), T0, Hand.RIGHT, dq_body_start=dq0)
    assert np.allclose(traj.dq_body[0], dq0)
    assert np.allclose(traj.dq_body[-1], 0.0, atol=1e-9)
    assert_valid(traj, far_table)


def test_goal_with_palm_inside_table_raises(near_table, start):
    q0, T0 = start
    q1 = q0.copy()
    q1[14], q1[R_SHOULDER_PITCH], q1[R_ELBOW] = 0.3, -0.3, 0.3  # lean forward, arm forward and down
    T1 = T0.copy()
    T1[0, 3] += 0.1
    T1[2, 3] -= 0.1
    palm = (T1 @ Kinematics().T_pelvis_palm(Hand.RIGHT, q1))[:3, 3]
    center, half = table_box(TableConfig(height=0.74, edge_x=0.34))
    assert np.all(np.abs(palm - center) < half), "precondition: the palm lies inside the table"
    with pytest.raises(PlanningError, match="goal configuration in collision"):
        near_table.plan(q0, T0, q1, T1, Hand.RIGHT)


def test_start_in_collision_raises(near_table, start):
    q0, T0 = start
    bad = q0.copy()
    bad[R_SHOULDER_ROLL] = 0.5  # upper arm inside the torso
    with pytest.raises(PlanningError, match="start configuration in collision"):
        near_table.plan(bad, T0, reach_goal(), T0, Hand.RIGHT)


def test_start_a_little_inside_a_clearance_is_planned_away_from(near_table, start):
    """Tracking can leave the idle upper arm 8 mm from the torso (clearance 1 cm): the plan leaves from
    there, never closer than the start minus the slack, and the clearance is back afterwards."""
    q0, T0 = start
    tight = q0.copy()
    tight[g1.BODY_JOINTS.index("left_shoulder_roll_joint")] = 0.0
    world = near_table.world
    hits = world.contacts(tight, T0)
    assert hits and all(0.005 < h.distance < h.clearance for h in hits), "precondition"
    traj = near_table.plan(tight, T0, reach_goal(), T0, Hand.RIGHT)
    worst = min(world.min_distance(q, T) for q, T in zip(traj.q_body, traj.T_heading_pelvis))
    assert worst >= min(h.distance for h in hits) - 0.002 - 1e-6
    assert world.in_collision(tight, T0)  # the tolerance ended with the plan


def test_straight_line_through_table_edge_is_replanned(near_table, start):
    """Lifting the arm forward sweeps the fingertips through the near table edge at 0.30 m: the planner
    lifts the hand over the edge instead, without stopping on the way."""
    q0, T0 = start
    q1 = reach_goal()
    world = near_table.world
    assert any(world.in_collision(q0 + f * (q1 - q0), T0) for f in np.linspace(0, 1, 21))
    traj = near_table.plan(q0, T0, q1, T0, Hand.RIGHT)
    assert near_table.last_strategy == "lift" and near_table.last_smooth
    assert_valid(traj, near_table)
    assert np.allclose(traj.q_body[-1], q1, atol=1e-9)
    assert_no_interior_stop(traj)


def assert_no_interior_stop(traj: ReferenceTrajectory) -> None:
    """The joint speed only reaches zero at the ends."""
    speed = np.abs(traj.dq_body).max(axis=1)
    assert np.all(speed[1:-1] > 1e-4), f"stops at samples {np.flatnonzero(speed[1:-1] <= 1e-4) + 1}"


def test_detour_around_box_in_front_of_chest():
    """The right hand moves from one side of a thin box in front of the chest to the other."""
    q0 = g1.default_body_pose()
    T0 = Kinematics().standing_pelvis_pose(q0)
    qa = q0.copy()
    qa[R_SHOULDER_PITCH], qa[R_SHOULDER_ROLL], qa[R_ELBOW] = -1.3, -1.0, 0.2
    qb = qa.copy()
    qb[R_SHOULDER_ROLL] = 0.1
    planner = ReferencePlanner(CollisionWorld(boxes=[((0.267, -0.10, 1.227), (0.12, 0.01, 0.04))]))
    world = planner.world
    assert not world.in_collision(qa, T0) and not world.in_collision(qb, T0)
    assert any(world.in_collision(qa + f * (qb - qa), T0) for f in np.linspace(0, 1, 21))
    traj = planner.plan(qa, T0, qb, T0, Hand.RIGHT)
    assert planner.last_used_ompl
    assert_valid(traj, planner)
    assert np.allclose(traj.q_body[0], qa) and np.allclose(traj.q_body[-1], qb, atol=1e-9)
    # the palm reference follows the detour: FK of every sample
    kin = Kinematics()
    for k in range(0, len(traj), 10):
        assert np.allclose(traj.T_pelvis_palm[Hand.RIGHT][k], kin.T_pelvis_palm(Hand.RIGHT, traj.q_body[k]), atol=1e-9)


def test_start_equal_to_goal_holds_for_the_floor(far_table, start):
    q0, T0 = start
    traj = far_table.plan(q0, T0, q0, T0, Hand.LEFT)
    assert traj.duration == pytest.approx(1.5)
    assert np.allclose(traj.q_body, q0) and np.allclose(traj.dq_body, 0.0)
    assert traj.hand is Hand.LEFT


def test_goal_outside_joint_limits_raises(far_table, start):
    q0, T0 = start
    q1 = reach_goal()
    q1[R_ELBOW] = 3.0
    with pytest.raises(PlanningError, match="goal outside joint limits"):
        far_table.plan(q0, T0, q1, T0, Hand.RIGHT)


def test_bad_inputs_raise(far_table, start):
    q0, T0 = start
    with pytest.raises(InvalidInputError, match="q_body_goal"):
        far_table.plan(q0, T0, np.zeros(17), T0, Hand.RIGHT)
    with pytest.raises(InvalidInputError, match="hand"):
        far_table.plan(q0, T0, reach_goal(), T0, "right")
    with pytest.raises(InvalidInputError, match="rotation"):
        far_table.plan(q0, T0, reach_goal(), 2.0 * T0, Hand.RIGHT)


@pytest.mark.parametrize(
    "field, value",
    [
        ("dt", 0.0),
        ("max_velocity", 7.0),
        ("max_acceleration", 100.0),
        ("collision_check_resolution", 0.0),
        ("ompl_max_checks", 10),
        ("duration_floor_max", 1.0),
    ],
)
def test_config_validation(field, value):
    with pytest.raises(InvalidInputError, match=field):
        PlannerConfig(**{field: value})


def test_plans_are_deterministic_given_the_seed():
    """The OMPL fallback (a box in front of the chest) gives the same reference twice, from fresh planners."""
    q0 = g1.default_body_pose()
    T0 = Kinematics().standing_pelvis_pose(q0)
    qa = q0.copy()
    qa[R_SHOULDER_PITCH], qa[R_SHOULDER_ROLL], qa[R_ELBOW] = -1.3, -1.0, 0.2
    qb = qa.copy()
    qb[R_SHOULDER_ROLL] = 0.1
    box = ((0.267, -0.10, 1.227), (0.12, 0.01, 0.04))
    runs = []
    for _ in range(2):
        planner = ReferencePlanner(CollisionWorld(boxes=[box]), PlannerConfig(seed=7))
        runs.append(planner.plan(qa, T0, qb, T0, Hand.RIGHT).q_body)
        assert planner.last_strategy == "ompl"
    assert np.array_equal(runs[0], runs[1])


def test_moving_start_at_a_joint_limit_stays_within_limits(far_table, start):
    _, T0 = start
    q = reach_goal()
    q[27] = far_table.upper[27]  # arm forward, right wrist pitch at its limit ...
    dq = np.zeros(29)
    dq[27] = 1.0  # ... still moving outwards
    traj = far_table.plan(q, T0, reach_goal(), T0, Hand.RIGHT, dq_body_start=dq)
    assert_valid(traj, far_table)


def test_new_config_fields_are_validated():
    from hero.planning.planner import LiftDetour

    with pytest.raises(InvalidInputError, match="lift_steps"):
        PlannerConfig(lift_steps=0)
    with pytest.raises(InvalidInputError, match="palm_line_steps"):
        PlannerConfig(palm_line_steps=-1)
    with pytest.raises(InvalidInputError, match="seed"):
        PlannerConfig(seed=-1)
    with pytest.raises(InvalidInputError, match="s_up"):
        LiftDetour(s_up=0.8, s_over=0.5)


def test_palm_line_passes_where_the_joint_space_segment_collides():
    """The joint-space segment swings the fingers forward and down through a box the straight palm line
    passes above: with palm_line_steps the planner follows the line, the palm within 1.5 cm of it."""
    q0 = g1.default_body_pose()
    T0 = Kinematics().standing_pelvis_pose(q0)
    q1 = reach_goal()
    world = CollisionWorld(boxes=[((0.46, -0.19, 0.80), (0.02, 0.05, 0.02))])
    assert not world.in_collision(q0, T0) and not world.in_collision(q1, T0), "precondition: free ends"
    assert any(world.in_collision(q0 + f * (q1 - q0), T0) for f in np.linspace(0, 1, 21)), "precondition"
    planner = ReferencePlanner(world, PlannerConfig(palm_line_steps=8))
    traj = planner.plan(q0, T0, q1, T0, Hand.RIGHT)
    assert planner.last_strategy == "line"
    assert_valid(traj, planner)
    assert np.allclose(traj.q_body[-1], q1, atol=1e-9)
    palms = np.array([(T @ Tp)[:3, 3] for T, Tp in zip(traj.T_heading_pelvis, traj.T_pelvis_palm[Hand.RIGHT])])
    a, b = palms[0], palms[-1]
    u = (b - a) / np.linalg.norm(b - a)
    off_line = np.linalg.norm((palms - a) - ((palms - a) @ u)[:, None] * u, axis=1)
    assert off_line.max() < 0.015
    default = ReferencePlanner(world)  # the line is opt-in: the default goes on to the lift detours
    default.plan(q0, T0, q1, T0, Hand.RIGHT)
    assert default.last_strategy != "line"


def test_a_failed_plan_names_each_reason_once():
    from hero.planning.planner import _summarise

    assert _summarise(["straight: collides", "ompl: sample 3", "ompl: sample 3", "ompl: sample 3"]) == (
        "straight: collides; ompl: sample 3 (× 3)"
    )


def test_a_start_resting_on_an_obstacle_is_planned_away_from_without_pressing_deeper(start):
    """An arm resting against an obstacle (as tracking can leave the fingers on a table top at a pre-grasp)
    presses 2 mm into it: the plan leaves from there, never deeper than the start (minus the slack); a
    deeper press is refused."""
    q0, T0 = start
    palm = (T0 @ Kinematics().T_pelvis_palm(Hand.RIGHT, q0))[:3, 3]
    half = (0.03, 0.03, 0.03)

    def box(dx):  # a block behind the right hand, dx nearer it
        return ((palm[0] - 0.2 + dx, palm[1] - 0.02, palm[2]), half)

    def depth(dx):
        return CollisionWorld(boxes=[box(dx)]).min_distance(q0, T0)

    lo, hi = 0.0, 0.2  # bisect to a 2 mm press
    for _ in range(30):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if depth(mid) > -0.002 else (lo, mid)
    planner = ReferencePlanner(CollisionWorld(boxes=[box(lo)]))
    start_depth = planner.world.min_distance(q0, T0)
    assert start_depth == pytest.approx(-0.002, abs=2e-4), "precondition"
    traj = planner.plan(q0, T0, reach_goal(), T0, Hand.RIGHT)  # the arm forward, away from the block
    worst = min(planner.world.min_distance(q, T) for q, T in zip(traj.q_body, traj.T_heading_pelvis))
    assert worst >= start_depth - planner.config.start_slack - 1e-6
    assert planner.world.in_collision(q0, T0)  # the tolerance ended with the plan
    strict = ReferencePlanner(CollisionWorld(boxes=[box(lo)]), PlannerConfig(start_max_penetration=0.001))
    with pytest.raises(PlanningError, match="start configuration in collision"):
        strict.plan(q0, T0, reach_goal(), T0, Hand.RIGHT)


def test_a_loaded_machine_plans_the_same_path():
    """The OMPL budget is counted in collision checks, not seconds: with every core busy (and the planner's own
    process slowed by a thread that holds the interpreter) the seeded plan is the one an idle machine makes."""
    import multiprocessing as mp
    import threading

    q0 = g1.default_body_pose()
    T0 = Kinematics().standing_pelvis_pose(q0)
    qa = q0.copy()
    qa[R_SHOULDER_PITCH], qa[R_SHOULDER_ROLL], qa[R_ELBOW] = -1.3, -1.0, 0.2
    qb = qa.copy()
    qb[R_SHOULDER_ROLL] = 0.1
    box = ((0.267, -0.10, 1.227), (0.12, 0.01, 0.04))

    def plan():
        planner = ReferencePlanner(CollisionWorld(boxes=[box]), PlannerConfig(seed=3))
        traj = planner.plan(qa, T0, qb, T0, Hand.RIGHT)
        assert planner.last_strategy == "ompl"
        return traj.q_body

    idle = plan()
    stop = mp.Event()
    hogs = [mp.Process(target=_burn, args=(stop,), daemon=True) for _ in range(2)]
    for h in hogs:
        h.start()
    spin = threading.Event()
    thread = threading.Thread(target=lambda: [None for _ in iter(lambda: spin.is_set(), True)], daemon=True)
    thread.start()
    try:
        busy = plan()
    finally:
        stop.set()
        spin.set()
        for h in hogs:
            h.join(timeout=5)
    assert np.array_equal(idle, busy)


def _burn(stop) -> None:
    while not stop.is_set():
        sum(i * i for i in range(10_000))


def test_the_checked_samples_are_never_more_than_a_resolution_apart():
    from hero.planning.planner import _resolution_subset

    rng = np.random.default_rng(3)
    for scale in (0.005, 0.03, 0.2):  # steps far below, near and above the resolution
        q = np.cumsum(rng.normal(0.0, scale, (120, 29)), axis=0)
        keep = _resolution_subset(q, 0.05)
        assert keep[0] == 0 and keep[-1] == len(q) - 1
        if scale < 0.01:
            assert len(keep) < len(q) / 3  # small steps: most samples are skipped
        for a, b in zip(keep[:-1], keep[1:]):  # a gap is one resolution at most, or one sample step
            assert b == a + 1 or np.abs(q[b] - q[a]).max() <= 0.05
