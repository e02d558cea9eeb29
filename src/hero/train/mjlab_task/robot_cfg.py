"""The G1 as an mjlab entity, built from HERO's own robot description (``hero.robot``).

Same MJCF (``build_robot_spec``: real armature, no joint friction, box feet, palm and sole sites), same joint
order, PD gains, effort limits and default pose as the plant in ``hero.sim``. The Dex-3 finger joints are
removed, so the fingers are rigid parts of the wrist, as in the authors' training robot (fingers fixed,
``assets/robots/g1_modified/g1_29dof_dex3fixed_hero.urdf``); the policy drives the 29 body joints only.
"""

from __future__ import annotations

import mujoco
import numpy as np
from mjlab.actuator import BuiltinPositionActuatorCfg
from mjlab.entity import EntityArticulationInfoCfg, EntityCfg

from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.model import RobotModel, build_robot_spec

# config_values/reward.py: soft joint-position limit 0.95 for the limit penalty.
SOFT_JOINT_POS_LIMIT_FACTOR = 0.95
# Command delay of 0–1 control steps (config_values/randomization.py), in physics steps of the
# 500 Hz simulation with decimation 10.
CONTROL_DELAY_MAX_PHYSICS_STEPS = 10


def hero_g1_spec() -> mujoco.MjSpec:
    """HERO's G1 MJCF with the finger joints removed (rigid fingers)."""
    spec = build_robot_spec()
    finger_joints = {n for h in Hand for n in g1.HAND_JOINTS[h]}
    for joint in list(spec.joints):
        if joint.name in finger_joints:
            spec.delete(joint)
    return spec


def standing_height() -> float:
    """Pelvis height (m) with both soles on the floor in the default pose."""
    robot = RobotModel(build_robot_spec().compile())
    return float(robot.standing_qpos()[robot.free_qpos + 2])


def hero_g1_actuators(control_delay: bool = True) -> tuple[BuiltinPositionActuatorCfg, ...]:
    """One position actuator group per distinct motor of ``g1.BODY_MOTORS`` (gains, effort, armature)."""
    groups: dict[tuple[float, ...], list[str]] = {}
    for name, m in zip(g1.BODY_JOINTS, g1.BODY_MOTORS):
        groups.setdefault((m.kp, m.kd, m.effort, m.armature), []).append(name)
    delay = CONTROL_DELAY_MAX_PHYSICS_STEPS if control_delay else 0
    return tuple(
        BuiltinPositionActuatorCfg(
            target_names_expr=tuple(f"^{n}$" for n in names),
            stiffness=kp,
            damping=kd,
            effort_limit=effort,
            armature=armature,
            delay_min_lag=0,
            delay_max_lag=delay,
        )
        for (kp, kd, effort, armature), names in groups.items()
    )


def hero_g1_entity_cfg(control_delay: bool = True) -> EntityCfg:
    """The mjlab entity: HERO's spec, its motors, standing in the default pose."""
    q0 = g1.default_body_pose()
    return EntityCfg(
        init_state=EntityCfg.InitialStateCfg(
            pos=(0.0, 0.0, standing_height()),
            joint_pos={f"^{n}$": float(v) for n, v in zip(g1.BODY_JOINTS, q0)},
            joint_vel={".*": 0.0},
        ),
        spec_fn=hero_g1_spec,
        articulation=EntityArticulationInfoCfg(
            actuators=hero_g1_actuators(control_delay),
            soft_joint_pos_limit_factor=SOFT_JOINT_POS_LIMIT_FACTOR,
        ),
        sort_actuators=True,  # ctrl order = joint order = BODY_JOINTS
    )


def velocity_limits() -> np.ndarray:
    """Motor velocity limits (rad/s) in BODY_JOINTS order."""
    return np.array([m.velocity for m in g1.BODY_MOTORS])
