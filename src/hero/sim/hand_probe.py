"""A floating Dex-3 hand that tries a palm target on one object: approach from the pre-grasp, close, lift,
hold. It checks what the retargeting and the objects' friction promise — that the hand, placed where
perception says, holds the object — without the arm, the balance or the tracking error in the way.

The hand is the robot model's wrist-yaw subtree (palm, thumb, two fingers, the same finger PD as the plant)
on a free base welded to a mocap body that follows the commanded palm pose. Not the execution stage: the
whole-body grasp episode is ``tasks``' job; this is a probe of perception's palm targets alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hero.errors import InvalidInputError
from hero.geometry import quat_from_matrix
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.model import build_robot_spec
from hero.sim.objects import GRASP_FRICTION_CONE, GRASP_IMPRATIO, ObjectPlacement, add_object, body_name
from hero.sim.scene import set_contact_model

_PREFIX = "probe_"


@dataclass(frozen=True)
class ProbeConfig:
    approach_s: float = 0.5  # pre-grasp → palm target, straight
    close_s: float = 0.4  # fingers to the closure preset
    lift: float = 0.10  # m, lifted over lift_s
    lift_s: float = 0.8
    hold_s: float = 2.0  # paper §5.1: lifted "for more than 2 seconds"
    success_height: float = 0.05  # m above its start at the end of the hold
    timestep: float = 0.002

    def __post_init__(self) -> None:
        if min(self.approach_s, self.close_s, self.lift_s, self.hold_s) <= 0 or self.lift <= 0:
            raise InvalidInputError("probe durations and the lift must be positive")


@dataclass(frozen=True)
class ProbeResult:
    lifted: bool
    rise: float  # m, object height at the end of the hold minus its start
    pushed_on_approach: float  # m, horizontal displacement of the object before the fingers close


def _build(
    hand: Hand,
    placement: ObjectPlacement,
    table_height: float,
    table_xy: tuple[float, float],
    T_world_palm0: np.ndarray,
    timestep: float,
) -> mujoco.MjModel:
    robot = build_robot_spec()
    spec = mujoco.MjSpec()
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    set_contact_model(spec, GRASP_FRICTION_CONE, GRASP_IMPRATIO)
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.3, 0.7, table_height / 2],
        pos=[table_xy[0], table_xy[1], table_height / 2],
        friction=[1.0, 0.005, 0.0001],
    )
    add_object(spec, placement)
    pos, quat = list(T_world_palm0[:3, 3]), list(quat_from_matrix(T_world_palm0[:3, :3]))
    spec.worldbody.add_body(name="probe_mocap", mocap=True, pos=pos, quat=quat)
    base = spec.worldbody.add_body(name="probe_base", pos=pos, quat=quat)  # its frame is the palm site's
    base.add_freejoint(name="probe_free")
    base.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.005, 0, 0], mass=0.01, contype=0, conaffinity=0)
    base.add_frame().attach_body(robot.body(g1.WRIST_YAW_BODY[hand]), _PREFIX, "")
    wrist = spec.body(_PREFIX + g1.WRIST_YAW_BODY[hand])
    wrist.pos = list(-np.array(g1.PALM_OFFSET_IN_WRIST_YAW[hand]))  # palm site at the base origin
    wrist.quat = [1.0, 0.0, 0.0, 0.0]
    spec.delete(spec.joint(_PREFIX + g1.ARM_JOINTS[hand][-1]))  # the wrist yaw joint came along; the hand is rigid
    eq = spec.add_equality(
        type=mujoco.mjtEq.mjEQ_WELD, name1="probe_mocap", name2="probe_base", objtype=mujoco.mjtObj.mjOBJ_BODY
    )
    eq.solref = [0.02, 1.0]
    eq.data[:11] = [0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1]  # anchor, relative pose = identity, torque scale
    for j in g1.HAND_JOINTS[hand]:  # the plant's finger PD (sim.scene)
        act = spec.add_actuator(name=j, target=_PREFIX + j, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.gainprm[0] = g1.HAND_KP
        act.biasprm[:3] = [0.0, -g1.HAND_KP, -g1.HAND_KD]
        effort = float(spec.joint(_PREFIX + j).actfrcrange[1]) or 1.4
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-effort, effort]
    return spec.compile()


def probe_grasp(
    hand: Hand,
    placement: ObjectPlacement,
    table_height: float,
    T_world_palm: np.ndarray,
    T_world_pregrasp: np.ndarray,
    closure: float = 1.0,
    table_xy: tuple[float, float] | None = None,
    cfg: ProbeConfig | None = None,
) -> ProbeResult:
    """Approach from the pre-grasp to the palm target, close, lift and hold; judge the object's rise."""
    cfg = cfg or ProbeConfig()
    table_xy = table_xy or (placement.x + 0.1, placement.y)
    model = _build(Hand(hand), placement, table_height, table_xy, np.asarray(T_world_pregrasp, float), cfg.timestep)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    obj = model.body(body_name(placement.name)).id
    start = data.xpos[obj].copy()

    def run(seconds: float, pose=None, fingers: float = 0.0):
        n = max(1, int(round(seconds / cfg.timestep)))
        for i in range(n):
            if pose is not None:
                T = pose(min(1.0, (i + 1) / n))
                data.mocap_pos[0] = T[:3, 3]
                data.mocap_quat[0] = quat_from_matrix(T[:3, :3])
            data.ctrl[:] = g1.hand_pose(hand, fingers)
            mujoco.mj_step(model, data)

    T_pre, T_palm = np.asarray(T_world_pregrasp, float), np.asarray(T_world_palm, float)

    def towards(a):
        T = T_palm.copy()
        T[:3, 3] = (1 - a) * T_pre[:3, 3] + a * T_palm[:3, 3]
        return T

    run(cfg.approach_s, towards)
    pushed = float(np.linalg.norm(data.xpos[obj][:2] - start[:2]))
    n_close = max(1, int(round(cfg.close_s / cfg.timestep)))
    for i in range(n_close):
        data.ctrl[:] = g1.hand_pose(hand, closure * (i + 1) / n_close)
        mujoco.mj_step(model, data)

    def up(a):
        T = T_palm.copy()
        T[2, 3] += cfg.lift * a
        return T

    run(cfg.lift_s, up, closure)
    run(cfg.hold_s, None, closure)
    rise = float(data.xpos[obj][2] - start[2])
    return ProbeResult(rise >= cfg.success_height, rise, pushed)
