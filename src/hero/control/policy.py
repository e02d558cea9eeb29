"""The learned whole-body tracker π_t (paper §3.1) behind the ``Tracker`` interface: an ONNX network run by
onnxruntime on the contract of :mod:`hero.control.policy_contract`.

Each 50 Hz step builds one observation frame from the loop's inputs (encoders, IMU, h_t, q_t, ΔE of both palms)
and the previous action, runs the network on the last five frames and sends the 29 joint position targets to the
robot's own PD (no feed-forward torque, no velocity target). The shipped policy (``control/data/policy.onnx``,
trained by ``hero train policy``) loads by default; a model whose contract does not match the robot is refused.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hero.control.checks import check_observation, check_tracker_input, finite_or
from hero.control.policy_contract import (
    ACTION_CLIP,
    ACTION_DIM,
    OBS_DIM,
    PolicyState,
    check_contract,
    decode_metadata,
    joint_targets,
)
from hero.control.tracker import TrackerInput
from hero.errors import InvalidInputError, ModelNotFoundError
from hero.robot.g1 import Hand
from hero.robot.interface import JointCommand, Proprioception

POLICY_ENV_VAR = "HERO_POLICY"  # a policy.onnx to use instead of the shipped one


def shipped_policy_path() -> Path:
    """The policy trained with ``hero train policy`` and shipped inside the package."""
    return Path(__file__).parent / "data" / "policy.onnx"


def default_policy_path() -> Path:
    """``$HERO_POLICY`` if set, else the shipped policy."""
    env = os.environ.get(POLICY_ENV_VAR)
    return Path(env).expanduser() if env else shipped_policy_path()


def load_session(path: str | os.PathLike, threads: int = 1):
    """An onnxruntime session on the CPU and the model's decoded metadata; refuses a model that does not
    match the robot's contract."""
    import onnxruntime as ort

    path = Path(path)
    if not path.is_file():
        raise ModelNotFoundError(
            f"policy model not found: {path} (train one with `hero train policy`, export it with `hero export policy`)"
        )
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    opts.log_severity_level = 3
    try:
        session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types for unreadable files
        raise InvalidInputError(f"{path} is not a readable ONNX model: {exc}") from exc
    meta = decode_metadata(session.get_modelmeta().custom_metadata_map)
    check_contract(meta)
    inputs, outputs = session.get_inputs(), session.get_outputs()
    if len(inputs) != 1 or inputs[0].name != meta["input_name"] or list(inputs[0].shape) != [1, OBS_DIM]:
        got = [(i.name, i.shape) for i in inputs]
        raise InvalidInputError(
            f"the policy must take one input {meta['input_name']!r} of shape [1, {OBS_DIM}], got {got}"
        )
    if len(outputs) != 1 or outputs[0].name != meta["output_name"] or list(outputs[0].shape) != [1, ACTION_DIM]:
        got = [(o.name, o.shape) for o in outputs]
        raise InvalidInputError(
            f"the policy must give one output {meta['output_name']!r} of shape [1, {ACTION_DIM}], got {got}"
        )
    return session, meta


class PolicyTracker:
    """π_t: observation history → ONNX network → joint position targets (see the module docstring)."""

    name = "policy"

    def __init__(self, model_path: str | os.PathLike | None = None, threads: int = 1):
        self.path = Path(model_path) if model_path is not None else default_policy_path()
        self.session, self.metadata = load_session(self.path, threads)
        self._input = self.metadata["input_name"]
        self.state = PolicyState()

    def reset(self, obs: Proprioception, T_heading_pelvis: np.ndarray | None = None) -> None:
        """Zero history, unless the robot is the one of the last step, still running (``PolicyState.reset``)."""
        check_observation(obs)
        self.state.reset(obs.time)

    def run(self, x: np.ndarray) -> np.ndarray:
        """The network on one input vector (OBS_DIM,): the raw action, non-finite entries replaced by the last."""
        a = np.asarray(self.session.run(None, {self._input: x[None, :].astype(np.float32)})[0], dtype=float)
        return np.clip(finite_or(a.reshape(ACTION_DIM), self.state.last_action), -ACTION_CLIP, ACTION_CLIP)

    def act(self, inp: TrackerInput) -> np.ndarray:
        """The raw action of one step (advances the history)."""
        check_tracker_input(inp)
        a = self.run(self.state.observe(inp))
        self.state.commit(a, inp.obs.time)
        return a

    def step(self, inp: TrackerInput) -> JointCommand:
        a = self.act(inp)
        return JointCommand(
            q_target=joint_targets(a, inp.ref.q_body),
            hand_closure={h: float(np.clip(inp.hand_closure.get(h, 0.0), 0.0, 1.0)) for h in Hand},
        )
