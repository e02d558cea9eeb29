"""The paper's 25 testing objects as simulated rigid bodies (appendix "Testing Assets Details", table
"Testing objects, sizes, weights, materials, and language queries").

Each object is a few MuJoCo primitives (cylinders for cans and bottles, ellipsoids for fruit, boxes for
books and cartridges, compound shapes for plush toys and tools) with the paper's listed extents and mass,
a fitting colour, a one-line visual description (what an open-vocabulary detector would be told the
object looks like) and friction that lets the Dex-3 hold it as a real hand holds the real object.

Frames: an object's own frame has its origin at the centre of its footprint on the support surface,
z up, x along its first listed extent. ``ObjectPlacement`` puts that frame on a table top; the body gets a
free joint so the object can be picked up, knocked over or dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from hero.errors import InvalidInputError
from hero.geometry import matrix_from_quat
from hero.robot.model import WORLD_CONAFFINITY, WORLD_CONTYPE

# Body and joint names in the compiled model: ``obj_<name>`` and ``obj_<name>_free``.
BODY_PREFIX = "obj_"

_KINDS = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
}

# Friction (sliding, torsional, rolling) and contact dimension. MuJoCo takes the larger coefficient of a
# contact pair; 1.0 sliding is rubber-on-plastic/aluminium. Torsional friction (condim 4) keeps a
# pinched cylinder from spinning out of the three-finger Dex-3 grasp; rolling friction stops fruit
# rolling off the table. Plush and paper are a little grippier, ceramic and metal a little less.
_FRICTION = {
    "rigid": (1.0, 0.01, 0.0005),
    "soft": (1.2, 0.02, 0.001),
}
CONDIM = 4
# The contact model scenes with objects to grasp use (SceneConfig.friction_cone and .impratio; ours, after
# MuJoCo's documentation, which recommends both for grasping). With the default pyramidal cone and impratio 1
# the friction constraint is as soft as the normal one and a held object creeps out of the fingers
# (docs/decisions.md).
GRASP_FRICTION_CONE = "elliptic"
GRASP_IMPRATIO = 10.0


@dataclass(frozen=True)
class Part:
    """One primitive of an object: MuJoCo ``size`` (half-extents / radius, half-length), position and
    orientation (wxyz) in the object frame, colour."""

    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise InvalidInputError(f"part kind must be one of {sorted(_KINDS)}, got {self.kind!r}")
        if any(s <= 0 for s in self.size):
            raise InvalidInputError(f"part sizes must be positive, got {self.size}")

    def volume(self) -> float:
        s = self.size
        if self.kind == "box":
            return 8 * s[0] * s[1] * s[2]
        if self.kind == "cylinder":
            return math.pi * s[0] ** 2 * 2 * s[1]
        if self.kind == "sphere":
            return 4 / 3 * math.pi * s[0] ** 3
        if self.kind == "ellipsoid":
            return 4 / 3 * math.pi * s[0] * s[1] * s[2]
        return math.pi * s[0] ** 2 * 2 * s[1] + 4 / 3 * math.pi * s[0] ** 3  # capsule

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds of the part in the object frame."""
        s = self.size
        local = {
            "box": np.array(s[:3]),
            "cylinder": np.array([s[0], s[0], s[1]]),
            "sphere": np.array([s[0]] * 3),
            "ellipsoid": np.array(s[:3]),
            "capsule": np.array([s[0], s[0], s[1] + s[0]]),
        }[self.kind]
        R = matrix_from_quat(np.array(self.quat))
        half = np.abs(R) @ local
        p = np.array(self.pos)
        return p - half, p + half


