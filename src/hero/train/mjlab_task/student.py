"""Initialising the PPO actor from a distilled student (the DAgger route of the tracking policy).

The student checkpoint format is read in exactly one function, :func:`read_student_checkpoint`; pointing it at
the distillation route's own checkpoint layout is the only change needed to accept those files. Expected here:
a ``torch.save`` dict

``{"format": STUDENT_FORMAT, "config": {"obs_dim": 675, "lower_dim": 15, "upper_dim": 14, "hidden_dims":
[512, 256, 128], "activation": "elu", "input_layout": "frame_major" | "term_major"},
"state_dict": {"lower.<i>.weight", "lower.<i>.bias", "upper.<i>.weight", …},
"obs_mean": (675,) optional, "obs_std": (675,) optional}``

where ``lower.<i>`` / ``upper.<i>`` are the Linear layers of two ``nn.Sequential`` MLPs (ELU between) and the
student normalises its input as (x − obs_mean) / obs_std when the statistics are present (same input layout as
the weights); without them it reads x as it is.
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn

from hero.errors import InvalidInputError, ModelNotFoundError
from hero.train.mjlab_task import layout

STUDENT_FORMAT = "hero-dual-actor-v1"
# Sample count credited to a student's normaliser statistics, so that PPO's first rollouts refine them
# instead of replacing them.
STUDENT_NORMALIZER_COUNT = 1_000_000


@dataclass(frozen=True)
class StudentWeights:
    """Linear layers (weight, bias) of both heads, input columns already in the training (term-major) layout."""

    lower: tuple[tuple[torch.Tensor, torch.Tensor], ...]
    upper: tuple[tuple[torch.Tensor, torch.Tensor], ...]
    obs_mean: torch.Tensor | None
    obs_std: torch.Tensor | None


def _layers(state: dict, prefix: str) -> tuple[tuple[torch.Tensor, torch.Tensor], ...]:
    idx = sorted({int(k.split(".")[1]) for k in state if k.startswith(prefix + ".") and k.endswith(".weight")})
    if not idx:
        raise InvalidInputError(f"student checkpoint has no '{prefix}.<i>.weight' layers")
    return tuple((state[f"{prefix}.{i}.weight"].float(), state[f"{prefix}.{i}.bias"].float()) for i in idx)


def read_student_checkpoint(path: str | Path) -> StudentWeights:
    """Read a student checkpoint (format in the module docstring) and bring its inputs to the term-major layout."""
    p = Path(path)
    if not p.is_file():
        raise ModelNotFoundError(f"student checkpoint not found: {p}")
    try:
        ckpt = torch.load(p, map_location="cpu", weights_only=True)
    except (RuntimeError, OSError, EOFError, ValueError, pickle.UnpicklingError) as exc:
        raise InvalidInputError(f"{p} is not a readable torch checkpoint: {exc}") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != STUDENT_FORMAT:
        raise InvalidInputError(f"{p} is not a {STUDENT_FORMAT} checkpoint")
    cfg = ckpt.get("config", {})
    if (cfg.get("obs_dim"), cfg.get("lower_dim"), cfg.get("upper_dim")) != (
        layout.ACTOR_DIM,
        layout.LOWER_ACTIONS,
        layout.UPPER_ACTIONS,
    ):
        raise InvalidInputError(
            f"{p}: student has obs_dim/lower_dim/upper_dim {cfg.get('obs_dim')}/{cfg.get('lower_dim')}/"
            f"{cfg.get('upper_dim')}, the task needs {layout.ACTOR_DIM}/{layout.LOWER_ACTIONS}/{layout.UPPER_ACTIONS}"
        )
    if cfg.get("activation", "elu") != "elu":
        raise InvalidInputError(f"{p}: student activation must be elu, got {cfg.get('activation')!r}")
    in_layout = cfg.get("input_layout", layout.DEPLOY_LAYOUT)
    if in_layout not in (layout.DEPLOY_LAYOUT, layout.TRAIN_LAYOUT):
        raise InvalidInputError(f"{p}: input_layout must be frame_major or term_major, got {in_layout!r}")
    perm = torch.as_tensor(layout.term_major_index()) if in_layout == layout.DEPLOY_LAYOUT else None

    def to_train(x: torch.Tensor | None, axis: int) -> torch.Tensor | None:
        if x is None or perm is None:
            return None if x is None else x.float()
        return x.float().index_select(axis, perm)

    state = ckpt["state_dict"]
    lower, upper = _layers(state, "lower"), _layers(state, "upper")
    lower = ((to_train(lower[0][0], 1), lower[0][1]),) + lower[1:]
    upper = ((to_train(upper[0][0], 1), upper[0][1]),) + upper[1:]
    mean, std = ckpt.get("obs_mean"), ckpt.get("obs_std")
    return StudentWeights(
        lower,
        upper,
        to_train(None if mean is None else torch.as_tensor(mean), 0),
        to_train(None if std is None else torch.as_tensor(std), 0),
    )


def apply_student(actor: nn.Module, weights: StudentWeights) -> None:
    """Copy the student's layers (and normaliser statistics) into a DualActorModel; shapes must agree."""
    for head, layers in (("lower", weights.lower), ("upper", weights.upper)):
        linears = [m for m in getattr(actor.mlp, head) if isinstance(m, nn.Linear)]
        if len(linears) != len(layers):
            raise InvalidInputError(f"student {head} head has {len(layers)} layers, the actor {len(linears)}")
        with torch.no_grad():
            for lin, (w, b) in zip(linears, layers):
                if lin.weight.shape != w.shape or lin.bias.shape != b.shape:
                    raise InvalidInputError(
                        f"student {head} layer {tuple(w.shape)} does not match the actor's {tuple(lin.weight.shape)}"
                    )
                lin.weight.copy_(w)
                lin.bias.copy_(b)
    norm = getattr(actor, "obs_normalizer", None)
    if not hasattr(norm, "_mean"):
        return
    with torch.no_grad():
        if weights.obs_mean is None or weights.obs_std is None:  # identity: mean 0, (std + eps) = 1
            mean, std = torch.zeros_like(norm._mean), torch.ones_like(norm._std)
        else:
            mean, std = weights.obs_mean.reshape(norm._mean.shape), weights.obs_std.reshape(norm._std.shape)
        # rsl-rl normalises as (x − mean) / (std + eps): store std − eps so the student's scaling is kept
        s = (std - norm.eps).clamp(min=1e-6)
        norm._mean.copy_(mean)
        norm._std.copy_(s)
        norm._var.copy_(s.square())
        norm.count.fill_(STUDENT_NORMALIZER_COUNT)
