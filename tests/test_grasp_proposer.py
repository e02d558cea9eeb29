"""Antipodal grasp proposals on a rendered object: antipodal within the cone, jaw width = the object's
diameter, clear of the table; the Dex-3's span; the AnyGrasp adapter's conversion."""

import sys
import types

import mujoco
import numpy as np
import pytest

from _perception_scene import placed, to_world, truth
from hero.errors import HeroError, InvalidInputError, PerceptionError
from hero.perception.grasp_proposer import (
    AntipodalConfig,
    AntipodalGraspProposer,
    AnyGraspProposer,
    Grasp,
    GraspContext,
    GraspProposer,
    fit_circle,
    fit_rectangle,
)
from hero.perception.pointcloud import cloud_from_frame, support_height
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.model import RobotModel

# where each object stands (x, y, yaw in the heading frame; the table's near edge 0.33 m ahead)
CAN = ("coke_can", 0.447, -0.098, -0.54)
BOOK = ("purple_book", 0.44, -0.14, 0.43)
OLIVE_OIL = ("olive_oil_bottle", 0.412, 0.214, 1.71)
CHIPS = ("chip_can", 0.474, 0.079, 1.66)
CUBE = ("orange_cube", 0.437, 0.093, -2.04)
# a standing game cartridge on the short table, its long axis pointing at the camera (bearing 29°): its 3.3 cm edge
# faces the camera and its broad faces are barely seen
CARTRIDGE_EDGE_ON = ("game_cartridge", 0.413, 0.196, 0.50)
# ... and on the standard table with its broad face turned to the camera
CARTRIDGE_BROADSIDE = ("game_cartridge", 0.464, 0.208, -1.45)


def _context(obj, table_height=0.74):
    setup, plant, frame = placed((obj,), table_height)
    mask = truth(plant)[obj[0]]
    obj, rest = cloud_from_frame(frame, mask), cloud_from_frame(frame, ~mask, stride=2)
    h = support_height(rest.points, obj.points, frame.up_base)
    return setup, plant, GraspContext(obj.points, rest.points, frame.T_base_camera[:3, 3], frame.up_base, h)


@pytest.fixture(scope="module")
def can_grasps():
    setup, plant, ctx = _context(CAN)
    proposer = AntipodalGraspProposer()
    assert isinstance(proposer, GraspProposer)
    return setup, plant, ctx, proposer, proposer.propose(ctx)


def test_grasps_on_a_rendered_can_are_antipodal_and_as_wide_as_the_can(can_grasps):
    setup, plant, ctx, proposer, grasps = can_grasps
    assert len(grasps) >= 50
    can = setup.placement("coke_can")
    cone = np.degrees(np.arctan(proposer.cfg.friction_coefficient))
    side = [g for g in grasps if abs(g.closing_axis @ ctx.up) < 0.2]  # closing across the can's side
    assert len(side) >= 20
    for g in side:
        for s in (-1, 1):
            contact = to_world(plant, g.position + s * g.closing_axis * g.width / 2)
            radial = contact[:2] - [can.x, can.y]
            assert np.linalg.norm(radial) == pytest.approx(0.03, abs=0.008)  # on the can's surface (r = 3 cm)
            if 0.01 < contact[2] - can.z < 0.11:  # on the side wall: the true normal is radial
                axis_w = plant.privileged.pelvis_pose()[:3, :3] @ (s * g.closing_axis)
                ang = np.degrees(
                    np.arccos(np.clip(axis_w[:2] @ radial / np.linalg.norm(axis_w[:2]) / np.linalg.norm(radial), -1, 1))
                )
                assert ang <= cone + 10.0
    widths = np.array([g.width for g in side])
    assert np.median(widths) == pytest.approx(0.06, abs=0.005) and widths.max() <= 0.065
    assert all(a.score >= b.score for a, b in zip(grasps, grasps[1:]))
    assert all(0.0 <= g.score <= 1.0 for g in grasps)


def test_no_gripper_reaches_into_the_table(can_grasps):
    _, _, ctx, proposer, grasps = can_grasps
    lo, hi = proposer._gripper_boxes(np.array([g.width for g in grasps]))
    corners = np.stack(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij"), -1).reshape(8, 3)
    for g, l, h in zip(grasps, lo, hi):
        pts = (l[:, None] + corners[None] * (h - l)[:, None]).reshape(-1, 3) @ g.T_base_grasp[:3, :3].T + g.position
        assert (pts @ ctx.up).min() >= ctx.support_height + proposer.cfg.table_clearance - 1e-9
        R = g.T_base_grasp[:3, :3]
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-6) and np.linalg.det(R) == pytest.approx(1.0)


