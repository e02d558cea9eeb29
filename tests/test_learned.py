"""Learned forward models: network shapes, a few training steps lower the loss, checkpoints round-trip,
and the estimators plug into the HERO loop's interfaces."""

import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.estimation.chain import ChainParameters, arm_chain, arm_state, leg_chain, leg_state
from hero.estimation.learned import (
    LearnedEndEffector,
    LearnedLegOdometry,
    ModelConfig,
    build_network,
    load_model,
    pose9,
    pose_from9,
    train_model,
)
from hero.geometry import inverse, make_pose
from hero.kinematics.fk import Kinematics
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.interface import Proprioception
from hero.tasks.collect import MocapDataset


def _synthetic_dataset(n: int = 800) -> MocapDataset:
    """A 'robot' whose right arm and left leg differ from the nominal chain; MOCAP room = pelvis at t = 0."""
    rng = np.random.default_rng(0)
    q = g1.default_body_pose() + 0.3 * np.sin(np.linspace(0, 40, n))[:, None] * rng.uniform(0.2, 1.0, 29)
    arm, leg = arm_chain(Hand.RIGHT), leg_chain(Hand.LEFT)
    p_arm = ChainParameters(rng.normal(0, 0.03, arm.n), rng.normal(0, 0.004, (arm.n, 3)), np.array([0.01, 0, 0]))
    p_leg = ChainParameters(rng.normal(0, 0.02, leg.n), rng.normal(0, 0.003, (leg.n, 3)), np.zeros(3))
    S0 = leg.forward(leg_state(q[:1], Hand.LEFT), p_leg)[0]
    T_room_pelvis = S0 @ inverse(leg.forward(leg_state(q, Hand.LEFT), p_leg))  # sole fixed in the room
    T_palm = np.repeat(np.eye(4)[None], n, 0)
    T_palm_r = T_room_pelvis @ arm.forward(arm_state(q, Hand.RIGHT), p_arm)
    arrays = {
        "q": q,
        "dq": np.zeros_like(q),
        "quat_imu": np.tile([1.0, 0, 0, 0], (n, 1)),
        "gyro": np.zeros((n, 3)),
        "T_room_pelvis": T_room_pelvis,
        "T_room_palm": np.stack([T_palm, T_palm_r], 1),
        "segment": np.zeros(n, int),
        "time": np.arange(n) * 0.02,
    }
    chunk = (np.arange(n) * 4 // n).astype(int)
    return MocapDataset(arrays=arrays, chunk=chunk, train=chunk < 3, metadata={"control_rate_hz": 50})


@pytest.fixture(scope="module")
def ds():
    return _synthetic_dataset()


def test_network_shapes():
    import torch

    for kind, residual, dim in (("fk", True, 19), ("fk", False, 10), ("odometry", True, 21), ("odometry", False, 12)):
        cfg = ModelConfig(kind=kind, residual=residual, hidden=32)
        assert cfg.input_dim == dim
        assert build_network(cfg)(torch.zeros(5, dim)).shape == (5, 9)


def test_pose9_round_trip():
    T = make_pose(np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]]), [0.1, 0.2, 0.3])
    np.testing.assert_allclose(pose_from9(pose9(T)), T, atol=1e-12)
    np.testing.assert_allclose(pose_from9(pose9(T[None]))[0], T, atol=1e-12)


@pytest.mark.parametrize("kind,side", [("fk", "right"), ("odometry", "left")])
def test_training_lowers_the_loss_and_round_trips(ds, kind, side, tmp_path):
    cfg = ModelConfig(kind=kind, side=side, hidden=64, epochs=5, batch_size=128, lr=3e-3, pairs_per_epoch=1000)
    model = train_model(ds, cfg)
    h = model.history
    assert h["train_loss"][-1] < 0.5 * h["train_loss"][0]
    assert h["val_translation_m"][-1] < h["val_translation_m"][0]
    model.save(tmp_path / "m.pt")
    again = load_model(tmp_path / "m.pt")
    x = np.random.default_rng(0).normal(size=(3, cfg.input_dim))
    np.testing.assert_allclose(again.net(x), model.net(x))
    assert again.config == cfg


def test_estimators_implement_the_loop_interfaces(ds):
    kin = Kinematics()
    eta = train_model(ds, ModelConfig(kind="fk", side="right", hidden=16, epochs=1))
    xi = train_model(ds, ModelConfig(kind="odometry", side="left", hidden=16, epochs=1, pairs_per_epoch=500))
    q = ds.arrays["q"][10]
    obs = Proprioception(0.0, q, np.zeros(29), {}, np.array([1.0, 0, 0, 0]), np.zeros(3))
    ee = LearnedEndEffector(kin, {Hand.RIGHT: eta})
    T = ee.T_pelvis_palm(Hand.RIGHT, obs)
    assert T.shape == (4, 4) and np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-9)
    with pytest.raises(InvalidInputError):
        ee.T_pelvis_palm(Hand.LEFT, obs)
    odo = LearnedLegOdometry(kin, xi, T_heading_pelvis0=make_pose(p=[0, 0, 0.75]))
    with pytest.raises(RuntimeError):
        odo.T_heading_pelvis(obs)
    odo.reset(obs)
    assert odo.T_heading_pelvis(obs).shape == (4, 4)
    with pytest.raises(InvalidInputError):
        LearnedEndEffector(kin, {Hand.LEFT: eta})


