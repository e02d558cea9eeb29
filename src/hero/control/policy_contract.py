"""The learned tracker π_t's contract: what goes into the network, what comes out, and how it reaches the motors.

Observation (paper §3.1; the authors' layout, ``hero_isaacsim/config_values/observation.py``): the paper's 14
terms h00–h13 and the authors' term h15 (the reference pelvis roll and pitch), in the order of their names, 137
values per 50 Hz frame, each multiplied by its scale and clipped to ±100; five frames of history, frame-major and
oldest first (``[frame t−4 | … | frame t]``), the frames before the first one filled with zeros
(``checkpoints/example/model_hero.json``: ``frame_major_hero_v1``, ``history_padding: zeros``). h15 is in the
authors' code, not in the paper's 14 terms: our teacher leans the pelvis as the planner asks, and nothing else in the
observation says how far (docs/decisions.md, "the reference pelvis tilt in π_t's observation").

Action (``model_hero.json`` ``hero_residual_upper_v1``): 29 values in the G1's joint order, clipped to ±100, scaled
per joint by 0.25·effort/kp; legs and waist (0–14, the lower head) are position targets around the default pose,
the arms (15–28, the upper head) residuals on the reference arm joints; the targets go to the robot's own PD.

Pure NumPy: the run-time tracker (``control.policy``), the DAgger trainer and the PPO route share it.
"""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from hero.control.tracker import HISTORY_LENGTH, TrackerInput
from hero.errors import InvalidInputError
from hero.robot import g1
from hero.robot.g1 import Hand

CONTRACT = "hero_policy_v1"


@dataclass(frozen=True)
class ObservationTerm:
    """One term of an observation frame: the authors' term index (hNN) and name, width and scale."""

    index: int
    name: str
    dim: int
    scale: float = 1.0

    @property
    def key(self) -> str:
        """The authors' full term name, e.g. ``h09_dof_pos``; frames concatenate terms in the order of these."""
        return f"h{self.index:02d}_{self.name}"


# hero_isaacsim/config_values/observation.py: HERO_TERM_DIMS, HERO_TERM_SCALES, H1_ACTOR_TERM_NAMES (h00–h13),
# and the authors' h15_ref_root_pitch_roll (managers/observation/hero.py)
OBSERVATION_TERMS: tuple[ObservationTerm, ...] = (
    ObservationTerm(0, "actions", 29),  # the previous raw action
    ObservationTerm(1, "base_ang_vel", 3, 0.25),  # pelvis gyro, pelvis frame
    ObservationTerm(2, "command_ang_vel", 1),  # yaw-rate command
    ObservationTerm(3, "command_base_height", 1, 2.0),  # h_t
    ObservationTerm(4, "command_lin_vel", 2),  # vx, vy command, heading frame
    ObservationTerm(5, "command_stand", 1),  # the walk flag: 1 walking, 0 standing (the authors' name is inverted)
    ObservationTerm(6, "command_waist_dofs", 3),  # reference waist yaw, roll, pitch
    ObservationTerm(7, "dif_local_rigid_body_pos_ee", 6),  # palm Δp, left then right
    ObservationTerm(8, "dif_local_rigid_body_rot_ee", 12),  # palm rotation residual (6-D), left then right
    ObservationTerm(9, "dof_pos", 29),  # q − q_default
    ObservationTerm(10, "dof_vel", 29, 0.05),  # q̇
    ObservationTerm(11, "projected_gravity", 3),
    ObservationTerm(12, "ref_upper_dof_pos", 14),  # reference arm joints, absolute
    ObservationTerm(13, "roll_and_pitch", 2),  # pelvis roll, pitch (IMU)
    ObservationTerm(15, "ref_root_pitch_roll", 2),  # reference pelvis roll, pitch (that order, as h13)
)
OBSERVATION_CLIP = 100.0  # config_values/observation.py: clip_observations
HISTORY_LAYOUT = "frame_major_oldest_first"
HISTORY_PADDING = "zeros"
FRAME_DIM = sum(t.dim for t in OBSERVATION_TERMS)  # 137
OBS_DIM = FRAME_DIM * HISTORY_LENGTH  # 685
# the walk flag turns on above these command magnitudes (model_hero.json hero_command: stand_speed_thr,
# stand_yaw_rate_thr)
WALK_SPEED_THRESHOLD = 0.15  # m/s
WALK_YAW_RATE_THRESHOLD = 0.2  # rad/s

