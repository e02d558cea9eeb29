"""The planner's collision world: the G1 (fingers open) against itself and against box obstacles (tables, and
a perceived object as columns of boxes, :func:`column_boxes`).

Every checked geom pair is an explicit MuJoCo contact pair, so ``mj_collision`` tests exactly those pairs and
nothing else. A pair's contact margin is its required clearance when asking "is this configuration in
collision?" and the (larger) detection distance when asking "how far is the nearest obstacle?". Pairs that
are adjacent in the kinematic tree or already touch in the default standing pose are left out once, at
construction. The floor is not part of the world: feet on the floor are not collisions.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from hero.errors import InvalidInputError
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.model import RobotModel, build_robot_spec
from hero.sim.scene import SceneConfig, TableConfig

Box = tuple[tuple[float, float, float], tuple[float, float, float]]  # (centre, half-size) in the heading frame

_UPPER_ARM_LINKS = ("shoulder_roll_link", "shoulder_yaw_link")


@dataclass(frozen=True)
class CollisionConfig:
    """Clearances (m) a configuration must keep, and how pairs are chosen."""

    clearance: float = 0.02  # the authors' data_tools/hero_reach_generator.py: collision min distance 0.02 m
    upper_arm_clearance: float = 0.01  # hero_reach_generator.py: 0.01 m for the upper arm
    detection_distance: float = 0.12  # hero_reach_generator.py: collision detection distance 0.12 m
    # Clearance of the hand (wrist and fingers) from obstacles; None: ``clearance``. A grasp brings the
    # fingers within a centimetre of the table top, so grasping plans with a smaller one (ours).
    hand_obstacle_clearance: float | None = None
    # Pairs closer than (their clearance + this) in the default standing pose are treated as permanently
    # touching (e.g. the shoulder housings against the torso) and are not checked.
    standing_slack: float = 0.01

    def __post_init__(self) -> None:
        for name in ("clearance", "upper_arm_clearance", "standing_slack", "hand_obstacle_clearance"):
            v = getattr(self, name)
            if v is None and name == "hand_obstacle_clearance":
                continue
            if not 0.0 <= v <= 0.2:
                raise InvalidInputError(f"CollisionConfig.{name} must lie in [0, 0.2] m, got {v}")
        top = max(self.clearance, self.upper_arm_clearance)
        if not top < self.detection_distance <= 0.5:
            raise InvalidInputError(
                f"CollisionConfig.detection_distance must lie in ({top}, 0.5] m, got {self.detection_distance}"
            )


@dataclass(frozen=True)
class ContactReport:
    """One checked pair closer than the queried distance: geom names, signed distance and required clearance."""

    geom1: str
    geom2: str
    distance: float
    clearance: float
    pair: int = -1  # index of the checked pair (CollisionWorld.tolerating takes it)


def table_box(table: TableConfig) -> Box:
    """The (centre, half-size) box of a table, as the scene builds it."""
    return (
        (table.edge_x + table.depth / 2, table.center_y, table.height / 2),
        (table.depth / 2, table.width / 2, table.height / 2),
    )


def column_boxes(
    points: np.ndarray, floor_z: float, cell: float = 0.03, min_points: int = 3, margin: float = 0.0
) -> tuple[Box, ...]:
    """Boxes standing on ``floor_z`` that cover a point cloud (heading frame, m): the points are binned into
    ``cell``-wide columns, and each column with at least ``min_points`` points becomes a box spanning its
    points horizontally and reaching from the floor to its highest point — an object seen from above, whose
    hidden side is taken to go down to its support. ``margin`` grows each box sideways and upwards."""
    if not (np.isfinite(floor_z) and cell > 0 and 0.0 <= margin <= 0.2):
        raise InvalidInputError(
            f"column_boxes needs a finite floor, a positive cell and a margin in [0, 0.2] m, "
            f"got {floor_z}, {cell}, {margin}"
        )
    pts = np.asarray(points, float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1) & (pts[:, 2] > floor_z)]
    if not len(pts):
        return ()
    keys = np.floor(pts[:, :2] / cell).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    boxes = []
    for k in np.flatnonzero(counts >= min_points):
        col = pts[inverse.ravel() == k]
        lo, hi = col[:, :2].min(axis=0), col[:, :2].max(axis=0)
        half_xy = np.maximum((hi - lo) / 2, 0.002) + margin  # a column of one point still has some width
        top = col[:, 2].max() + margin
        boxes.append(((*((lo + hi) / 2), (floor_z + top) / 2), (*half_xy, (top - floor_z) / 2)))
    return tuple((tuple(float(v) for v in c), tuple(float(v) for v in h)) for c, h in boxes)


def _validate_box(box: Box) -> Box:
    try:
        center, half = (tuple(float(v) for v in part) for part in box)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"an obstacle box is ((cx, cy, cz), (hx, hy, hz)), got {box!r}") from exc
    if len(center) != 3 or len(half) != 3 or not np.all(np.isfinite(center + half)):
        raise InvalidInputError(f"an obstacle box is ((cx, cy, cz), (hx, hy, hz)) with finite values, got {box!r}")
    if min(half) <= 0.0:
        raise InvalidInputError(f"obstacle half-sizes must be positive, got {half}")
    return center, half  # type: ignore[return-value]


def _name_collision_geoms(spec: mujoco.MjSpec) -> dict[str, str]:
    """Name every colliding robot geom ``<body>:<k>`` (pairs refer to geoms by name) and switch off the
    contype/conaffinity broad phase, so that only explicit pairs are tested. Returns geom name -> body name."""
    body_of: dict[str, str] = {}
    count: dict[str, int] = {}
    for geom in spec.geoms:
        if geom.contype == 0 and geom.conaffinity == 0:
            continue
        body = geom.parent.name
        k = count.get(body, 0)
        count[body] = k + 1
        geom.name = f"{body}:{k}"
        geom.contype, geom.conaffinity = 0, 0
        body_of[geom.name] = body
    return body_of


def _obstacle_clearance(cfg: CollisionConfig, body: str) -> float:
    """Required distance between a robot body and an obstacle."""
    if cfg.hand_obstacle_clearance is not None and ("hand" in body or "wrist" in body):
        return cfg.hand_obstacle_clearance
    return _pair_clearance(cfg, body)


def _pair_clearance(cfg: CollisionConfig, *bodies: str) -> float:
    upper = any(k in b for b in bodies for k in _UPPER_ARM_LINKS)
    return cfg.upper_arm_clearance if upper else cfg.clearance


def _body_group(body: str) -> str:
    """legs / arm_left / arm_right (arm links, hand, fingers) / torso / pelvis."""
    for h in Hand:
        if body.startswith(f"{h.value}_"):
            return "legs" if any(k in body for k in ("hip", "knee", "ankle")) else f"arm_{h.value}"
    return "torso" if body == g1.TORSO_BODY else "pelvis"


def _is_checked(group_a: str, group_b: str) -> bool:
    if group_a == group_b:
        return False
    if group_a.startswith("arm_") or group_b.startswith("arm_"):
        return True  # an arm against anything outside itself
    return {group_a, group_b} == {"torso", "legs"}


@lru_cache(maxsize=8)
def _self_pairs(model_file: str | None, cfg: CollisionConfig) -> tuple[tuple[str, str, float], ...]:
    """The self-collision pairs to check, with their clearances: computed once per model and config from
    the default standing pose (fingers open), leaving out adjacent links and pairs that already touch."""
    spec = build_robot_spec(model_file, self_collision=True)
    body_of = _name_collision_geoms(spec)
    robot = RobotModel(spec.compile())
    m = robot.model
    has_geom = {m.body(b).id for b in body_of.values()}

    def collapsed_parent(b: int) -> int:
        p = int(m.body_parentid[b])
        while p != 0 and p not in has_geom:
            p = int(m.body_parentid[p])
        return p

    data = mujoco.MjData(m)
    data.qpos[:] = robot.standing_qpos()
    for h in Hand:
        data.qpos[robot.hands[h].qpos] = g1.hand_pose(h, 0.0)
    mujoco.mj_kinematics(m, data)

    names = list(body_of)
    pairs = []
    for i, na in enumerate(names):
        ba = m.body(body_of[na]).id
        for nb in names[i + 1 :]:
            bb = m.body(body_of[nb]).id
            if not _is_checked(_body_group(body_of[na]), _body_group(body_of[nb])):
                continue
            if collapsed_parent(ba) == bb or collapsed_parent(bb) == ba:
                continue  # adjacent links
            c = _pair_clearance(cfg, body_of[na], body_of[nb])
            touch = c + cfg.standing_slack
            if mujoco.mj_geomDistance(m, data, m.geom(na).id, m.geom(nb).id, touch, None) < touch:
                continue  # already touching in the standing pose
            pairs.append((na, nb, c))
    return tuple(pairs)


@dataclass(frozen=True)
class _SphereFilter:
    """Lower bounds on every checked pair's distance from bounding spheres: centre distance minus both
    radii for robot–robot pairs, exact point-to-box distance minus the robot geom's radius for obstacles
    (axis-aligned boxes in the heading frame). A pair whose bound reaches its clearance cannot collide."""

    pair_geoms: tuple[tuple[int, int], ...]  # the robot geom first; P pairs, self pairs then obstacle pairs
    clearance: np.ndarray  # (P,)
    self_a: np.ndarray  # (S,) the two robot geoms of each self pair
    self_b: np.ndarray
    self_ab: np.ndarray  # (2S,) self_a then self_b: one gather for both
    reach2: np.ndarray  # (P,) self_reach2 then box_reach2 (those two are views into it)
    self_reach2: np.ndarray  # (S,) (radius sum + clearance)²: closer centres may collide
    self_radii: np.ndarray  # (S,) radius sum
    box_geom: np.ndarray  # (B,) robot geom of each obstacle pair
    box_center: np.ndarray  # (B, 3)
    box_half: np.ndarray  # (B, 3)
    box_reach2: np.ndarray  # (B,) (radius + clearance)²
    box_radius: np.ndarray  # (B,)

    @staticmethod
    def build(model: mujoco.MjModel, obstacles: tuple[Box, ...], clearance: dict[frozenset, float]) -> _SphereFilter:
        """``clearance`` maps each pair's two geom ids to its clearance (the compiled pairs' order may differ
        from the order they were added in)."""
        boxes = {int(model.geom(f"obstacle_{k}").id): box for k, box in enumerate(obstacles)}
        rb = model.geom_rbound
        self_rows, box_rows = [], []
        for a, b in zip(model.pair_geom1.astype(int), model.pair_geom2.astype(int)):
            c = clearance[frozenset((int(a), int(b)))]
            if a in boxes:
                a, b = b, a
            (box_rows if b in boxes else self_rows).append((a, b, float(c)))
        rows = self_rows + box_rows
        S = np.array(self_rows, dtype=float).reshape(-1, 3)
        B = np.array(box_rows, dtype=float).reshape(-1, 3)
        sa, sb, bg = S[:, 0].astype(int), S[:, 1].astype(int), B[:, 0].astype(int)
        reach2 = np.concatenate(((rb[sa] + rb[sb] + S[:, 2]) ** 2, (rb[bg] + B[:, 2]) ** 2))
        return _SphereFilter(
            pair_geoms=tuple((int(a), int(b)) for a, b, _ in rows),
            clearance=np.array([c for _, _, c in rows], dtype=float),
            self_a=sa,
            self_b=sb,
            self_ab=np.concatenate((sa, sb)),
            reach2=reach2,
            self_reach2=reach2[: len(sa)],
            self_radii=rb[sa] + rb[sb],
            box_geom=bg,
            box_radius=rb[bg].copy(),
            box_center=np.array([boxes[int(b)][0] for b in B[:, 1]], dtype=float).reshape(-1, 3),
            box_half=np.array([boxes[int(b)][1] for b in B[:, 1]], dtype=float).reshape(-1, 3),
            box_reach2=reach2[len(sa) :],
        )

    def candidates(self, geom_xpos: np.ndarray, within: float | None = None) -> np.ndarray:
        """Indices (into ``pair_geoms``) of the pairs that may be closer than their clearance (or than
        ``within``), nearest bound first. The collision check's hot path: few array operations."""
        n = len(self.self_a)
        x = geom_xpos.take(self.self_ab, axis=0)
        d = x[:n]
        d -= x[n:]
        g = geom_xpos.take(self.box_geom, axis=0)
        g -= self.box_center
        np.abs(g, out=g)
        g -= self.box_half
        np.maximum(g, 0.0, out=g)
        slack = np.concatenate((np.einsum("ij,ij->i", d, d), np.einsum("ij,ij->i", g, g)))
        if within is None:
            slack -= self.reach2
        else:
            slack -= np.concatenate(((self.self_radii + within) ** 2, (self.box_radius + within) ** 2))
        close = np.flatnonzero(slack < 0.0)
        return close[np.argsort(slack[close])]


