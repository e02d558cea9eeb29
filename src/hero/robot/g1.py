"""Joint names, groups, order, motor parameters and presets of the Unitree G1 (29 DoF) with Dex-3 hands.

Numbers come from the authors' public implementation (RunpeiDong/HERO: hero_isaacsim/constants.py,
sim2sim/plant_params.py, checkpoints/example/model_hero.json).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np


class Side(str, Enum):
    """Left or right: of a hand, a leg, a foot, a sole."""

    LEFT = "left"
    RIGHT = "right"

    @property
    def sign(self) -> float:
        """+1 for the left hand, −1 for the right (mirror symmetry about the sagittal plane)."""
        return 1.0 if self is Hand.LEFT else -1.0

    @property
    def other(self) -> Side:
        """The other side."""
        return Side.RIGHT if self is Side.LEFT else Side.LEFT


Hand = Side  # the hands are named by their side


_LEG = ["hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll"]
_ARM = ["shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw"]
_HAND = ["thumb_0", "thumb_1", "thumb_2", "middle_0", "middle_1", "index_0", "index_1"]

LEG_JOINTS: dict[Side, tuple[str, ...]] = {s: tuple(f"{s.value}_{j}_joint" for j in _LEG) for s in Side}
WAIST_JOINTS: tuple[str, ...] = ("waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint")
ARM_JOINTS: dict[Hand, tuple[str, ...]] = {h: tuple(f"{h.value}_{j}_joint" for j in _ARM) for h in Hand}
HAND_JOINTS: dict[Hand, tuple[str, ...]] = {h: tuple(f"{h.value}_hand_{j}_joint" for j in _HAND) for h in Hand}

# The G1's own order (the authors' hero_isaacsim/constants.py; Unitree's g1_joint_index_dds.md): L leg 0–5, R leg 6–11, waist 12–14, L arm 15–21, R arm 22–28.
BODY_JOINTS: tuple[str, ...] = (
    LEG_JOINTS[Hand.LEFT] + LEG_JOINTS[Hand.RIGHT] + WAIST_JOINTS + ARM_JOINTS[Hand.LEFT] + ARM_JOINTS[Hand.RIGHT]
)
NUM_BODY_JOINTS = 29
# Upper body = waist + both arms = 17 (paper §3, DESIGN.md); indices 12..28 of BODY_JOINTS.
UPPER_BODY_JOINTS: tuple[str, ...] = BODY_JOINTS[12:]
UPPER_BODY_SLICE = slice(12, 29)
LOWER_BODY_SLICE = slice(0, 12)
WAIST_SLICE = slice(12, 15)
ARM_SLICE: dict[Hand, slice] = {Hand.LEFT: slice(15, 22), Hand.RIGHT: slice(22, 29)}


@dataclass(frozen=True)
class MotorParams:
    """Per-joint PD gains and motor limits of the real G1 (the authors' sim2sim/plant_params.py)."""

    kp: float  # N·m/rad
    kd: float  # N·m·s/rad
    effort: float  # N·m
    velocity: float  # rad/s
    armature: float  # kg·m²


def _motor(name: str) -> MotorParams:
    # the authors' gains from sim2sim/plant_params.py / model_hero.json (hip_pitch uses HERO's 7520_22 override),
    # effort, velocity and armature limits per joint family.
    if "hip_pitch" in name or "hip_roll" in name or "knee" in name:
        return MotorParams(99.098, 6.309, 139.0, 20.0, 0.0251)
    if "hip_yaw" in name:
        return MotorParams(40.179, 2.558, 88.0, 32.0, 0.01018)
    if name == "waist_yaw_joint":
        return MotorParams(40.179, 2.558, 88.0, 32.0, 0.01018)
    if "ankle" in name:
        return MotorParams(28.501, 1.814, 50.0, 37.0, 0.00722)
    if name in ("waist_roll_joint", "waist_pitch_joint"):
        return MotorParams(28.501, 1.814, 50.0, 37.0, 0.00722)
    if "wrist_pitch" in name or "wrist_yaw" in name:
        return MotorParams(16.778, 1.068, 5.0, 22.0, 0.00425)
    if any(k in name for k in ("shoulder", "elbow", "wrist_roll")):
        return MotorParams(14.251, 0.907, 25.0, 37.0, 0.00361)
    raise KeyError(f"no motor parameters for joint {name!r}")


BODY_MOTORS: tuple[MotorParams, ...] = tuple(_motor(j) for j in BODY_JOINTS)

# Dex-3 finger motors: the paper gives no gains (the authors train with fixed fingers); small PD gains keep the
# light fingers stable at 500 Hz while their effort limits (1.4–2.45 N·m) come from the model file.
HAND_KP = 3.0
HAND_KD = 0.08
HAND_ARMATURE = 0.001


def default_body_pose() -> np.ndarray:
    """Default standing pose in BODY_JOINTS order (the authors' hero_isaacsim/constants.py)."""
    q = np.zeros(NUM_BODY_JOINTS)
    values = {
        "hip_pitch_joint": -0.312,
        "knee_joint": 0.669,
        "ankle_pitch_joint": -0.363,
        "shoulder_pitch_joint": 0.2,
        "elbow_joint": 0.6,
    }
    for i, name in enumerate(BODY_JOINTS):
        for key, v in values.items():
            if name.endswith(key):
                q[i] = v
        if name.endswith("shoulder_roll_joint"):
            q[i] = 0.2 if name.startswith("left") else -0.2
    return q


def hand_pose(hand: Hand, closed: float) -> np.ndarray:
    """Finger targets (7, HAND_JOINTS order) for a closure in [0 (open), 1 (closed)].

    The closed preset wraps thumb and the two fingers towards each other; the right hand mirrors the left.
    """
    if not 0.0 <= closed <= 1.0:
        raise ValueError(f"hand closure must lie in [0, 1], got {closed}")
    # left-hand closed preset: thumb_0, thumb_1, thumb_2, middle_0, middle_1, index_0, index_1
    closed_left = np.array([0.0, 0.55, 1.0, -1.0, -1.1, -1.0, -1.1])
    q = closed * closed_left
    if hand is Hand.RIGHT:
        q = q * np.array([1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0])
    return q


# Palm point = wrist_yaw origin + R_wrist · (0.0415, ±0.003, 0), + for the left hand (the authors' hero_isaacsim/constants.py PALM_OFFSET).
PALM_OFFSET_IN_WRIST_YAW: dict[Hand, tuple[float, float, float]] = {
    Hand.LEFT: (0.0415, 0.003, 0.0),
    Hand.RIGHT: (0.0415, -0.003, 0.0),
}
PALM_SITE: dict[Hand, str] = {h: f"{h.value}_palm" for h in Hand}
WRIST_YAW_BODY: dict[Hand, str] = {h: f"{h.value}_wrist_yaw_link" for h in Hand}
FOOT_BODY: dict[Side, str] = {s: f"{s.value}_ankle_roll_link" for s in Side}
FOOT_SITE: dict[Side, str] = {s: f"{s.value}_sole" for s in Side}
PELVIS_BODY = "pelvis"
TORSO_BODY = "torso_link"

# Benchmark foot ("sonic_box", the authors' sim2sim physics_profiles.py): box half-size and centre in the ankle_roll frame.
FOOT_BOX_HALF_SIZE = (0.085, 0.03, 0.005)
FOOT_BOX_POS = (0.035, 0.0, -0.03)
FOOT_FRICTION = (1.0, 0.005, 0.0001)
# Ours: a stiffer sole–floor contact than MuJoCo's default (0.02 s, 1): under the robot's weight the default lets
# each sole sink 0.6 mm into the floor, which leg odometry (soles on z = 0) reads as a 0.6 mm higher pelvis.
FOOT_SOLREF = (0.005, 1.0)
