"""ONNX export of the trained actor in the deploy layout (layout module docstring).

Input ``obs`` [1, 675] frame-major (oldest frame first), output ``actions`` [1, 29] in BODY_JOINTS order (the
mean action; targets are formed as in ``layout``). The graph permutes the input to the term-major training
layout and applies the actor's observation normaliser. Metadata (comma-joined strings, as mjlab writes them)
carry the joint names, PD gains, default pose, action scale, residual joints and the observation layout.
"""

from __future__ import annotations

import copy
from pathlib import Path

import onnx
import torch
from torch import nn

from hero.robot import g1
from hero.train.mjlab_task import layout


class DeployPolicy(nn.Module):
    """Frame-major input → permutation → normaliser → both heads."""

    def __init__(self, actor: nn.Module):
        super().__init__()
        self.register_buffer("perm", torch.as_tensor(layout.term_major_index(), dtype=torch.long))
        self.normalizer = copy.deepcopy(actor.obs_normalizer).cpu()
        self.mlp = copy.deepcopy(actor.mlp).cpu()

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.mlp(self.normalizer(obs.index_select(1, self.perm)))


def deploy_metadata(run_path: str = "") -> dict[str, str]:
    def csv(xs) -> str:
        return ",".join(f"{x:.6g}" if isinstance(x, float) else str(x) for x in xs)

    default = g1.default_body_pose()
    return {
        "run_path": run_path,
        "joint_names": csv(g1.BODY_JOINTS),
        "joint_stiffness": csv(float(m.kp) for m in g1.BODY_MOTORS),
        "joint_damping": csv(float(m.kd) for m in g1.BODY_MOTORS),
        "default_joint_pos": csv(float(v) for v in default),
        "action_scale": csv(float(v) for v in layout.action_scale()),
        "action_clip": str(layout.ACTION_CLIP),
        "residual_joints": csv(layout.RESIDUAL_JOINTS),
        "observation_names": csv(t.name for t in layout.ACTOR_TERMS),
        "observation_dims": csv(t.dim for t in layout.ACTOR_TERMS),
        "observation_terms_scale": csv(float(t.scale) for t in layout.ACTOR_TERMS),
        "observation_clip": str(layout.OBS_CLIP),
        "history_length": str(layout.HISTORY),
        "input_layout": layout.DEPLOY_LAYOUT,
        "history_padding": layout.HISTORY_PADDING,
    }


def export_onnx(actor: nn.Module, path: str | Path, run_path: str = "") -> Path:
    """Write the actor as ONNX (opset 18, batch 1) with the deploy metadata; returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    model = DeployPolicy(actor).eval()
    torch.onnx.export(
        model,
        (torch.zeros(1, layout.ACTOR_DIM),),
        str(p),
        export_params=True,
        opset_version=18,
        input_names=["obs"],
        output_names=["actions"],
        dynamic_axes={},
        dynamo=False,
    )
    proto = onnx.load(str(p))
    for k, v in deploy_metadata(run_path).items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = k, v
    onnx.save(proto, str(p))
    return p