class CollisionWorld:
    """Self-collision and obstacle checks for a whole-body configuration (q_body, T_heading_pelvis).

    Self-collision checks each arm (links, hand, fingers) against the torso, pelvis, legs and the other arm,
    and the torso against the legs; every robot geom is checked against every obstacle box. Fingers are at
    the open pose. Not thread-safe: one MjData is reused for every query.
    """

    def __init__(
        self,
        obstacles: Iterable[TableConfig | Box] = (),
        *,
        tables: Iterable[TableConfig] = (),
        boxes: Iterable[Box] = (),
        config: CollisionConfig | None = None,
        model_file: str | os.PathLike | None = None,
    ):
        """``obstacles`` may mix tables and (centre, half-size) boxes; ``tables`` and ``boxes`` add more. A table that
        does not collide (``TableConfig.collides``) is no obstacle."""
        self.config = config or CollisionConfig()
        items = [o for o in (*obstacles, *tables, *boxes) if not (isinstance(o, TableConfig) and not o.collides)]
        self.obstacles: tuple[Box, ...] = tuple(
            table_box(o) if isinstance(o, TableConfig) else _validate_box(o) for o in items
        )
        model_key = None if model_file is None else str(model_file)
        pairs = list(_self_pairs(model_key, self.config))
        spec = build_robot_spec(model_file, self_collision=True)
        body_of = _name_collision_geoms(spec)
        for k, (center, half) in enumerate(self.obstacles):
            name = f"obstacle_{k}"
            spec.worldbody.add_geom(
                name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half), pos=list(center), contype=0, conaffinity=0
            )
            pairs += [(g, name, _obstacle_clearance(self.config, b)) for g, b in body_of.items()]
        for name1, name2, _ in pairs:
            spec.add_pair(geomname1=name1, geomname2=name2, margin=self.config.detection_distance)
        self.robot = RobotModel(spec.compile())
        self.model = self.robot.model
        self.data = mujoco.MjData(self.model)
        self._num_pairs = len(pairs)
        self._fingers_open = {h: g1.hand_pose(h, 0.0) for h in Hand}
        self._quat = np.zeros(4)
        for h in Hand:
            self.data.qpos[self.robot.hands[h].qpos] = self._fingers_open[h]
        clearance = {frozenset((self.model.geom(a).id, self.model.geom(b).id)): c for a, b, c in pairs}
        self._filter = _SphereFilter.build(self.model, self.obstacles, clearance)

    @classmethod
    def from_scene(cls, scene: SceneConfig, config: CollisionConfig | None = None) -> CollisionWorld:
        """The tables and boxes of a simulation scene (its floor is not an obstacle)."""
        return cls(tables=scene.tables, boxes=scene.boxes, config=config, model_file=scene.model_file)

    @property
    def num_pairs(self) -> int:
        return self._num_pairs

    # ------------------------------------------------------------------ queries
    def _pose(self, q_body: np.ndarray, T_heading_pelvis: np.ndarray) -> None:
        q_body = np.asarray(q_body, dtype=float)
        T = np.asarray(T_heading_pelvis, dtype=float)
        if q_body.shape != (29,) or T.shape != (4, 4):
            raise InvalidInputError(f"expected q_body (29,) and T_heading_pelvis (4, 4), got {q_body.shape}, {T.shape}")
        qpos = self.data.qpos
        f = self.robot.free_qpos
        qpos[f : f + 3] = T[:3, 3]
        mujoco.mju_mat2Quat(self._quat, T[:3, :3].ravel())
        qpos[f + 3 : f + 7] = self._quat
        self.robot.body.write_qpos(qpos, q_body)  # the fingers stay open: set once in __init__
        mujoco.mj_kinematics(self.model, self.data)

    def in_collision(self, q_body: np.ndarray, T_heading_pelvis: np.ndarray) -> bool:
        """True when any checked pair is closer than its clearance (or penetrates).

        Bounding spheres (and the exact point-to-box distance for obstacles) rule out most pairs at once;
        only the rest get MuJoCo's exact distance, nearest first, stopping at the first pair too close.
        Same answer as ``contacts(...) != []`` (tests check this)."""
        self._pose(q_body, T_heading_pelvis)
        f, m, d = self._filter, self.model, self.data
        for k in f.candidates(d.geom_xpos).tolist():
            a, b = f.pair_geoms[k]
            c = f.clearance.item(k)
            if mujoco.mj_geomDistance(m, d, a, b, c, None) < c:
                return True
        return False

    @contextmanager
    def tolerating(
        self, reports: list[ContactReport], slack: float = 0.002, max_penetration: float = 0.0
    ) -> Iterator[None]:
        """Within the block, the reported pairs need only (their distance − ``slack``) instead of their
        clearance: a start that tracking left inside a clearance, or touching (fingers resting on the table
        top), can still be planned away from without coming any nearer. Pairs that would then be allowed to
        penetrate deeper than ``max_penetration`` (m) are not tolerated (InvalidInputError)."""
        f = self._filter
        ks = np.array([r.pair for r in reports], dtype=int)
        if np.any(ks < 0):
            raise InvalidInputError("only reports from CollisionWorld.contacts can be tolerated")
        if not 0.0 <= max_penetration <= 0.05:
            raise InvalidInputError(f"max_penetration must lie in [0, 0.05] m, got {max_penetration}")
        if any(r.distance - slack <= -max_penetration for r in reports):
            raise InvalidInputError(
                f"pairs that touch or penetrate deeper than {100 * max_penetration:.1f} cm cannot be tolerated"
            )
        saved = (f.clearance[ks].copy(), f.self_reach2.copy(), f.box_reach2.copy())
        try:
            for r in reports:
                f.clearance[r.pair] = min(f.clearance[r.pair], r.distance - slack)
            n_self = len(f.self_a)
            for k in ks:
                if k < n_self:
                    f.self_reach2[k] = (f.self_radii[k] + f.clearance[k]) ** 2
                else:
                    f.box_reach2[k - n_self] = (f.box_radius[k - n_self] + f.clearance[k]) ** 2
            yield
        finally:
            f.clearance[ks], f.self_reach2[:], f.box_reach2[:] = saved

    def pose(self, q_body: np.ndarray, T_heading_pelvis: np.ndarray) -> None:
        """Place the model in a configuration without checking it (``palm_poses`` then reads it)."""
        self._pose(q_body, T_heading_pelvis)

    def palm_poses(self) -> dict[Hand, np.ndarray]:
        """Heading-frame palm poses (4×4) of the configuration last queried."""
        out = {}
        for h in Hand:
            T = np.eye(4)
            site = self.robot.palm_site[h]
            T[:3, :3] = self.data.site_xmat[site].reshape(3, 3)
            T[:3, 3] = self.data.site_xpos[site]
            out[h] = T
        return out

    def contacts(
        self, q_body: np.ndarray, T_heading_pelvis: np.ndarray, within: float | None = None
    ) -> list[ContactReport]:
        """Checked pairs closer than their clearance (``within=None``) or than ``within`` metres, nearest first,
        with MuJoCo's exact distance (the same test as :meth:`in_collision`)."""
        self._pose(q_body, T_heading_pelvis)
        f, m, d = self._filter, self.model, self.data
        out = []
        for k in f.candidates(d.geom_xpos, within):
            a, b = f.pair_geoms[k]
            limit = f.clearance[k] if within is None else float(within)
            dist = mujoco.mj_geomDistance(m, d, a, b, limit, None)
            if dist < limit:
                out.append(ContactReport(m.geom(a).name, m.geom(b).name, float(dist), float(f.clearance[k]), int(k)))
        return sorted(out, key=lambda r: r.distance)

    def min_distance(self, q_body: np.ndarray, T_heading_pelvis: np.ndarray) -> float:
        """Smallest signed distance (m, negative = penetration) over the checked pairs, capped at the
        detection distance."""
        reports = self.contacts(q_body, T_heading_pelvis, within=self.config.detection_distance)
        return min([r.distance for r in reports], default=self.config.detection_distance)

    def min_clearance(self, q_body: np.ndarray, T_heading_pelvis: np.ndarray) -> float:
        """Smallest (distance − required clearance) over the checked pairs; negative means in collision."""
        reports = self.contacts(q_body, T_heading_pelvis, within=self.config.detection_distance)
        base = self.config.detection_distance - max(self.config.clearance, self.config.upper_arm_clearance)
        return min([r.distance - r.clearance for r in reports], default=base)