def test_a_thin_upright_book_gets_grasps_across_its_thickness():
    setup, plant, ctx = _context(BOOK)
    grasps = AntipodalGraspProposer().propose(ctx)
    assert grasps and min(g.width for g in grasps) < 0.03  # 2.4 cm thick, seen from one side only


def test_points_where_the_fingers_would_go_block_those_grasps(can_grasps):
    setup, plant, ctx, proposer, grasps = can_grasps
    can = setup.placement("coke_can")
    T_base_world = np.linalg.inv(plant.privileged.pelvis_pose())
    ang, z = np.meshgrid(np.linspace(0, 2 * np.pi, 90), np.linspace(0.005, 0.10, 20))
    # a sleeve 4 cm from the can's axis, up to 10 cm: where the fingers of every side grasp would close
    sleeve = np.c_[
        can.x + 0.04 * np.cos(ang.ravel()), can.y + 0.04 * np.sin(ang.ravel()), can.z + z.ravel(), np.ones(ang.size)
    ]
    sleeve_base = (sleeve @ T_base_world.T)[:, :3]
    blocked = proposer.propose(
        GraspContext(
            ctx.object_points, np.r_[ctx.scene_points, sleeve_base], ctx.camera_position, ctx.up, ctx.support_height
        )
    )
    assert len(blocked) < len(grasps)
    for g in blocked:  # what is left closes above the sleeve
        assert to_world(plant, g.position)[2] - can.z > 0.10 - proposer.cfg.finger_half_height


def test_fit_circle_recovers_an_arc_and_rejects_a_filled_disc():
    rng = np.random.default_rng(0)
    t = rng.uniform(-1.2, 1.2, 60)  # a 140° arc, as one camera sees a can's front
    arc = np.c_[0.3 + 0.0475 * np.cos(t), -0.1 + 0.0475 * np.sin(t)] + rng.normal(0, 3e-4, (60, 2))
    centre, r, rms = fit_circle(arc)
    assert np.allclose(centre, [0.3, -0.1], atol=2e-3) and r == pytest.approx(0.0475, abs=1.5e-3) and rms < 5e-4
    disc = rng.uniform(-0.04, 0.04, (200, 2))
    disc = disc[np.linalg.norm(disc, axis=1) < 0.04]
    assert fit_circle(disc)[2] > AntipodalConfig().round_max_rms  # a top face is no round cross-section


def test_round_completion_gives_a_wide_bottle_body_grasps_from_either_side():
    setup, plant, ctx = _context(OLIVE_OIL)

    def body_grasps(cfg):  # horizontal, across the 9.5 cm body (4–18 cm up), approaching from +y / −y
        out = {1: 0, -1: 0}
        for g in AntipodalGraspProposer(cfg).propose(ctx):
            h = g.position @ ctx.up - ctx.support_height
            if abs(g.approach @ ctx.up) < 0.1 and g.width >= 0.08 and 0.04 <= h <= 0.18 and abs(g.approach[1]) > 0.3:
                out[int(np.sign(g.approach[1]))] += 1
        return out

    with_round = body_grasps(AntipodalConfig())
    assert min(with_round.values()) >= 1
    without = body_grasps(AntipodalConfig(round_max_rms=1e-9))  # no slice fits: the prism completion alone
    assert min(without.values()) == 0  # its jaw axes follow the view, so one side has no grasp at all


def test_round_grasps_prefer_the_middle_of_a_tall_can():
    setup, plant, ctx = _context(CHIPS)  # 23 cm tall, 7.9 cm across

    def best_height(cfg):  # of the best-scoring round (diameter-wide) grasp
        p = AntipodalGraspProposer(cfg)
        g = max((g for g in p.propose(ctx) if g.width >= 0.075), key=lambda g: g.score)
        return g.position @ ctx.up - ctx.support_height

    assert best_height(AntipodalConfig()) == pytest.approx(0.115, abs=0.03)
    assert best_height(AntipodalConfig(round_height_penalty=0.0)) < 0.06  # unpenalised ties: the lowest slice


