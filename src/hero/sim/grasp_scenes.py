"""Grasping scenes: the paper's two table setups, its ten testing scenes, five cluttered layouts and the
red/green apple language pair (paper §5.1, appendix "Testing Scenes Details" and "Language Sensitivity").

A setup is a table, the placed objects, the language query and the object it names. The robot stands
at the origin facing +x (the plant's start), so the world frame is the heading frame; the table's near
edge is 10–20 cm in front of the robot's toes (paper §5.1: "Each trial starts 10-20 cm from a table").
Placement is randomised from an explicit seed.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field

import numpy as np

from hero.errors import InvalidInputError
from hero.sim.camera import HeadCameraConfig, HeadCameraMount
from hero.sim.object_motion import ObjectSlide
from hero.sim.objects import (
    GRASP_FRICTION_CONE,
    GRASP_IMPRATIO,
    TABLE1_OBJECTS,
    ObjectPlacement,
    ObjectsBuilder,
    get_object,
)
from hero.sim.scene import SceneConfig, TableConfig

TABLE_STANDARD = 0.74  # m, paper §5 Fig. 4 (a): standard table
TABLE_SHORT = 0.56  # m, paper §5 Fig. 4 (b): short table
TOE_LINE = (
    0.12  # m ahead of the heading origin (authors' data_tools/reach_specs.py: table edge = toe line 0.12 m + gap)
)
ROBOT_TABLE_GAP = (0.10, 0.20)  # m from the toes to the table edge (paper §5.1)
# The default pose holds the fingertips 0.29 m ahead of the heading origin (the ankles), 0.58–0.70 m high: a table edge
# nearer than that would start the trial with the fingers inside the table, so the edge keeps this gap (ours).
HANDS_FRONT = 0.29
HANDS_TABLE_GAP = 0.03
# Object centres: this far behind the table edge (m) and this far to the side (|y|, m) — inside the
# reach benchmark's workspace (the authors' data_tools/reach_specs.py: x 0.30–0.50, |y| 0.10–0.35 in the heading
# frame).
DEPTH_RANGE = (0.08, 0.16)
SIDE_RANGE = (0.06, 0.24)
MIN_GAP = 0.03  # m between the footprints of two objects
# Objects whose grasp is on one side are turned that side towards the robot, within this yaw range (rad;
# yaw 0 puts the object's −x side towards the robot): the kettle's handle (ours).
FACING: dict[str, tuple[float, float]] = {"kettle": (-0.6, 0.6)}


@dataclass(frozen=True)
class TestingScene:
    """One row of the paper's "Testing scenes, table heights, language queries" table."""

    name: str
    location: str
    table_height: float
    query: str
    target: str
    distractors: tuple[str, ...]  # ours: a few other catalogue objects share the table


TESTING_SCENES: tuple[TestingScene, ...] = (
    TestingScene("corridor", "CSL Studio @ UIUC", 0.43, "kettle", "kettle", ("orange", "book")),
    TestingScene("office_lounge", "CSL Studio @ UIUC", 0.48, "toy dog", "toy_dog", ("broccoli", "black_can")),
    TestingScene(
        "building_cafe",
        "Siebel CS Building @ UIUC",
        0.72,
        "Starbucks coffee",
        "starbucks_coffee",
        ("water_bottle", "orange"),
    ),
    TestingScene("office", "CSL Studio @ UIUC", 0.74, "orange mug", "orange_mug", ("book", "green_apple")),
    TestingScene(
        "building_lounge", "Siebel CS Building @ UIUC", 0.74, "water bottle", "water_bottle", ("black_can", "carrot")
    ),
    TestingScene("office_kitchenette", "CSL Studio @ UIUC", 0.74, "green apple", "green_apple", ("orange_mug", "spam")),
    TestingScene(
        "building_den",
        "Siebel CS Building (RM 3333) @ UIUC",
        0.74,
        "purple book",
        "purple_book",
        ("orange", "starbucks_coffee"),
    ),
    TestingScene("robotics_lab", "CSL Studio @ UIUC", 0.86, "helicopter", "helicopter", ("robot_hand", "black_can")),
    TestingScene("office_kitchen", "CSL Studio @ UIUC", 0.87, "spam", "spam", ("orange_mug", "green_apple")),
    TestingScene(
        "classroom",
        "Siebel CS Building (RM 1302) @ UIUC",
        0.92,
        "cleaner bottle",
        "cleaner_bottle",
        ("book", "water_bottle"),
    ),
)


@dataclass(frozen=True)
class ClutterLayout:
    """A cluttered table (paper §5.1 "5 Cluttered Layouts"; its layouts are photographs, these are ours):
    the target among distractors, several of the same kind, so the query has to be read."""

    name: str
    query: str
    target: str
    distractors: tuple[str, ...]
    table_height: float = TABLE_STANDARD


