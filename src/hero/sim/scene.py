"""Scene construction: floor, light, tables (boxes) and the robot's PD actuators."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco

from hero.errors import InvalidInputError
from hero.robot import g1
from hero.robot.model import FLOOR_CONAFFINITY, FLOOR_CONTYPE, WORLD_CONAFFINITY, WORLD_CONTYPE, build_robot_spec


@dataclass(frozen=True)
class TableConfig:
    """A box table in the heading frame: top at ``height``, near edge at ``edge_x`` (m)."""

    height: float = 0.74
    edge_x: float = 0.30
    depth: float = 0.6  # the authors' data_tools/reach_specs.py: table depth 0.6 m
    width: float = 1.4  # reach_specs.py: table width 1.4 m
    center_y: float = 0.0
    # False: a visual table that nothing collides with, in the plant and in the planner's world (the authors' reach
    # scorer has no table geometry: docs/benchmark.md "the palm may pass through the table unpenalised")
    collides: bool = True

    def __post_init__(self) -> None:
        if not 0.05 <= self.height <= 1.5:
            raise InvalidInputError(f"table height must lie in [0.05, 1.5] m, got {self.height}")
        if not 0.0 <= self.edge_x <= 2.0:
            raise InvalidInputError(f"table edge distance must lie in [0, 2] m, got {self.edge_x}")
        if self.depth <= 0 or self.width <= 0:
            raise InvalidInputError("table depth and width must be positive")


_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}


@dataclass(frozen=True)
class SceneConfig:
    tables: tuple[TableConfig, ...] = ()
    boxes: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = ()  # (center, half)
    gains: str = (
        "real"  # "real" (the authors' sim2sim/plant_params.py) or "stiff" (Menagerie-like kp = 500, for debugging only)
    )
    model_file: str | None = None
    timestep: float = 0.002  # 500 Hz physics (paper appendix "Policy Training")
    # friction cone and impratio (MuJoCo's ratio of frictional to normal constraint impedance). The defaults,
    # pyramidal and 1, let an object held by friction creep through the fingers; MuJoCo's documentation
    # recommends an elliptic cone with a large impratio for grasping, which the grasp scenes use.
    friction_cone: str = "pyramidal"
    impratio: float = 1.0
    extra: dict = field(default_factory=dict, hash=False, compare=False)
    # Hooks called in order on the finished spec (e.g. sim.objects.ObjectsBuilder, sim.camera.HeadCameraMount):
    # objects, cameras and other additions that leave the robot and tables as they are.
    builders: tuple[Callable[[mujoco.MjSpec], None], ...] = ()

    def __post_init__(self) -> None:
        if self.gains not in ("real", "stiff"):
            raise InvalidInputError(f"gains must be 'real' or 'stiff', got {self.gains!r}")
        _check_contact_model(self.friction_cone, self.impratio)


def _check_contact_model(friction_cone: str, impratio: float) -> None:
    if friction_cone not in _CONES:
        raise InvalidInputError(f"friction_cone must be one of {sorted(_CONES)}, got {friction_cone!r}")
    if not 1.0 <= impratio <= 100.0:
        raise InvalidInputError(f"impratio must lie in [1, 100], got {impratio}")


def set_contact_model(spec: mujoco.MjSpec, friction_cone: str, impratio: float) -> None:
    """The friction cone ("pyramidal" or "elliptic") and impratio of a model (see SceneConfig)."""
    _check_contact_model(friction_cone, impratio)
    spec.option.cone = _CONES[friction_cone]
    spec.option.impratio = float(impratio)


def build_scene(cfg: SceneConfig) -> mujoco.MjSpec:
    """The robot on a floor with the configured tables, with one PD actuator per joint.

    Actuator i implements the real G1 low-level law natively at every physics step:
    τ = kp·ctrl − kp·q − kd·q̇, clipped to ±effort; ctrl carries q* + (τ_ff + kd·q̇*)/kp.
    """
    spec = build_robot_spec(cfg.model_file)
    spec.option.timestep = cfg.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    set_contact_model(spec, cfg.friction_cone, cfg.impratio)
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    world = spec.worldbody
    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.2, 0.3, 0.4],
        rgb2=[0.1, 0.2, 0.3],
        width=300,
        height=300,
    )
    spec.add_material(name="floor", textures=["", "grid"], texrepeat=[5, 5], texuniform=True)
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05],
        material="floor",
        contype=FLOOR_CONTYPE,
        conaffinity=FLOOR_CONAFFINITY,
        friction=[1.0, 0.005, 0.0001],
    )
    for light in spec.lights:
        light.castshadow = False  # shadows off: offscreen CPU rendering is much faster without them
    for i, t in enumerate(cfg.tables):
        world.add_geom(
            name=f"table_{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[t.depth / 2, t.width / 2, t.height / 2],
            pos=[t.edge_x + t.depth / 2, t.center_y, t.height / 2],
            rgba=[0.55, 0.4, 0.25, 1] if t.collides else [0.55, 0.4, 0.25, 0.5],
            contype=WORLD_CONTYPE if t.collides else 0,
            conaffinity=WORLD_CONAFFINITY if t.collides else 0,
        )
    for i, (center, half) in enumerate(cfg.boxes):
        world.add_geom(
            name=f"box_{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=list(half),
            pos=list(center),
            rgba=[0.4, 0.4, 0.6, 1],
            contype=WORLD_CONTYPE,
            conaffinity=WORLD_CONAFFINITY,
        )
    world.add_camera(name="overview", pos=[1.9, -1.6, 1.5], xyaxes=[0.64, 0.77, 0, -0.3, 0.25, 0.92])
    motors = dict(zip(g1.BODY_JOINTS, g1.BODY_MOTORS))
    for name in g1.BODY_JOINTS + g1.HAND_JOINTS[g1.Hand.LEFT] + g1.HAND_JOINTS[g1.Hand.RIGHT]:
        if name in motors:
            m = motors[name]
            kp, kd, effort = (m.kp, m.kd, m.effort) if cfg.gains == "real" else (500.0, 25.0, m.effort * 4)
        else:
            kp, kd = g1.HAND_KP, g1.HAND_KD
            effort = float(spec.joint(name).actfrcrange[1]) or 1.4
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.gainprm[0] = kp
        act.biasprm[:3] = [0.0, -kp, -kd]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-effort, effort]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    for build in cfg.builders:
        build(spec)
    return spec