ACTION_DIM = g1.NUM_BODY_JOINTS
LOWER_ACTIONS = slice(0, 15)  # legs + waist: the lower head (model_hero.json action_split [15, 14])
UPPER_ACTIONS = slice(15, 29)  # arms: the upper head, residual on the reference (residual_dof_indices 15–28)
ACTION_CLIP = 100.0  # hero_isaacsim/managers/action/hero_joint_control.py
ACTION_SCALE_FACTOR = 0.25  # model_hero.json: action_scale 0.25, by_effort_limit_over_p_gain
CONTROL_DT = 0.02  # s, model_hero.json policy_dt (50 Hz)
ONNX_INPUT = "obs"
ONNX_OUTPUT = "actions"


def term_slices() -> dict[str, slice]:
    """Where each term sits inside one frame."""
    out, start = {}, 0
    for t in OBSERVATION_TERMS:
        out[t.name] = slice(start, start + t.dim)
        start += t.dim
    return out


_SLICES = term_slices()
_SCALES = np.concatenate([np.full(t.dim, t.scale) for t in OBSERVATION_TERMS])
LAST_ACTION_COLUMNS = np.arange(_SLICES["actions"].start, _SLICES["actions"].stop) + FRAME_DIM * (HISTORY_LENGTH - 1)


def kp() -> np.ndarray:
    return np.array([m.kp for m in g1.BODY_MOTORS])


def kd() -> np.ndarray:
    return np.array([m.kd for m in g1.BODY_MOTORS])


def effort_limit() -> np.ndarray:
    return np.array([m.effort for m in g1.BODY_MOTORS])


def action_scale() -> np.ndarray:
    """0.25 · effort / kp per joint (the authors' `sim2sim/plant_params.py`: 0.3507 hips/knees, 0.5475 hip yaw
    and waist yaw, …)."""
    return ACTION_SCALE_FACTOR * effort_limit() / kp()


_DEFAULT = g1.default_body_pose()
_ACTION_SCALE = action_scale()


def joint_targets(action: np.ndarray, q_ref_body: np.ndarray) -> np.ndarray:
    """The 29 PD position targets of an action: default + scale·a on legs and waist, q_ref + scale·a on the arms."""
    a = np.clip(np.asarray(action, dtype=float), -ACTION_CLIP, ACTION_CLIP)
    base = _DEFAULT.copy()
    base[UPPER_ACTIONS] = np.asarray(q_ref_body, dtype=float)[UPPER_ACTIONS]
    return base + _ACTION_SCALE * a


def action_from_targets(q_target: np.ndarray, q_ref_body: np.ndarray) -> np.ndarray:
    """The action whose targets are ``q_target`` (the inverse of :func:`joint_targets`, before the clip)."""
    base = _DEFAULT.copy()
    base[UPPER_ACTIONS] = np.asarray(q_ref_body, dtype=float)[UPPER_ACTIONS]
    return (np.asarray(q_target, dtype=float) - base) / _ACTION_SCALE


def palm_residual_terms(inp: TrackerInput) -> tuple[np.ndarray, np.ndarray]:
    """Δp (6) and the 6-D rotation residual (12), left then right, from ΔE = ee_t⁻¹ · f_EE (pelvis frame).

    The authors' convention (``hero_isaacsim/utils/ee_residual.py``): Δp = p_cur − p_ref in pelvis axes, and the
    first two columns, row by row, of R_cur⁻¹ R_ref."""
    dp, rot = np.empty(6), np.empty(12)
    for k, h in enumerate((Hand.LEFT, Hand.RIGHT)):
        if h not in inp.delta_ee or h not in inp.ref.T_pelvis_palm:
            raise InvalidInputError(f"the policy needs ΔE and ee_t for both palms; the {h.value} one is missing")
        dE, ee = inp.delta_ee[h], inp.ref.T_pelvis_palm[h]
        dp[3 * k : 3 * k + 3] = ee[:3, :3] @ dE[:3, 3]
        rot[6 * k : 6 * k + 6] = dE[:3, :3].T[:, :2].reshape(6)
    return dp, rot