CLUTTER_LAYOUTS: tuple[ClutterLayout, ...] = (
    ClutterLayout("clutter_cans", "red coke can", "coke_can", ("black_can", "chip_can", "water_bottle")),
    ClutterLayout("clutter_fruit", "red apple", "red_apple", ("green_apple", "orange", "orange_cube")),
    ClutterLayout("clutter_bottles", "hand soap", "hand_soap", ("cleaner_bottle", "olive_oil_bottle", "water_bottle")),
    ClutterLayout("clutter_toys", "red piranha plant", "piranha_plant", ("toy_dog", "carrot", "estop_button")),
    ClutterLayout(
        "clutter_desk", "game cartridge", "game_cartridge", ("spam", "orange_mug", "robot_hand"), TABLE_SHORT
    ),
)

# The language pair of the appendix "Language Sensitivity": both apples on the table, one queried.
LANGUAGE_PAIRS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "apple_pair_red": ("red apple", "red_apple", ("green_apple",)),
    "apple_pair_green": ("green apple", "green_apple", ("red_apple",)),
}

TABLE_SETUPS: dict[str, float] = {"standard": TABLE_STANDARD, "short": TABLE_SHORT}

# Moving-object scenes (paper appendix "Moving Object Grasping"): a person slides the object 10–20 cm along the
# table while the robot reaches (ours: placed to one side and slid towards the midline, so it stays in reach of the
# same hand and in the head camera's view; slid outwards it leaves the view, as the paper notes of its field of view).
MOVING_SCENES: dict[str, tuple[str, float]] = {
    "moving_coke_can": ("coke_can", TABLE_STANDARD),
    "moving_chip_can": ("chip_can", TABLE_STANDARD),
    "moving_orange_cube": ("orange_cube", TABLE_STANDARD),
    "moving_hand_soap": ("hand_soap", TABLE_STANDARD),
    "moving_water_bottle": ("water_bottle", TABLE_SHORT),
}
MOVING_SIDE_RANGE = (0.18, 0.24)  # m, |y| of the object before it slides
MOVING_DISTANCE = (0.10, 0.14)  # m, along the table towards the midline (paper: 10–20 cm)
MOVING_START = (0.5, 1.5)  # s after the robot starts moving
MOVING_DURATION = 1.0  # s


def scene_names() -> tuple[str, ...]:
    return (
        tuple(TABLE_SETUPS)
        + tuple(s.name for s in TESTING_SCENES)
        + tuple(c.name for c in CLUTTER_LAYOUTS)
        + tuple(LANGUAGE_PAIRS)
        + tuple(MOVING_SCENES)
    )


@dataclass(frozen=True)
class GraspSetup:
    """A table with placed objects, the query and the object it names (the judge's ground truth)."""

    name: str
    query: str
    target: str
    table: TableConfig
    placements: tuple[ObjectPlacement, ...]
    seed: int = 0
    motion: ObjectSlide | None = None  # the target slides along the table during the reach (moving scenes)

    def placement(self, name: str) -> ObjectPlacement:
        for p in self.placements:
            if p.name == name:
                return p
        raise InvalidInputError(f"object {name!r} is not in scene {self.name!r}")

    def scene_config(self, camera: HeadCameraConfig | None = None, **kw) -> SceneConfig:
        """A SceneConfig with the table, the objects and the head camera (extra SceneConfig fields in kw)."""
        kw = {"friction_cone": GRASP_FRICTION_CONE, "impratio": GRASP_IMPRATIO} | kw  # objects' contact model
        return SceneConfig(
            tables=(self.table,),
            builders=(ObjectsBuilder(self.placements), HeadCameraMount(camera or HeadCameraConfig())),
            **kw,
        )

    def describe(self) -> dict:
        return {
            "scene": self.name,
            "query": self.query,
            "target": self.target,
            "seed": self.seed,
            "table_height_m": self.table.height,
            "table_edge_x_m": round(self.table.edge_x, 4),
            "objects": [
                {"name": p.name, "x": round(p.x, 4), "y": round(p.y, 4), "yaw_rad": round(p.yaw, 4)}
                for p in self.placements
            ],
            **(
                {
                    "slide": {
                        "start_s": round(self.motion.start, 3),
                        "duration_s": self.motion.duration,
                        "displacement_m": [round(v, 4) for v in self.motion.displacement],
                    }
                }
                if self.motion
                else {}
            ),
        }


