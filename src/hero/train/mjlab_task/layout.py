"""The tracking policy's observation and action layout, stated once (paper §3.1, appendix "Policy Training").

The actor sees the authors' 14 terms (``hero_isaacsim/config_values/observation.py``), concatenated in
alphabetical order, 135 values per frame, with a history of 5 frames (675 inputs), clipped to ±100. Two heads
read the same input: the lower head drives legs + waist (15 joints, BODY_JOINTS 0–14), the upper head the arms
(14 joints, 15–28). Legs and waist are driven as ``q_default + scale·a``, the arms as a residual on the
reference, ``q_ref + scale·a`` (``checkpoints/example/model_hero.json``, ``hero_residual_upper_v1``), with
``scale = 0.25·effort/kp`` per joint.

Two history layouts exist. mjlab trains **term-major** (each term's 5 frames together, oldest first) and fills
a freshly reset history with its first frame. The deployed ONNX policy takes **frame-major** input
(``[frame t−4 | … | frame t]``, each frame in term order) and permutes it inside the graph. This module gives the
permutation both ways and the padding the training used, so the deploy side fills its history the same way.

This is the one place the layout is stated; the learned-policy controller's contract replaces it at merge
(``hero.control.policy_contract``), and only this module's import changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError
from hero.robot import g1


@dataclass(frozen=True)
class ObsTerm:
    """One actor observation term: its name, width per frame and the factor it is multiplied by."""

    name: str
    dim: int
    scale: float = 1.0


# hero_isaacsim/config_values/observation.py: the 14 actor terms h00–h13, alphabetical, with their scales.
ACTOR_TERMS: tuple[ObsTerm, ...] = (
    ObsTerm("actions", 29),  # h00 previous raw action
    ObsTerm("base_ang_vel", 3, 0.25),  # h01 pelvis gyro (IMU), body frame
    ObsTerm("command_ang_vel", 1),  # h02 yaw-rate command
    ObsTerm("command_base_height", 1, 2.0),  # h03 pelvis height command h
    ObsTerm("command_lin_vel", 2),  # h04 vx, vy command in the heading frame
    ObsTerm("command_stand", 1),  # h05 walk flag (1 = walking, 0 = stance)
    ObsTerm("command_waist_dofs", 3),  # h06 reference waist angles
    ObsTerm("dif_local_rigid_body_pos_ee", 6),  # h07 palm Δp in the pelvis frame, left then right
    ObsTerm("dif_local_rigid_body_rot_ee", 12),  # h08 palm rotation residual as 6D, left then right
    ObsTerm("dof_pos", 29),  # h09 q − q_default
    ObsTerm("dof_vel", 29, 0.05),  # h10 q̇
    ObsTerm("projected_gravity", 3),  # h11 gravity in the pelvis frame
    ObsTerm("ref_upper_dof_pos", 14),  # h12 absolute reference arm joints
    ObsTerm("roll_and_pitch", 2),  # h13 pelvis roll and pitch
)
HISTORY = 5  # config_values/observation.py: history length of every actor term
OBS_CLIP = 100.0  # config_values/observation.py: clip ±100
ACTION_CLIP = 100.0  # hero_isaacsim/.../hero_joint_control.py: action clip 100
FRAME_DIM = sum(t.dim for t in ACTOR_TERMS)  # 135
ACTOR_DIM = FRAME_DIM * HISTORY  # 675
# The history padding mjlab's CircularBuffer applies on reset: the first frame fills every slot.
HISTORY_PADDING = "first_frame"
TRAIN_LAYOUT = "term_major"
DEPLOY_LAYOUT = "frame_major"

NUM_ACTIONS = g1.NUM_BODY_JOINTS  # 29, BODY_JOINTS order
LOWER_ACTIONS = 15  # agents/ppo_dual/modules.py: lower head = legs + waist, BODY_JOINTS 0–14
UPPER_ACTIONS = 14  # upper head = both arms, BODY_JOINTS 15–28
LOWER_SLICE = slice(0, LOWER_ACTIONS)
UPPER_SLICE = slice(LOWER_ACTIONS, NUM_ACTIONS)
# BODY_JOINTS indices driven as a residual on the reference (the arms).
RESIDUAL_JOINTS = tuple(range(LOWER_ACTIONS, NUM_ACTIONS))
ACTION_SCALE_EFFORT_FRACTION = 0.25  # model_hero.json: scale = 0.25·effort/kp

assert [t.name for t in ACTOR_TERMS] == sorted(t.name for t in ACTOR_TERMS), "terms must be alphabetical"
assert FRAME_DIM == 135 and ACTOR_DIM == 675


def action_scale() -> NDArray[np.float64]:
    """Per-joint action scale 0.25·effort/kp in BODY_JOINTS order, from the robot's motors."""
    return np.array([ACTION_SCALE_EFFORT_FRACTION * m.effort / m.kp for m in g1.BODY_MOTORS])


def term_slices() -> dict[str, slice]:
    """Where each term lies inside one frame (FRAME_DIM values)."""
    out, start = {}, 0
    for t in ACTOR_TERMS:
        out[t.name] = slice(start, start + t.dim)
        start += t.dim
    return out


def term_major_index() -> NDArray[np.int64]:
    """``x_term_major = x_frame_major[index]``: for each term-major position, its frame-major position."""
    idx = []
    slices = term_slices()
    for t in ACTOR_TERMS:
        s = slices[t.name]
        for k in range(HISTORY):  # oldest first
            idx.extend(range(k * FRAME_DIM + s.start, k * FRAME_DIM + s.stop))
    return np.asarray(idx, dtype=np.int64)


def frame_major_index() -> NDArray[np.int64]:
    """``x_frame_major = x_term_major[index]`` (the inverse permutation of :func:`term_major_index`)."""
    inv = np.empty(ACTOR_DIM, dtype=np.int64)
    inv[term_major_index()] = np.arange(ACTOR_DIM)
    return inv


def to_term_major(x_frame_major: NDArray) -> NDArray:
    """Frame-major actor input(s) (…, 675) → the term-major layout the network was trained on."""
    x = np.asarray(x_frame_major)
    if x.shape[-1] != ACTOR_DIM:
        raise InvalidInputError(f"actor input must have {ACTOR_DIM} values in its last axis, got {x.shape[-1]}")
    return x[..., term_major_index()]


def stack_history(frames: list[NDArray]) -> NDArray[np.float64]:
    """The frame-major actor input from the frames seen since reset (oldest first, each FRAME_DIM values).

    Fewer than HISTORY frames are padded as the training padded them (HISTORY_PADDING: the first frame);
    more keep the newest HISTORY."""
    if not frames:
        raise InvalidInputError("the actor history needs at least one frame")
    fs = [np.asarray(f, dtype=float) for f in frames]
    if any(f.shape != (FRAME_DIM,) for f in fs):
        raise InvalidInputError(f"every actor frame must have {FRAME_DIM} values")
    fs = fs[-HISTORY:]
    fs = [fs[0]] * (HISTORY - len(fs)) + fs
    return np.concatenate(fs)