def roll_pitch_of(R: np.ndarray) -> np.ndarray:
    """(roll, pitch) of a rotation, Z-Y-X Euler angles (the IMU's ``Proprioception.roll_pitch``)."""
    return np.array([np.arctan2(R[2, 1], R[2, 2]), np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))])


def observation_frame(inp: TrackerInput, last_action: np.ndarray) -> np.ndarray:
    """One frame (FRAME_DIM values, scaled, clipped) of the run-time inputs and the previous action."""
    obs, ref = inp.obs, inp.ref
    v = np.asarray(inp.velocity_command, dtype=float)
    walking = float(np.hypot(v[0], v[1]) > WALK_SPEED_THRESHOLD or abs(v[2]) > WALK_YAW_RATE_THRESHOLD)
    dp, rot = palm_residual_terms(inp)
    q_ref = np.asarray(ref.q_body, dtype=float)
    f = np.empty(FRAME_DIM)
    s = _SLICES
    f[s["actions"]] = last_action
    f[s["base_ang_vel"]] = obs.gyro
    f[s["command_ang_vel"]] = v[2]
    f[s["command_base_height"]] = ref.base_height
    f[s["command_lin_vel"]] = v[:2]
    f[s["command_stand"]] = walking
    f[s["command_waist_dofs"]] = q_ref[12:15]
    f[s["dif_local_rigid_body_pos_ee"]] = dp
    f[s["dif_local_rigid_body_rot_ee"]] = rot
    f[s["dof_pos"]] = np.asarray(obs.q, dtype=float) - _DEFAULT
    f[s["dof_vel"]] = obs.dq
    f[s["projected_gravity"]] = obs.projected_gravity
    f[s["ref_upper_dof_pos"]] = q_ref[15:29]
    f[s["roll_and_pitch"]] = obs.roll_pitch
    f[s["ref_root_pitch_roll"]] = roll_pitch_of(np.asarray(ref.T_heading_pelvis, dtype=float)[:3, :3])
    return np.clip(f * _SCALES, -OBSERVATION_CLIP, OBSERVATION_CLIP)


class ObservationHistory:
    """The last HISTORY_LENGTH frames as the network's input: frame-major, oldest first, zeros before the first."""

    def __init__(self, length: int = HISTORY_LENGTH):
        self._frames: deque[np.ndarray] = deque(maxlen=length)
        self.length = length

    def __len__(self) -> int:
        return len(self._frames)

    def clear(self) -> None:
        self._frames.clear()

    def push(self, frame: np.ndarray) -> None:
        frame = np.asarray(frame, dtype=np.float32)
        if frame.shape != (FRAME_DIM,):
            raise InvalidInputError(f"an observation frame has {FRAME_DIM} values, got shape {frame.shape}")
        self._frames.append(frame)

    def vector(self) -> np.ndarray:
        out = np.zeros(self.length * FRAME_DIM, dtype=np.float32)
        n = len(self._frames)
        for k, fr in enumerate(self._frames):
            start = (self.length - n + k) * FRAME_DIM
            out[start : start + FRAME_DIM] = fr
        return out


class PolicyState:
    """What a running policy carries from step to step: the observation history and its previous action.

    A reset keeps both when the robot is the one of the last step, still running (a new goal in the middle of a
    run: the motors still hold the last targets); otherwise the history starts from zeros."""

    def __init__(self) -> None:
        self.history = ObservationHistory()
        self.last_action = np.zeros(ACTION_DIM)
        self.last_time: float | None = None

    def reset(self, time: float) -> None:
        continuing = self.last_time is not None and 0.0 < time - self.last_time <= 3 * CONTROL_DT
        if not continuing:
            self.history.clear()
            self.last_action = np.zeros(ACTION_DIM)
            self.last_time = None

    def observe(self, inp: TrackerInput) -> np.ndarray:
        """Push this step's frame; the network's input (OBS_DIM,)."""
        self.history.push(observation_frame(inp, self.last_action))
        return self.history.vector()

    def commit(self, action: np.ndarray, time: float) -> None:
        """The action this step sent (the next frame's ``actions`` term)."""
        self.last_action = np.clip(np.asarray(action, dtype=float), -ACTION_CLIP, ACTION_CLIP)
        self.last_time = float(time)