@dataclass
class _Placer:
    rng: np.random.Generator
    edge_x: float
    table: TableConfig
    placed: list[tuple[str, float, float, float]] = field(default_factory=list)  # name, x, y, radius

    def fits(self, name: str, x: float, y: float) -> bool:
        r = get_object(name).footprint_radius
        t = self.table
        if x - r < t.edge_x + 0.01 or x + r > t.edge_x + t.depth - 0.01 or abs(y - t.center_y) + r > t.width / 2 - 0.01:
            return False
        return all(math.hypot(x - px, y - py) >= r + pr + MIN_GAP for _, px, py, pr in self.placed)

    def put(self, name: str, x: float, y: float) -> ObjectPlacement:
        self.placed.append((name, x, y, get_object(name).footprint_radius))
        yaw = float(self.rng.uniform(*FACING.get(name, (-math.pi, math.pi))))
        return ObjectPlacement(name, x, y, self.table.height, yaw)

    def target(self, name: str, side_range: tuple[float, float] = SIDE_RANGE) -> ObjectPlacement:
        r = get_object(name).footprint_radius
        for _ in range(200):
            x = self.edge_x + max(float(self.rng.uniform(*DEPTH_RANGE)), r + 0.02)
            y = float(self.rng.choice([-1.0, 1.0]) * self.rng.uniform(*side_range))
            if self.fits(name, x, y):
                return self.put(name, x, y)
        raise InvalidInputError(f"could not place {name!r} on the table")  # pragma: no cover

    def near(self, name: str, anchor: tuple[float, float], spread: float) -> ObjectPlacement:
        """A distractor within ``spread`` of ``anchor`` (clutter), or anywhere on the front of the table."""
        for _ in range(2000):
            ang = self.rng.uniform(-math.pi, math.pi)
            dist = self.rng.uniform(0.0, spread)
            x, y = anchor[0] + dist * math.cos(ang), anchor[1] + dist * math.sin(ang)
            if self.fits(name, x, y):
                return self.put(name, x, y)
        raise InvalidInputError(f"could not place distractor {name!r} in the layout")


def place_objects(
    rng: np.random.Generator,
    height: float,
    target: str,
    distractors: tuple[str, ...] = (),
    spread: float = 0.40,
    side_range: tuple[float, float] = SIDE_RANGE,
) -> tuple[TableConfig, list[ObjectPlacement]]:
    """A table ``height`` high 10–20 cm from the robot's toes, the target on its front within ``side_range`` of the
    midline, and the distractors (largest first) within ``spread`` of it, all drawn from ``rng``."""
    gap = float(rng.uniform(*ROBOT_TABLE_GAP))
    table = TableConfig(height=height, edge_x=max(TOE_LINE + gap, HANDS_FRONT + HANDS_TABLE_GAP))
    placer = _Placer(rng, table.edge_x, table)
    placements = [placer.target(target, side_range)]
    anchor = (placements[0].x, placements[0].y)
    for d in sorted(distractors, key=lambda n: -get_object(n).footprint_radius):  # the largest first
        placements.append(placer.near(d, anchor, spread))
    return table, placements


def make_setup(scene: str, seed: int = 0, target: str | None = None, table_height: float | None = None) -> GraspSetup:
    """The setup called ``scene`` (see :func:`scene_names`) with placement drawn from ``seed``.

    ``standard`` / ``short`` are the paper's Table 1 tables with one object (``target``, default the coke
    can); the others fix their own query and objects. ``table_height`` overrides the scene's table.
    """
    names = scene_names()
    if scene not in names:
        raise InvalidInputError(f"unknown scene {scene!r}; valid scenes: {', '.join(names)}")
    if table_height is not None and not 0.3 <= table_height <= 1.2:
        raise InvalidInputError(f"table height must lie in [0.3, 1.2] m, got {table_height}")
    if target is not None:
        get_object(target)
        if scene not in TABLE_SETUPS:
            raise InvalidInputError(
                f"scene {scene!r} fixes its own object; --object applies to: {', '.join(TABLE_SETUPS)}"
            )
    rng = np.random.default_rng([seed, zlib.crc32(scene.encode()), zlib.crc32((target or "").encode())])
    distractors: tuple[str, ...] = ()
    spread = 0.0
    side_range = SIDE_RANGE
    if scene in MOVING_SCENES:
        target, height = MOVING_SCENES[scene]
        query, side_range = get_object(target).query, MOVING_SIDE_RANGE
    elif scene in TABLE_SETUPS:
        height = TABLE_SETUPS[scene]
        target = target or TABLE1_OBJECTS[0]
        query = get_object(target).query
    elif scene in LANGUAGE_PAIRS:
        query, target, distractors = LANGUAGE_PAIRS[scene]
        height, spread = TABLE_STANDARD, 0.16
    elif scene.startswith("clutter_"):
        lay = next(c for c in CLUTTER_LAYOUTS if c.name == scene)
        query, target, distractors, height, spread = lay.query, lay.target, lay.distractors, lay.table_height, 0.26
    else:
        s = next(t for t in TESTING_SCENES if t.name == scene)
        query, target, distractors, height, spread = s.query, s.target, s.distractors, s.table_height, 0.40
    height = table_height if table_height is not None else height
    table, placements = place_objects(rng, height, target, distractors, spread, side_range)
    motion = None
    if scene in MOVING_SCENES:
        distance = float(rng.uniform(*MOVING_DISTANCE))
        motion = ObjectSlide(
            target,
            float(rng.uniform(*MOVING_START)),
            MOVING_DURATION,
            (0.0, -float(np.sign(placements[0].y)) * distance),
        )
    return GraspSetup(scene, query, target, table, tuple(placements), seed, motion)