@dataclass(frozen=True)
class ObjectSpec:
    """One testing object: the paper's size (as listed, m), mass (kg), material and language query, plus
    the shape that realises it and a visual description for the detector."""

    name: str
    query: str  # the paper's language query
    # what the object is and looks like, in words: its name, colours, shape, material, kind and use (the embedded
    # matcher ranks these against the query, perception.recognition; the oracle these and the query strings)
    description: str
    size: tuple[float, float, float]  # the paper's listed size, metres, in the paper's order
    mass: float  # kg, the paper's measured weight
    material: str
    group: str  # "daily" (Table 1), "scene" (the ten testing scenes) or "additional"
    parts: tuple[Part, ...]
    soft: bool = False

    def __post_init__(self) -> None:
        if not self.parts:
            raise InvalidInputError(f"object {self.name!r} needs at least one part")
        if self.mass <= 0:
            raise InvalidInputError(f"object {self.name!r} must have a positive mass")

    @property
    def friction(self) -> tuple[float, float, float]:
        return _FRICTION["soft" if self.soft else "rigid"]

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the object in its own frame (z from 0 at the support surface)."""
        los, his = zip(*(p.aabb() for p in self.parts))
        return np.min(los, axis=0), np.max(his, axis=0)

    @property
    def footprint_radius(self) -> float:
        """Radius of the smallest circle about the origin that holds the footprint (for spacing)."""
        lo, hi = self.aabb()
        return float(np.hypot(max(-lo[0], hi[0]), max(-lo[1], hi[1])))

    @property
    def height(self) -> float:
        return float(self.aabb()[1][2])


def _rgba(hexcode: str) -> tuple[float, float, float, float]:
    h = hexcode.lstrip("#")
    return (int(h[0:2], 16) / 255, int(h[2:4], 16) / 255, int(h[4:6], 16) / 255, 1.0)


def _cyl(r: float, h: float, z0: float, colour: str, x: float = 0.0, y: float = 0.0) -> Part:
    """Upright cylinder of radius r and height h whose bottom is at z0."""
    return Part("cylinder", (r, h / 2), (x, y, z0 + h / 2), _rgba(colour))


def _box(sx: float, sy: float, sz: float, z0: float, colour: str, x: float = 0.0, y: float = 0.0) -> Part:
    """Box of full extents sx × sy × sz whose bottom is at z0."""
    return Part("box", (sx / 2, sy / 2, sz / 2), (x, y, z0 + sz / 2), _rgba(colour))


def _ell(sx: float, sy: float, sz: float, z0: float, colour: str, x: float = 0.0, y: float = 0.0) -> Part:
    return Part("ellipsoid", (sx / 2, sy / 2, sz / 2), (x, y, z0 + sz / 2), _rgba(colour))


_ALONG_X = (math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0)  # rotates z onto x


def _catalogue() -> tuple[ObjectSpec, ...]:
    cm, g = 0.01, 0.001
    o = []
    # ---- 10 daily objects (Table 1). Listed sizes read height × width × depth: the first number is the
    # height of the upright object (the coke can is 12 cm tall and 6 cm across).
    o.append(
        ObjectSpec(
            "orange_cube",
            "orange cube",
            "an orange wooden cube: a small square toy block",
            (4.9 * cm, 4.9 * cm, 4.9 * cm),
            58.06 * g,
            "wood",
            "daily",
            (_box(0.049, 0.049, 0.049, 0, "#f07818"),),
        )
    )
    o.append(
        ObjectSpec(
            "coke_can",
            "coke can",
            "a red Coca-Cola soda can: an aluminium drink can of cola with a silver top",
            (12 * cm, 6 * cm, 6 * cm),
            14.97 * g,
            "aluminum",
            "daily",
            (_cyl(0.03, 0.112, 0, "#c8102e"), _cyl(0.027, 0.008, 0.112, "#c0c0c8")),
        )
    )
    o.append(
        ObjectSpec(
            "red_apple",
            "red apple",
            "a red apple: a round shiny red fruit",
            (8.5 * cm, 7.5 * cm, 7.5 * cm),
            15.88 * g,
            "plastic",
            "daily",
            # taller than wide, so a flat 4 cm patch at the bottom (as a real apple has) keeps it standing
            (_ell(0.075, 0.075, 0.081, 0.004, "#b01c1c"), _cyl(0.02, 0.006, 0.0, "#7a1010")),
        )
    )
    o.append(
        ObjectSpec(
            "estop_button",
            "emergency stop button",
            "an emergency stop button: a yellow box with a big red mushroom push button on top",
            (9 * cm, 5 * cm, 5 * cm),
            137.89 * g,
            "plastic & metal",
            "daily",
            (_box(0.05, 0.05, 0.065, 0, "#f2c511"), _cyl(0.021, 0.025, 0.065, "#d01010")),
        )
    )
    o.append(
        ObjectSpec(
            "robot_hand",
            "robot hand",
            "a robot hand: a grey metal palm with three black fingers pointing up",
            (15 * cm, 6 * cm, 5 * cm),
            239.95 * g,
            "plastic & metal",
            "daily",
            (
                _box(0.05, 0.06, 0.09, 0, "#8a8d91"),
                Part("capsule", (0.008, 0.022), (0.012, -0.018, 0.120), _rgba("#202020")),
                Part("capsule", (0.008, 0.022), (0.012, 0.018, 0.120), _rgba("#202020")),
                Part("capsule", (0.008, 0.018), (-0.012, 0.0, 0.116), _rgba("#202020")),
            ),
        )
    )
    o.append(
        ObjectSpec(
            "game_cartridge",
            "game cartridge",
            "a game cartridge case: a flat rectangular red plastic video game box",
            (16.5 * cm, 10.5 * cm, 3.3 * cm),
            185.07 * g,
            "plastic",
            "daily",
            (_box(0.105, 0.033, 0.165, 0, "#d22630"),),
        )
    )
    o.append(
        ObjectSpec(
            "olive_oil_bottle",
            "olive oil bottle",
            "an olive oil bottle: a tall dark green bottle of cooking oil with a yellow label",
            (27.5 * cm, 9.5 * cm, 9.5 * cm),
            79.83 * g,
            "plastic",
            "daily",
            (_cyl(0.0475, 0.20, 0, "#3d5a1e"), _cyl(0.048, 0.06, 0.07, "#e8d36a"), _cyl(0.016, 0.075, 0.20, "#2e4415")),
        )
    )
    o.append(
        ObjectSpec(
            "hand_soap",
            "hand soap",
            "a hand soap bottle: a white pump dispenser of liquid soap for washing hands",
            (16 * cm, 8.5 * cm, 8.5 * cm),
            392.81 * g,
            "plastic & liquid",
            "daily",
            (_cyl(0.0425, 0.13, 0, "#f2f2ee"), _cyl(0.012, 0.03, 0.13, "#6fa8dc")),
        )
    )
    o.append(
        ObjectSpec(
            "chip_can",
            "chip can",
            "a Pringles chip can: a tall red cardboard tube of potato crisps, a snack",
            (23 * cm, 7.9 * cm, 7.9 * cm),
            43.09 * g,
            "paperboard & plastic",
            "daily",
            (_cyl(0.0395, 0.22, 0, "#e0301e"), _cyl(0.0395, 0.01, 0.22, "#f5f5f5")),
        )
    )
    o.append(
        ObjectSpec(
            "piranha_plant",
            "red piranha plant",
            "a red piranha plant plush toy from the Mario games: a red head with white spots on a green stem with leaves",
            (17 * cm, 11 * cm, 11 * cm),
            73.94 * g,
            "plush",
            "daily",
            (
                _cyl(0.04, 0.04, 0, "#2e8b3a"),
                _cyl(0.016, 0.05, 0.04, "#3cb043"),
                _ell(0.11, 0.11, 0.08, 0.09, "#d42020"),
                Part("ellipsoid", (0.035, 0.012, 0.008), (0.0, 0.0, 0.05), _rgba("#3cb043")),
            ),
            soft=True,
        )
    )
    # ---- 10 objects of the ten testing scenes. Listed sizes mostly read width × depth × height; the
    # reading used for each is stated beside it.
    o.append(
        ObjectSpec(  # 21 × 12 × 43 cm: 21 cm tall with a 12 cm body; the 43 cm is not a height a
            # graspable kettle has (docs/decisions.md) and is not modelled
            "kettle",
            "kettle",
            "a white electric kettle with a black handle and a spout, for boiling water",
            (21 * cm, 12 * cm, 43 * cm),
            215.91 * g,
            "plastic",
            "scene",
            (
                _cyl(0.06, 0.19, 0, "#ecece6"),
                _cyl(0.045, 0.02, 0.19, "#30302e"),
                # a C-shaped handle on the back (−x): a vertical grip 3.2 cm clear of the body, and a spout (+x)
                _box(0.016, 0.03, 0.13, 0.045, "#202020", x=-0.10),
                _box(0.04, 0.03, 0.016, 0.159, "#202020", x=-0.078),
                _box(0.04, 0.03, 0.016, 0.045, "#202020", x=-0.078),
                _box(0.03, 0.02, 0.02, 0.14, "#ecece6", x=0.09),
            ),
        )
    )
    o.append(
        ObjectSpec(  # 16.5 long × 11 wide × 21 tall, a sitting dog
            "toy_dog",
            "toy dog",
            "a toy dog: a brown plush puppy with floppy ears, a stuffed animal",
            (16.5 * cm, 11 * cm, 21 * cm),
            213.19 * g,
            "plush",
            "scene",
            (
                _ell(0.12, 0.11, 0.125, 0.005, "#8b5a2b"),
                _cyl(0.035, 0.008, 0.0, "#8b5a2b"),
                _ell(0.09, 0.08, 0.085, 0.125, "#a0522d", x=0.035),
                _ell(0.026, 0.02, 0.02, 0.03, "#5c3317", x=-0.072),
                _ell(0.025, 0.02, 0.05, 0.145, "#5c3317", x=0.0, y=0.045),
                _ell(0.025, 0.02, 0.05, 0.145, "#5c3317", x=0.0, y=-0.045),
            ),
            soft=True,
        )
    )
    o.append(
        ObjectSpec(  # 17.2 tall × 9 across: a tall paper cup with a lid
            "starbucks_coffee",
            "Starbucks coffee",
            "a Starbucks coffee cup: a white paper cup of coffee with a green logo and a lid",
            (17.2 * cm, 9 * cm, 9 * cm),
            24.95 * g,
            "paperboard & plastic",
            "scene",
            (
                _cyl(0.042, 0.155, 0, "#f7f7f2"),
                _cyl(0.0425, 0.04, 0.06, "#00704a"),
                _cyl(0.045, 0.017, 0.155, "#f7f7f2"),
            ),
        )
    )
    o.append(
        ObjectSpec(  # 11.5 tall × 9.4 across (handle included in the 9.4 × 9.4 footprint)
            "orange_mug",
            "orange mug",
            "an orange ceramic coffee mug with a handle, a cup to drink from",
            (11.5 * cm, 9.4 * cm, 9.4 * cm),
            526.17 * g,
            "ceramic",
            "scene",
            (_cyl(0.038, 0.115, 0, "#f28c28"), _box(0.018, 0.014, 0.07, 0.025, "#f28c28", x=-0.047)),
        )
    )
    o.append(
        ObjectSpec(
            "water_bottle",
            "water bottle",
            "a water bottle: a blue metal drinking bottle with a grey cap",
            (18.5 * cm, 6.3 * cm, 6.3 * cm),
            286.22 * g,
            "plastic & metal",
            "scene",
            (_cyl(0.0315, 0.16, 0, "#1f5fbf"), _cyl(0.022, 0.025, 0.16, "#7a7a7a")),
        )
    )
    o.append(
        ObjectSpec(  # 7 tall × 7.7 across
            "green_apple",
            "green apple",
            "a green apple: a round shiny light green fruit",
            (7 * cm, 7.7 * cm, 7.7 * cm),
            14.97 * g,
            "plastic",
            "scene",
            (_ell(0.077, 0.077, 0.07, 0, "#7cc242"),),
        )
    )
    o.append(
        ObjectSpec(  # 18.8 long × 2.4 thick × 13.3 tall, standing upright
            "purple_book",
            "purple book",
            "a purple book: a hardcover book with a violet cover standing upright",
            (18.8 * cm, 2.4 * cm, 13.3 * cm),
            301.19 * g,
            "paper",
            "scene",
            (_box(0.188, 0.024, 0.133, 0, "#6a2c91"),),
        )
    )
    o.append(
        ObjectSpec(  # 14 long × 8 tall body, 39 cm rotor span
            "helicopter",
            "helicopter",
            "a toy helicopter: a yellow model aircraft with black rotor blades",
            (14 * cm, 8 * cm, 39 * cm),
            234.96 * g,
            "plastic & metal",
            "scene",
            (
                _box(0.10, 0.045, 0.06, 0.01, "#f2c511"),
                _box(0.06, 0.012, 0.01, 0.0, "#202020"),
                _box(0.04, 0.015, 0.015, 0.035, "#f2c511", x=0.07),
                _cyl(0.005, 0.01, 0.07, "#202020"),
                _box(0.39, 0.02, 0.004, 0.08, "#202020"),
            ),
        )
    )
    o.append(
        ObjectSpec(  # 8 wide × 5.6 deep × 10 tall, the can standing on its end
            "spam",
            "spam",
            "a can of Spam: a blue and yellow rectangular tin of canned meat",
            (8 * cm, 5.6 * cm, 10 * cm),
            367.41 * g,
            "metal & spam",
            "scene",
            (_box(0.08, 0.056, 0.10, 0, "#1c3f94"), _box(0.081, 0.057, 0.03, 0.045, "#f2c511")),
        )
    )
    o.append(
        ObjectSpec(  # 19 tall × 5 across
            "cleaner_bottle",
            "cleaner bottle",
            "a cleaner bottle: a green spray bottle of cleaning liquid with a white trigger",
            (19 * cm, 5 * cm, 5 * cm),
            86.18 * g,
            "plastic & liquid",
            "scene",
            (_cyl(0.025, 0.15, 0, "#2fae4a"), _box(0.035, 0.022, 0.04, 0.15, "#f5f5f5", x=0.006)),
        )
    )
    # ---- Additional objects (used here as clutter distractors).
    o.append(
        ObjectSpec(  # 24.5 long × 8 × 6.5, lying on its side
            "carrot",
            "carrot",
            "a carrot plush toy: a long orange carrot with green leaves, a vegetable",
            (24.5 * cm, 8 * cm, 6.5 * cm),
            135.17 * g,
            "plush",
            "additional",
            (
                Part("capsule", (0.0325, 0.08), (0.0, 0.0, 0.0325), _rgba("#ed7014"), _ALONG_X),
                _ell(0.04, 0.08, 0.03, 0.02, "#3cb043", x=-0.105),
            ),
            soft=True,
        )
    )
    o.append(
        ObjectSpec(  # 23 long × 8 × 8, lying on its side
            "broccoli",
            "broccoli",
            "a broccoli plush toy: a green broccoli floret with a pale stem, a vegetable",
            (23 * cm, 8 * cm, 8 * cm),
            307.08 * g,
            "plush",
            "additional",
            (
                Part("capsule", (0.022, 0.05), (-0.04, 0.0, 0.03), _rgba("#a8c66c"), _ALONG_X),
                _ell(0.09, 0.08, 0.08, 0, "#1e7b1e", x=0.07),
            ),
            soft=True,
        )
    )
    o.append(
        ObjectSpec(
            "orange",
            "orange",
            "an orange: a round orange citrus fruit",
            (7.5 * cm, 7.2 * cm, 7.5 * cm),
            19.05 * g,
            "plastic",
            "additional",
            (_ell(0.072, 0.075, 0.071, 0.004, "#ff8c00"), _cyl(0.018, 0.006, 0.0, "#e07b00")),
        )
    )
    o.append(
        ObjectSpec(  # 21 long × 2.3 thick × 13.8 tall, upright
            "book",
            "book",
            "a book: a paperback book with a blue cover standing upright",
            (21 * cm, 2.3 * cm, 13.8 * cm),
            376.03 * g,
            "paper",
            "additional",
            (_box(0.21, 0.023, 0.138, 0, "#2a5db0"),),
        )
    )
    o.append(
        ObjectSpec(  # 15.3 tall × 6.5 across
            "black_can",
            "black can",
            "a black can: a matte black aluminium soda can",
            (15.3 * cm, 6.5 * cm, 6.5 * cm),
            18.14 * g,
            "aluminum",
            "additional",
            (_cyl(0.0325, 0.145, 0, "#151515"), _cyl(0.029, 0.008, 0.145, "#b0b0b0")),
        )
    )
    return tuple(o)


OBJECTS: tuple[ObjectSpec, ...] = _catalogue()
OBJECTS_BY_NAME: dict[str, ObjectSpec] = {o.name: o for o in OBJECTS}
# The ten objects of the paper's Table 1, in its row order.
TABLE1_OBJECTS: tuple[str, ...] = (
    "coke_can",
    "estop_button",
    "piranha_plant",
    "orange_cube",
    "olive_oil_bottle",
    "game_cartridge",
    "chip_can",
    "hand_soap",
    "robot_hand",
    "red_apple",
)


def get_object(name: str) -> ObjectSpec:
    """The object called ``name``; an unknown name raises an error listing the valid ones."""
    try:
        return OBJECTS_BY_NAME[name]
    except KeyError:
        raise InvalidInputError(
            f"unknown object {name!r}; valid objects: {', '.join(sorted(OBJECTS_BY_NAME))}"
        ) from None


@dataclass(frozen=True)
class ObjectPlacement:
    """An object standing on a support surface at height ``z`` (m), its frame at (x, y) in the world
    (= heading frame at the start) and turned by ``yaw`` (rad) about z."""

    name: str
    x: float
    y: float
    z: float
    yaw: float = 0.0

    def __post_init__(self) -> None:
        get_object(self.name)
        if not all(math.isfinite(v) for v in (self.x, self.y, self.z, self.yaw)):
            raise InvalidInputError(f"placement of {self.name!r} must be finite")

    @property
    def spec(self) -> ObjectSpec:
        return get_object(self.name)

    def T_world_object(self) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        T = np.eye(4)
        T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
        T[:3, 3] = [self.x, self.y, self.z]
        return T


def body_name(name: str) -> str:
    return f"{BODY_PREFIX}{name}"


def add_object(spec: mujoco.MjSpec, placement: ObjectPlacement) -> mujoco.MjsBody:
    """Add one object as a free body to ``spec``; its mass is spread over the parts by volume."""
    obj = placement.spec
    yaw = placement.yaw
    body = spec.worldbody.add_body(
        name=body_name(obj.name),
        pos=[placement.x, placement.y, placement.z + 1e-4],
        quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)],
    )
    body.add_freejoint(name=f"{body_name(obj.name)}_free")
    volumes = np.array([p.volume() for p in obj.parts])
    for i, (part, vol) in enumerate(zip(obj.parts, volumes)):
        size = list(part.size) + [0.0] * (3 - len(part.size))
        body.add_geom(
            name=f"{body_name(obj.name)}_{i}",
            type=_KINDS[part.kind],
            size=size,
            pos=list(part.pos),
            quat=list(part.quat),
            rgba=list(part.rgba),
            mass=float(obj.mass * vol / volumes.sum()),
            friction=list(obj.friction),
            condim=CONDIM,
            contype=WORLD_CONTYPE,
            conaffinity=WORLD_CONAFFINITY,
            solref=[0.01, 1.0],
            group=0,
        )
    return body


@dataclass(frozen=True)
class ObjectsBuilder:
    """A scene-builder hook (``SceneConfig.builders``) that adds placed objects to the spec."""

    placements: tuple[ObjectPlacement, ...]

    def __post_init__(self) -> None:
        names = [p.name for p in self.placements]
        if len(set(names)) != len(names):
            raise InvalidInputError(f"each object may be placed once per scene, got {names}")

    def __call__(self, spec: mujoco.MjSpec) -> None:
        for p in self.placements:
            add_object(spec, p)


def object_of_body(model: mujoco.MjModel, body_id: int) -> str | None:
    """The catalogue name of the object that body ``body_id`` is, or None for the robot, tables, floor."""
    name = model.body(body_id).name
    if name.startswith(BODY_PREFIX) and name[len(BODY_PREFIX) :] in OBJECTS_BY_NAME:
        return name[len(BODY_PREFIX) :]
    return None