def history_index(segment_lengths: np.ndarray, length: int = HISTORY_LENGTH) -> np.ndarray:
    """For frames stored back to back in segments, the row of each history slot: ``(N, length)`` indices into
    ``[zero_row, frame_0, frame_1, …]`` (0 = the zero padding before a segment's first frame), oldest first."""
    lengths = np.asarray(segment_lengths, dtype=np.int64)
    if lengths.ndim != 1 or np.any(lengths < 1):
        raise InvalidInputError("segment lengths must be a 1-D array of positive integers")
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    n = int(lengths.sum())
    row = np.arange(n)
    seg_start = np.repeat(starts, lengths)
    lag = np.arange(length - 1, -1, -1)  # oldest first
    idx = row[:, None] - lag[None, :]
    return np.where(idx >= seg_start[:, None], idx + 1, 0)


def contract_metadata() -> dict[str, object]:
    """The contract as the robot defines it: joints, gains, default pose, action and observation layout."""
    return {
        "contract": CONTRACT,
        "joint_names": list(g1.BODY_JOINTS),
        "default_joint_pos": _DEFAULT.tolist(),
        "joint_stiffness": kp().tolist(),
        "joint_damping": kd().tolist(),
        "effort_limit": effort_limit().tolist(),
        "action_scale": _ACTION_SCALE.tolist(),
        "action_clip": ACTION_CLIP,
        "action_split": [LOWER_ACTIONS.stop - LOWER_ACTIONS.start, UPPER_ACTIONS.stop - UPPER_ACTIONS.start],
        "action_residual_indices": list(range(UPPER_ACTIONS.start, UPPER_ACTIONS.stop)),
        "action_residual_reference": "ref_upper_dof_pos",
        "control_type": "P",
        "control_dt": CONTROL_DT,
        "observation_names": [t.name for t in OBSERVATION_TERMS],
        "observation_keys": [t.key for t in OBSERVATION_TERMS],
        "observation_dims": [t.dim for t in OBSERVATION_TERMS],
        "observation_scales": [t.scale for t in OBSERVATION_TERMS],
        "observation_clip": OBSERVATION_CLIP,
        "frame_dim": FRAME_DIM,
        "history_length": HISTORY_LENGTH,
        "history_layout": HISTORY_LAYOUT,
        "history_padding": HISTORY_PADDING,
        "obs_dim": OBS_DIM,
        "input_name": ONNX_INPUT,
        "output_name": ONNX_OUTPUT,
    }


CONTRACT_KEYS = tuple(contract_metadata())


def encode_metadata(meta: Mapping[str, object]) -> dict[str, str]:
    """String values for ONNX ``metadata_props``: each value JSON-encoded."""
    return {str(k): json.dumps(v) for k, v in meta.items()}


def decode_metadata(props: Mapping[str, str]) -> dict[str, object]:
    """The inverse of :func:`encode_metadata`; refuses values that are not JSON."""
    out: dict[str, object] = {}
    for k, v in props.items():
        try:
            out[k] = json.loads(v)
        except (TypeError, json.JSONDecodeError) as exc:
            raise InvalidInputError(f"policy metadata {k!r} is not JSON: {v!r}") from exc
    return out


def check_contract(meta: Mapping[str, object]) -> None:
    """Refuse a model whose contract differs from the robot's, naming the first mismatching entry."""
    robot = contract_metadata()
    missing = [k for k in CONTRACT_KEYS if k not in meta]
    if missing:
        raise InvalidInputError(
            f"the policy's metadata lacks {', '.join(missing)}; it was not exported by "
            f"`hero export policy` (contract {CONTRACT})"
        )
    for key in CONTRACT_KEYS:
        mine, theirs = robot[key], meta[key]
        if not _same(mine, theirs):
            raise InvalidInputError(
                f"the policy does not match this robot: {key} is {_short(theirs)} in the model "
                f"but {_short(mine)} on the robot"
            )


def _same(a: object, b: object) -> bool:
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, bool) or isinstance(a, str) or a is None:
        return a == b
    if isinstance(a, (int, float)):
        return (
            isinstance(b, (int, float))
            and not isinstance(b, bool)
            and abs(float(a) - float(b)) <= 1e-6 * max(1.0, abs(float(a)))
        )
    return a == b


def _short(v: object) -> str:
    text = json.dumps(v)
    return text if len(text) <= 120 else text[:117] + "..."