def test_fit_rectangle_finds_a_turned_box_top_and_a_disc_fills_less():
    rng = np.random.default_rng(1)
    top = rng.uniform([-0.0525, -0.0165], [0.0525, 0.0165], (300, 2))  # a game cartridge's 10.5 × 3.3 cm top
    t = 0.6
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    centre, axes, half, fill = fit_rectangle(top @ R.T + [0.4, 0.1])
    assert np.allclose(centre, [0.4, 0.1], atol=2e-3)
    assert np.allclose(half, [0.0165, 0.0525], atol=2e-3)
    assert abs(axes[0] @ R[:, 1]) == pytest.approx(1.0, abs=1e-3)  # the short side first
    assert fill > 0.9
    a, r = rng.uniform(0, 2 * np.pi, 400), 0.03 * np.sqrt(rng.uniform(0, 1, 400))
    assert fit_rectangle(np.c_[r * np.cos(a), r * np.sin(a)])[3] < AntipodalConfig().box_min_fill  # about π/4
    assert fit_rectangle(np.c_[np.linspace(0, 0.1, 5), np.zeros(5)])[3] == 0.0  # collinear: no rectangle


def test_box_completion_grasps_an_edge_on_cartridge_across_its_thickness():
    """The standing cartridge's 3.3 cm edge faces the camera and its broad faces are barely seen, so the prism
    completion pairs only across its 10.5 cm width (no grasp fits the jaw). The box fitted to its top gives pairs
    across the thickness, closing near the end the jaw comes from."""
    setup, plant, ctx = _context(CARTRIDGE_EDGE_ON, 0.56)
    cart = setup.placement("game_cartridge")
    thickness_axis = np.array([-np.sin(cart.yaw), np.cos(cart.yaw), 0.0])  # the object's y (3.3 cm) in the world
    T_world_base = plant.privileged.pelvis_pose()

    def across_thickness(cfg):
        out = []
        for g in AntipodalGraspProposer(cfg).propose(ctx):
            if abs((T_world_base[:3, :3] @ g.closing_axis) @ thickness_axis) > 0.95 and g.width < 0.04:
                out.append(g)
        return out

    assert not across_thickness(AntipodalConfig(box_min_points=10**9))  # box completion off
    grasps = across_thickness(AntipodalConfig())
    assert grasps and all(g.width == pytest.approx(0.033, abs=0.004) for g in grasps)
    level = [g for g in grasps if abs(g.approach @ ctx.up) < 0.1]
    assert level, "a table-parallel approach along the cartridge's length"
    for g in level:  # its contacts lie within a finger's reach of the cartridge's near end
        along = np.array([np.cos(cart.yaw), np.sin(cart.yaw), 0.0])
        c = to_world(plant, g.position)[:2] - [cart.x, cart.y]
        assert 0.0525 - abs(c @ along[:2]) < 0.035


def test_no_grasp_spans_a_box_side_wider_than_the_jaw():
    """The cartridge's broad face is turned to the camera, and the prism completion paired it across its 10.5 cm
    width at 10 cm, just inside the jaw's limit (the fingers pushed it over). The box fitted to its top is 10.5 cm
    along that side, which the jaw cannot span: no grasp is kept there."""
    setup, plant, ctx = _context(CARTRIDGE_BROADSIDE)
    cart = setup.placement("game_cartridge")
    T_world_base = plant.privileged.pelvis_pose()
    length_axis = np.array([np.cos(cart.yaw), np.sin(cart.yaw), 0.0])  # the object's x (10.5 cm) in the world

    def across_width(cfg):
        return [
            g
            for g in AntipodalGraspProposer(cfg).propose(ctx)
            if abs((T_world_base[:3, :3] @ g.closing_axis) @ length_axis) > 0.9
        ]

    assert across_width(AntipodalConfig(box_min_points=10**9))  # without the box: 9.7–10 cm wide pairs
    assert not across_width(AntipodalConfig())


def test_no_top_down_grasp_puts_the_palm_inside_a_tall_box():
    """The box's inside gives no depth points; the wrist's approach corridor stops a top-down grasp low on
    the 16.5 cm cartridge, whose palm would be inside it."""
    setup, plant, ctx = _context(CARTRIDGE_EDGE_ON, 0.56)
    top = ctx.object_points @ ctx.up
    cfg = AntipodalConfig()

    def low_top_down(c):
        return [
            g
            for g in AntipodalGraspProposer(c).propose(ctx)
            if g.approach @ ctx.up < -0.9 and g.position @ ctx.up < top.max() - c.finger_back - 0.01
        ]

    assert low_top_down(AntipodalConfig(approach_corridor=1e-6))  # without the corridor they pass
    assert not low_top_down(cfg)