def test_bad_checkpoint_and_config_are_refused(tmp_path):
    (tmp_path / "x.pt").write_text("not a checkpoint")
    with pytest.raises(InvalidInputError):
        load_model(tmp_path / "x.pt")
    with pytest.raises(InvalidInputError):
        load_model(tmp_path / "missing.pt")
    with pytest.raises(InvalidInputError):
        ModelConfig(kind="policy")


def test_start_anchored_pairs_begin_where_a_trajectory_starts(ds):
    from hero.estimation.learned import OdometryData

    d = OdometryData(ds, ModelConfig(kind="odometry", side="left"))
    starts = d.starts(d.train)
    np.testing.assert_array_equal(starts, [0, 200, 400])  # chunks of 200 steps, one segment each
    rng = np.random.default_rng(0)
    m, k = d.pairs(d.train, 4000, rng, start_fraction=1.0)
    assert set(m.tolist()) <= set(starts.tolist()) and np.all(k >= m) and np.all(d.traj[k] == d.traj[m])
    m, _ = d.pairs(d.train, 4000, rng, start_fraction=0.3)
    share = np.isin(m, starts).mean()
    assert 0.25 < share < 0.36  # 30 % anchored, plus the few uniform draws that land on a start
    m, _ = d.pairs(d.train, 4000, rng)
    assert np.isin(m, starts).mean() < 0.02


def test_odometry_training_also_reports_the_standing_start_error(ds):
    xi = train_model(ds, ModelConfig(kind="odometry", side="left", hidden=16, epochs=2, pairs_per_epoch=500))
    assert len(xi.history["val_start_translation_m"]) == 2
    with pytest.raises(InvalidInputError, match="start-anchor"):
        ModelConfig(kind="odometry", start_anchor_fraction=1.5)


@pytest.mark.parametrize("both_legs,imu", [(True, False), (True, True), (False, True)])
def test_loop_estimator_feeds_xi_the_inputs_it_was_trained_on(ds, both_legs, imu):
    from hero.estimation.learned import OdometryData, checkpoint_name, odometry_fk

    cfg = ModelConfig(
        kind="odometry", side="left", hidden=16, epochs=1, pairs_per_epoch=300, both_legs=both_legs, imu=imu
    )
    assert cfg.input_dim == 12 + 12 * both_legs + 6 * imu + 9
    assert checkpoint_name("odometry", "left", True, imu, both_legs) == (
        "odometry" + "_legs" * both_legs + "_imu" * imu + "_left"
    )
    xi = train_model(ds, cfg)
    d = OdometryData(ds, cfg)
    a = ds.arrays
    quat = np.array([0.99, 0.05, -0.08, 0.0]) / np.linalg.norm([0.99, 0.05, -0.08, 0.0])
    obs = [
        Proprioception(0.0, a["q"][i], np.zeros(29), {}, quat if i else np.array([1.0, 0, 0, 0]), np.zeros(3))
        for i in (0, 37)
    ]
    odo = LearnedLegOdometry(Kinematics(), xi)
    odo.reset(obs[0])
    kin = Kinematics()
    O_fk = odometry_fk(kin.T_pelvis_sole(Hand.LEFT, obs[0].q), kin.T_pelvis_sole(Hand.LEFT, obs[1].q))
    d.quat_imu = np.tile([1.0, 0, 0, 0], (len(ds), 1))
    d.quat_imu[37] = quat
    expected = xi.predict(d.features(np.array([0]), np.array([37]))[0], O_fk)
    np.testing.assert_allclose(odo.T_pelvis0_pelvis(obs[1]), expected, atol=1e-9)


def test_each_learned_odometry_of_the_reach_task_loads_the_xi_variant_it_names(ds, tmp_path):
    from hero.estimation.learned import checkpoint_name, load_learned_odometry
    from hero.tasks.reach import LEARNED_ODOMETRY_VARIANTS, ODOMETRIES

    assert set(LEARNED_ODOMETRY_VARIANTS) <= set(ODOMETRIES)
    for variant in LEARNED_ODOMETRY_VARIANTS.values():
        cfg = ModelConfig(kind="odometry", side="left", hidden=8, epochs=1, pairs_per_epoch=200, **variant)
        train_model(ds, cfg).save(tmp_path / f"{checkpoint_name('odometry', 'left', True, cfg.imu, cfg.both_legs)}.pt")
    for name, variant in LEARNED_ODOMETRY_VARIANTS.items():
        odo = load_learned_odometry(tmp_path, Kinematics(), **variant)
        assert (odo.model.config.imu, odo.model.config.both_legs) == (
            variant.get("imu", False),
            variant.get("both_legs", False),
        ), name
    assert LEARNED_ODOMETRY_VARIANTS["learned"] == {"both_legs": True, "imu": True}  # ours is the default ξ
    assert LEARNED_ODOMETRY_VARIANTS["learned_paper"] == {}
