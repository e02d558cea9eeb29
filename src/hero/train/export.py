"""ONNX export of π_t with its contract (as mjlab and the authors do): ``policy.onnx`` takes ``obs`` [1, 685]
and gives ``actions`` [1, 29], the normaliser baked in; the contract (joint names and order, default pose,
kp / kd, action scales, observation layout, history length and padding) and the training record are stored in
the model's ``metadata_props``, and the same dictionary in ``policy.json`` beside it."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np

from hero.control.policy_contract import (
    ACTION_DIM,
    OBS_DIM,
    ONNX_INPUT,
    ONNX_OUTPUT,
    contract_metadata,
    encode_metadata,
)
from hero.errors import InvalidInputError, ModelNotFoundError

CHECKPOINT_FORMAT = "hero-policy-checkpoint-1"
OPSET = 18  # mjlab's export (rl/exporter_utils.py)


def save_checkpoint(path: str | os.PathLike, model, training: dict | None = None) -> Path:
    """The network, its configuration and the training record, written atomically."""
    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(
        {
            "format": CHECKPOINT_FORMAT,
            "network": model.config_dict(),
            "state_dict": model.state_dict(),
            "training": training or {},
        },
        tmp,
    )
    os.replace(tmp, path)
    return path


def load_checkpoint(path: str | os.PathLike):
    """(DualActor, training record) of a checkpoint written by :func:`save_checkpoint`."""
    import torch

    from hero.train.policy_network import DualActor

    path = Path(path)
    if not path.is_file():
        raise ModelNotFoundError(f"policy checkpoint not found: {path}")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # torch raises pickle/zip errors of several types
        raise InvalidInputError(f"{path} is not a policy checkpoint: {exc}") from exc
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        raise InvalidInputError(f"{path} is not a policy checkpoint (format {CHECKPOINT_FORMAT})")
    model = DualActor.from_config(ck["network"])
    model.load_state_dict(ck["state_dict"])
    model.eval()
    return model, dict(ck.get("training", {}))


def export_onnx(model, out_dir: str | os.PathLike, training: dict | None = None) -> Path:
    """Write ``out_dir/policy.onnx`` (contract + training record in metadata_props) and ``policy.json``."""
    import onnx
    import torch

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = model.eval()
    meta = contract_metadata()
    meta["network"] = model.config_dict()
    meta["training"] = training or {}
    onnx_path = out / "policy.onnx"
    tmp = out / ".policy.onnx.tmp"
    dummy = torch.zeros(1, OBS_DIM)
    # the TorchScript exporter, as mjlab exports (rl/exporter_utils.py: dynamo=False, fixed batch 1); torch marks
    # it deprecated, and the dynamo exporter gives the same graph in several times the time
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            model,
            (dummy,),
            str(tmp),
            input_names=[ONNX_INPUT],
            output_names=[ONNX_OUTPUT],
            opset_version=OPSET,
            dynamo=False,
            dynamic_axes={},
        )
    proto = onnx.load(str(tmp))
    del proto.metadata_props[:]
    for k, v in encode_metadata(meta).items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = k, v
    onnx.checker.check_model(proto)
    onnx.save(proto, str(tmp))
    os.replace(tmp, onnx_path)
    (out / "policy.json").write_text(json.dumps(meta, indent=2) + "\n")
    return onnx_path


def onnx_actions(path: str | os.PathLike, obs: np.ndarray) -> np.ndarray:
    """Run an exported policy on a batch of observations (N, 675), one row at a time (the graph's batch is 1)."""
    from hero.control.policy import load_session

    session, meta = load_session(path)
    obs = np.asarray(obs, dtype=np.float32).reshape(-1, OBS_DIM)
    return np.stack([session.run(None, {meta["input_name"]: row[None]})[0].reshape(ACTION_DIM) for row in obs])