def test_a_box_has_no_round_cross_section():
    _, _, ctx = _context(CUBE)
    p = AntipodalGraspProposer()
    assert len(p._round_pairs(ctx.object_points, ctx.up, ctx.camera_position, ctx.support_height)[0]) == 0


def test_round_chords_stay_inside_the_friction_cone():
    with pytest.raises(InvalidInputError, match="friction cone"):
        AntipodalConfig(round_offsets=(0.0, 0.7))


@pytest.mark.parametrize("z_up", [True, False])
def test_a_pitched_grasp_keeps_its_contacts_and_approaches_more_steeply(z_up):
    T = np.eye(4)
    if not z_up:  # the same level jaw with its closing axis reversed: z points down
        T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.4, -0.1, 0.05]
    g = Grasp(T, 0.07, 0.6)
    p = g.pitched_down(np.deg2rad(30.0), np.array([0.0, 0.0, 1.0]))
    assert np.allclose(p.position, g.position) and np.allclose(p.closing_axis, g.closing_axis)
    assert p.width == g.width and p.score == g.score
    assert p.approach[2] == pytest.approx(-0.5)  # 30° below the horizontal
    R = p.T_base_grasp[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)


def test_jaw_span_fits_the_open_dex3():
    model = RobotModel.load().model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    r = RobotModel(model)
    data.qpos[r.hands[Hand.RIGHT].qpos] = g1.hand_pose(Hand.RIGHT, 0.0)
    mujoco.mj_kinematics(model, data)

    def verts(body):
        out = []
        for gid in range(model.ngeom):
            if model.geom_bodyid[gid] == model.body(body).id and model.geom_type[gid] == mujoco.mjtGeom.mjGEOM_MESH:
                m = model.geom_dataid[gid]
                v = model.mesh_vert[model.mesh_vertadr[m] : model.mesh_vertadr[m] + model.mesh_vertnum[m]]
                out.append(v @ data.geom_xmat[gid].reshape(3, 3).T + data.geom_xpos[gid])
        return np.concatenate(out)

    thumb = verts("right_hand_thumb_2_link")
    fingers = np.concatenate([verts("right_hand_index_1_link"), verts("right_hand_middle_1_link")])
    from scipy.spatial import cKDTree

    aperture = cKDTree(fingers).query(thumb)[0].min()
    assert AntipodalConfig().max_width <= aperture <= 0.12


def test_too_few_points_is_an_error():
    with pytest.raises(PerceptionError, match="too few"):
        AntipodalGraspProposer().propose(
            GraspContext(np.zeros((3, 3)), np.zeros((0, 3)), np.ones(3), np.array([0, 0, 1.0]), 0.0)
        )


def test_anygrasp_adapter_converts_and_masks_the_sdks_grasps(monkeypatch, tmp_path):
    with pytest.raises(HeroError, match="gsnet"):
        AnyGraspProposer(tmp_path / "ck.tar", np.eye(4)).propose(
            GraspContext(np.zeros((10, 3)), np.zeros((0, 3)), np.zeros(3), np.array([0, 0, 1.0]), 0.0)
        )

    class FakeGroup:  # the SDK's GraspGroup fields
        translations = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 1.0]])
        rotation_matrices = np.stack([np.eye(3), np.eye(3)])
        widths = np.array([0.05, 0.06])
        scores = np.array([0.7, 0.9])

        def __len__(self):
            return 2

    class FakeAnyGrasp:
        def __init__(self, cfg):
            self.cfg = cfg

        def load_net(self):
            pass

        def get_grasp(self, points, colors, **kw):
            assert points.dtype == np.float32 and points.shape[1] == 3
            return FakeGroup(), None

    monkeypatch.setitem(sys.modules, "gsnet", types.SimpleNamespace(AnyGrasp=FakeAnyGrasp))
    (tmp_path / "ck.tar").write_bytes(b"x")
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.0, 0.5]
    obj = np.array([[0.1, 0.0, 1.5], [0.11, 0.0, 1.5]])  # near the first grasp only (camera z = 1 → base z 1.5)
    out = AnyGraspProposer(tmp_path / "ck.tar", T).propose(
        GraspContext(obj, np.zeros((0, 3)), T[:3, 3], np.array([0, 0, 1.0]), 0.0)
    )
    assert len(out) == 1 and np.allclose(out[0].position, [0.1, 0.0, 1.5]) and out[0].width == 0.05
