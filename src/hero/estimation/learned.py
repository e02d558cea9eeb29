"""Learned forward models (paper §3.2): residual FK η and residual leg odometry ξ, and their direct
("no residual") variants, trained on MOCAP data; estimators that plug into the HERO loop.

- η: x ∈ R¹⁰ (waist + one arm encoders) and FK(x) → residual translation (3) and 6-D rotation (6);
  f_EE(x) = FK(x) ⊕ η(x, FK(x)).
- ξ: leg states y_t, y_0 ∈ R⁶ and O_FK(y_t, y_0) → residual; f_odom = O_FK ⊕ ξ(y_t, y_0, O_FK).
- direct: the same network regressing the pose itself from x (or y_t, y_0), the paper's "Learned FK, no
  residual" row of Table 6.

Networks are 3-layer MLPs (two hidden layers shared, then one linear layer per head: translation and
rotation), trained with MSE on standardised targets. Training needs PyTorch (imported lazily); a loaded
model runs in NumPy, which keeps one call far below the 0.2 ms budget and torch out of the control loop.
Checkpoints (``torch.save`` of plain tensors and dicts) carry their configuration and normalisation.

Odometry convention: O(y_t, y_0) is the pelvis pose at t in the pelvis frame at 0, T_pelvis0_pelvist,
computed with the sole assumed fixed: T_pelvis_sole(y_0) · T_pelvis_sole(y_t)⁻¹ (the paper writes it
FK(y_0) ⊖ FK(y_t) with FK the pelvis in the ankle-rooted chain).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError
from hero.estimation.chain import arm_chain, arm_state, leg_chain, leg_state
from hero.estimation.odometry import OdometryAnchor
from hero.geometry import compose, inverse, matrix_from_rot6d, rot6d_from_matrix
from hero.kinematics.fk import Kinematics
from hero.robot.g1 import Hand, Side
from hero.robot.interface import Proprioception

KINDS = ("fk", "odometry")
MAX_PAIR_GAP_S = 20.0  # our choice: odometry pairs span ≤ 20 s, about one reach + hold of the HERO loop
# Our choice: the share of ξ's training pairs whose first end is a trajectory's start (the robot standing).
# The HERO loop anchors its odometry when a goal starts, usually from standing, and pairs drawn uniformly
# almost never begin there (1 in 3,000 with 60 s chunks): on the twin, uniform pairs left ξ 1.19 cm off from
# a standing anchor against 0.40 cm on uniform validation pairs (docs/decisions.md).
START_ANCHOR_FRACTION = 0.3


@dataclass(frozen=True)
class ModelConfig:
    """What one learned model is and how it is trained."""

    kind: str = "fk"  # "fk" (η) or "odometry" (ξ)
    residual: bool = True  # False: regress the pose directly (Table 6, "no residual")
    side: str = "right"  # the hand (fk) or the leg (odometry)
    hidden: int = 256
    epochs: int = 40
    batch_size: int = 1024
    lr: float = 1e-3
    weight_decay: float = 1e-5
    rotation_weight: float = 1.0
    max_pair_gap_s: float = MAX_PAIR_GAP_S
    # ξ only: also feed the IMU's gravity direction at t and at 0 (6 inputs). Not in the paper, whose ξ sees
    # the legs alone; here the box feet rock on the floor, which leg encoders cannot see (docs/twin.md).
    imu: bool = False
    # ξ only: also feed the other leg's encoders at t and 0 (12 inputs). Not in the paper, whose ξ sees one leg;
    # with both soles planted, the two legs together constrain the stance foot's tilt that one leg cannot see.
    both_legs: bool = False
    pairs_per_epoch: int = 100_000
    start_anchor_fraction: float = START_ANCHOR_FRACTION  # ξ only: training pairs anchored at a standing start
    seed: int = 0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InvalidInputError(f"model kind must be one of {KINDS}, got {self.kind!r}")
        if self.side not in ("left", "right"):
            raise InvalidInputError(f"side must be 'left' or 'right', got {self.side!r}")
        if not 8 <= self.hidden <= 4096:
            raise InvalidInputError(f"hidden width must lie in [8, 4096], got {self.hidden}")
        if not 1 <= self.epochs <= 100_000 or not 1 <= self.batch_size <= 1 << 20:
            raise InvalidInputError("epochs and batch size must be positive")
        if not (0 < self.lr < 1 and self.weight_decay >= 0 and self.rotation_weight > 0):
            raise InvalidInputError("lr must lie in (0, 1), weight decay ≥ 0, rotation weight > 0")
        if not 0.02 <= self.max_pair_gap_s <= 3600:
            raise InvalidInputError(f"max pair gap must lie in [0.02, 3600] s, got {self.max_pair_gap_s}")
        if not 0.0 <= self.start_anchor_fraction <= 1.0:
            raise InvalidInputError(f"start-anchor fraction must lie in [0, 1], got {self.start_anchor_fraction}")

    @property
    def hand(self) -> Hand:
        return Hand(self.side)

    @property
    def input_dim(self) -> int:
        if self.kind == "fk":
            return 10 + (9 if self.residual else 0)
        return 12 + (12 if self.both_legs else 0) + (6 if self.imu else 0) + (9 if self.residual else 0)


def checkpoint_name(kind: str, side: str, residual: bool, imu: bool = False, both_legs: bool = False) -> str:
    """File stem `hero bench fk` looks for: fk_right, fk_direct_right, odometry_left, odometry_direct_left,
    odometry_imu_left (ξ with the IMU's gravity direction), odometry_legs_left (ξ with both legs)."""
    return f"{kind}{'' if residual else '_direct'}{'_legs' if both_legs else ''}{'_imu' if imu else ''}_{side}"


def odometry_parts(q_body: NDArray, quat_imu: NDArray, cfg: ModelConfig) -> list[NDArray]:
    """ξ's per-instant inputs: the leg's encoders, then the other leg's (``both_legs``), then the IMU's gravity
    direction (``imu``); ξ sees each at t and at 0 (:func:`odometry_inputs`)."""
    parts = [leg_state(q_body, cfg.hand)]
    if cfg.both_legs:
        parts.append(leg_state(q_body, cfg.hand.other))
    if cfg.imu:
        parts.append(gravity_in_pelvis(quat_imu))
    return parts


def odometry_inputs(parts_t: list[NDArray], parts_0: list[NDArray]) -> NDArray:
    """(y_t, y_0, [other_t, other_0], [g_t, g_0]): each part at t, then at 0."""
    return np.concatenate([v for pair in zip(parts_t, parts_0) for v in pair], axis=-1)


# ---------------------------------------------------------------------- features
def pose9(T: NDArray) -> NDArray:
    """(…, 9): translation and the 6-D rotation of poses (…, 4, 4)."""
    return np.concatenate([T[..., :3, 3], rot6d_from_matrix(T[..., :3, :3])], axis=-1)


def pose_from9(v: NDArray) -> NDArray:
    """Poses (…, 4, 4) from (…, 9) translation + 6-D rotation (Gram–Schmidt)."""
    v = np.asarray(v, float)
    if v.shape == (9,):  # the 50 Hz path: one pose, no broadcasting machinery
        a1, a2 = v[3:9:2], v[4:9:2]
        b1 = a1 / np.sqrt(a1 @ a1)
        a2 = a2 - (b1 @ a2) * b1
        b2 = a2 / np.sqrt(a2 @ a2)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 3] = b1, b2, v[:3]
        T[0, 2] = b1[1] * b2[2] - b1[2] * b2[1]
        T[1, 2] = b1[2] * b2[0] - b1[0] * b2[2]
        T[2, 2] = b1[0] * b2[1] - b1[1] * b2[0]
        return T
    T = np.zeros(v.shape[:-1] + (4, 4))
    T[..., :3, :3] = matrix_from_rot6d(v[..., 3:])
    T[..., :3, 3] = v[..., :3]
    T[..., 3, 3] = 1.0
    return T


def gravity_in_pelvis(quat_wxyz: NDArray) -> NDArray:
    """(…, 3) unit gravity direction in the pelvis frame from IMU quaternions (w, x, y, z)."""
    q = np.asarray(quat_wxyz, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return -np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)


def odometry_fk(T_pelvis_sole0: NDArray, T_pelvis_sole_t: NDArray) -> NDArray:
    """O_FK = T_pelvis0_pelvist with the sole fixed: T_pelvis_sole(y_0) · T_pelvis_sole(y_t)⁻¹."""
    return T_pelvis_sole0 @ inverse(T_pelvis_sole_t)


# ---------------------------------------------------------------------- the network in NumPy
@dataclass
class NumpyMLP:
    """Forward pass of a trained network: two hidden ELU layers, then translation and rotation heads."""

    weights: list[tuple[NDArray, NDArray]]  # hidden layers (W, b), W: (out, in)
    head_t: tuple[NDArray, NDArray]
    head_r: tuple[NDArray, NDArray]
    in_mean: NDArray
    in_std: NDArray
    out_mean: NDArray  # (9,)
    out_std: NDArray

    def __call__(self, x: NDArray) -> NDArray:
        """(…, in) → (…, 9) in target units (translation m, 6-D rotation)."""
        h = (np.asarray(x, float) - self.in_mean) / self.in_std
        for W, b in self.weights:
            h = h @ W.T + b
            h = np.maximum(h, 0.0) + np.expm1(np.minimum(h, 0.0))  # ELU
        return (h @ self._head_W.T + self._head_b) * self.out_std + self.out_mean

    def __post_init__(self) -> None:
        self._head_W = np.vstack([self.head_t[0], self.head_r[0]])
        self._head_b = np.concatenate([self.head_t[1], self.head_r[1]])


@dataclass
class LearnedModel:
    """A trained η / ξ / direct model with its configuration; evaluates in NumPy."""

    config: ModelConfig
    net: NumpyMLP
    history: dict = field(default_factory=dict)

    def inputs(self, state: NDArray, T_fk9: NDArray | None) -> NDArray:
        if self.config.residual:
            return np.concatenate([state, T_fk9], axis=-1)
        return state

    def predict(self, state: NDArray, T_fk: NDArray | None) -> NDArray:
        """(…, 4, 4) poses: FK ⊕ residual, or the direct prediction."""
        fk9 = pose9(T_fk) if self.config.residual else None
        out = pose_from9(self.net(self.inputs(state, fk9)))
        return T_fk @ out if self.config.residual else out

    def save(self, path: str | os.PathLike) -> None:
        import torch

        n = self.net
        blob = {
            "format": "hero-learned-1",
            "config": asdict(self.config),
            "history": self.history,
            "hidden": [(torch.tensor(W), torch.tensor(b)) for W, b in n.weights],
            "head_t": tuple(torch.tensor(a) for a in n.head_t),
            "head_r": tuple(torch.tensor(a) for a in n.head_r),
            "norm": {k: torch.tensor(getattr(n, k)) for k in ("in_mean", "in_std", "out_mean", "out_std")},
        }
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        torch.save(blob, path)


def load_model(path: str | os.PathLike) -> LearnedModel:
    """Load a checkpoint written by :meth:`LearnedModel.save` (or ``hero train``)."""
    import torch

    p = Path(path)
    if not p.is_file():
        raise InvalidInputError(f"checkpoint not found: {p}; train one with `hero train fk|odometry`")
    try:
        blob = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # a corrupt or foreign file
        raise InvalidInputError(f"{p} is not a HERO learned-model checkpoint ({exc})") from None
    if not isinstance(blob, dict) or blob.get("format") != "hero-learned-1":
        raise InvalidInputError(f"{p} is not a HERO learned-model checkpoint")
    cfg = ModelConfig(**blob["config"])
    np_ = lambda t: t.detach().cpu().numpy().astype(np.float64)  # noqa: E731
    net = NumpyMLP(
        weights=[(np_(W), np_(b)) for W, b in blob["hidden"]],
        head_t=tuple(np_(a) for a in blob["head_t"]),
        head_r=tuple(np_(a) for a in blob["head_r"]),
        **{k: np_(v) for k, v in blob["norm"].items()},
    )
    return LearnedModel(cfg, net, blob.get("history", {}))


# ---------------------------------------------------------------------- training data
@dataclass
class Samples:
    """Inputs and targets (9 = translation + 6-D rotation) of one split."""

    inputs: NDArray
    targets: NDArray


class FkData:
    """η / direct-FK samples of one hand from a MOCAP dataset: every 50 Hz step is one sample."""

    def __init__(self, ds, cfg: ModelConfig):
        a = ds.arrays
        hand = cfg.hand
        h = 0 if hand is Hand.LEFT else 1
        self.state = arm_state(a["q"], hand)
        self.T_true = inverse(a["T_room_pelvis"]) @ a["T_room_palm"][:, h]
        self.T_fk = arm_chain(hand).forward(self.state)
        self.train, self.val = ds.split("train"), ds.split("val")
        self.cfg = cfg

    def samples(self, idx: NDArray, rng: np.random.Generator | None = None) -> Samples:
        T_fk, T_true = self.T_fk[idx], self.T_true[idx]
        if self.cfg.residual:
            return Samples(np.concatenate([self.state[idx], pose9(T_fk)], -1), pose9(inverse(T_fk) @ T_true))
        return Samples(self.state[idx], pose9(T_true))


class OdometryData:
    """ξ / direct-odometry samples: temporal pairs (m, n), m ≤ n ≤ m + gap, within one trajectory."""

    def __init__(self, ds, cfg: ModelConfig):
        a = ds.arrays
        leg = cfg.hand
        self.state = leg_state(a["q"], leg)
        self.T_pelvis_sole = leg_chain(leg).forward(self.state)
        self.T_room_pelvis = a["T_room_pelvis"]
        self.q, self.quat_imu = a["q"], a["quat_imu"]
        self.traj = ds.trajectory_id()
        self.max_gap = int(round(cfg.max_pair_gap_s * float(ds.metadata.get("control_rate_hz", 50))))
        self.train, self.val = ds.split("train"), ds.split("val")
        self.cfg = cfg

    def starts(self, idx: NDArray) -> NDArray:
        """Indices in ``idx`` (a contiguous split) where a trajectory begins: the robot standing."""
        first = np.r_[True, self.traj[idx][1:] != self.traj[idx][:-1]]
        return idx[first]

    def pairs(
        self, idx: NDArray, n: int, rng: np.random.Generator, start_fraction: float = 0.0
    ) -> tuple[NDArray, NDArray]:
        """``n`` pairs with both ends in ``idx`` and in the same trajectory; ``start_fraction`` of them begin
        at a trajectory's start."""
        m = rng.choice(idx, size=n)
        if start_fraction > 0:
            anchored = rng.random(n) < start_fraction
            m[anchored] = rng.choice(self.starts(idx), size=int(anchored.sum()))
        k = m + rng.integers(0, self.max_gap + 1, size=n)
        k = np.minimum(k, idx[-1])
        ok = self.traj[k] == self.traj[m]
        return m[ok], k[ok]

    def samples(
        self, idx: NDArray, rng: np.random.Generator, n: int | None = None, start_fraction: float = 0.0
    ) -> Samples:
        m, k = self.pairs(idx, n or self.cfg.pairs_per_epoch, rng, start_fraction)
        return self.pair_samples(m, k)

    def features(self, m: NDArray, k: NDArray, cfg: ModelConfig | None = None) -> NDArray:
        """ξ's state inputs of pairs (m, k) for ``cfg`` (default: this data's): y_t = step k, y_0 = step m."""
        cfg = cfg or self.cfg
        return odometry_inputs(
            odometry_parts(self.q[k], self.quat_imu[k], cfg), odometry_parts(self.q[m], self.quat_imu[m], cfg)
        )

    def pair_samples(self, m: NDArray, k: NDArray) -> Samples:
        O_fk = odometry_fk(self.T_pelvis_sole[m], self.T_pelvis_sole[k])
        O_true = inverse(self.T_room_pelvis[m]) @ self.T_room_pelvis[k]
        y = self.features(m, k)
        if self.cfg.residual:
            return Samples(np.concatenate([y, pose9(O_fk)], -1), pose9(inverse(O_fk) @ O_true))
        return Samples(y, pose9(O_true))


def make_data(ds, cfg: ModelConfig):
    return FkData(ds, cfg) if cfg.kind == "fk" else OdometryData(ds, cfg)


# ---------------------------------------------------------------------- training
def _build_torch(cfg: ModelConfig):
    import torch
    from torch import nn

    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            self.body = nn.Sequential(
                nn.Linear(cfg.input_dim, cfg.hidden), nn.ELU(), nn.Linear(cfg.hidden, cfg.hidden), nn.ELU()
            )
            self.head_t = nn.Linear(cfg.hidden, 3)
            self.head_r = nn.Linear(cfg.hidden, 6)

        def forward(self, x):
            h = self.body(x)
            return torch.cat([self.head_t(h), self.head_r(h)], -1)

    return Net()


def build_network(cfg: ModelConfig):
    """The torch module of a configuration (untrained): for shape tests and training."""
    return _build_torch(cfg)


def train_model(
    ds,
    cfg: ModelConfig,
    progress: Callable[[int, dict], None] | None = None,
    data=None,
) -> LearnedModel:
    """Train η / ξ (or a direct model) on the dataset's train split; validation loss every epoch."""
    import torch

    torch.set_num_threads(1)  # these MLPs train faster on one thread than with threads contending for cores
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    data = data or make_data(ds, cfg)
    val = (
        data.samples(data.val, np.random.default_rng(cfg.seed + 1))
        if cfg.kind == "odometry"
        else data.samples(data.val)
    )

    def train_samples() -> Samples:
        if cfg.kind == "fk":
            return data.samples(data.train)
        return data.samples(data.train, rng, start_fraction=cfg.start_anchor_fraction)

    first = train_samples()
    in_mean, in_std = first.inputs.mean(0), first.inputs.std(0) + 1e-6
    out_mean, out_std = first.targets.mean(0), first.targets.std(0) + 1e-6
    net = _build_torch(cfg)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg.epochs)
    w = torch.tensor([1.0] * 3 + [cfg.rotation_weight] * 6)

    def tensors(s: Samples):
        x = torch.tensor((s.inputs - in_mean) / in_std, dtype=torch.float32)
        y = torch.tensor((s.targets - out_mean) / out_std, dtype=torch.float32)
        return x, y

    def loss_fn(pred, y):
        return ((pred - y) ** 2 * w).mean()

    xv, yv = tensors(val)
    history: dict[str, list[float]] = {
        "train_loss": [],
        "val_loss": [],
        "val_translation_m": [],
        "val_rotation_rad": [],
    }
    val_start = None
    if cfg.kind == "odometry":  # also judged as the HERO loop uses ξ: anchored where the robot stands
        val_start = data.samples(data.val, np.random.default_rng(cfg.seed + 2), start_fraction=1.0)
        xs, _ = tensors(val_start)
        history.update(val_start_translation_m=[], val_start_rotation_rad=[])
    for epoch in range(cfg.epochs):
        s = first if epoch == 0 or cfg.kind == "fk" else train_samples()
        x, y = tensors(s)
        perm = torch.randperm(len(x))
        net.train()
        total, count = 0.0, 0
        for i in range(0, len(x), cfg.batch_size):
            b = perm[i : i + cfg.batch_size]
            loss = loss_fn(net(x[b]), y[b])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(b)
            count += len(b)
        sched.step()
        net.eval()
        with torch.no_grad():
            pv = net(xv)
            vloss = float(loss_fn(pv, yv))
        pred9 = pv.numpy().astype(np.float64) * out_std + out_mean
        te, re = _pose9_errors(pred9, val.targets)
        history["train_loss"].append(total / max(count, 1))
        history["val_loss"].append(vloss)
        history["val_translation_m"].append(te)
        history["val_rotation_rad"].append(re)
        if val_start is not None:
            with torch.no_grad():
                ps = net(xs).numpy().astype(np.float64) * out_std + out_mean
            ts, rs = _pose9_errors(ps, val_start.targets)
            history["val_start_translation_m"].append(ts)
            history["val_start_rotation_rad"].append(rs)
        if progress is not None:
            progress(epoch, {k: v[-1] for k, v in history.items()})
    sd = {k: v.detach().numpy().astype(np.float64) for k, v in net.state_dict().items()}
    mlp = NumpyMLP(
        weights=[(sd["body.0.weight"], sd["body.0.bias"]), (sd["body.2.weight"], sd["body.2.bias"])],
        head_t=(sd["head_t.weight"], sd["head_t.bias"]),
        head_r=(sd["head_r.weight"], sd["head_r.bias"]),
        in_mean=in_mean,
        in_std=in_std,
        out_mean=out_mean,
        out_std=out_std,
    )
    return LearnedModel(cfg, mlp, history)


def _pose9_errors(pred9: NDArray, true9: NDArray) -> tuple[float, float]:
    """Mean translation (m) and rotation (rad) distance between two sets of 9-D poses."""
    from hero.geometry import rotation_angle

    te = np.linalg.norm(pred9[:, :3] - true9[:, :3], axis=1).mean()
    Rp, Rt = matrix_from_rot6d(pred9[:, 3:]), matrix_from_rot6d(true9[:, 3:])
    re = rotation_angle(np.swapaxes(Rt, -1, -2) @ Rp).mean()
    return float(te), float(re)


# ---------------------------------------------------------------------- estimators for the HERO loop
class LearnedEndEffector:
    """f_EE(x) = FK(x) ⊕ η(x, FK(x)) per hand (``EndEffectorEstimator``); a direct model is also accepted."""

    name = "learned"

    def __init__(self, kinematics: Kinematics, models: dict[Hand, LearnedModel]):
        self.kinematics = kinematics
        for h, m in models.items():
            if m.config.kind != "fk" or m.config.hand is not h:
                raise InvalidInputError(
                    f"the {h.value}-hand estimator needs an fk model for that hand, got "
                    f"{m.config.kind} / {m.config.side}"
                )
        self.models = dict(models)

    @classmethod
    def load(cls, kinematics: Kinematics, paths: dict[Hand, str | os.PathLike]) -> LearnedEndEffector:
        return cls(kinematics, {h: load_model(p) for h, p in paths.items()})

    def T_pelvis_palm(self, hand: Hand, obs: Proprioception) -> NDArray:
        if hand not in self.models:
            raise InvalidInputError(f"no learned FK model for the {hand.value} hand")
        x = arm_state(obs.q, hand)
        T_fk = self.kinematics.T_pelvis_palm(hand, obs.q) if self.models[hand].config.residual else None
        return self.models[hand].predict(x, T_fk)


class LearnedLegOdometry:
    """T_heading_pelvis = T_heading_pelvis0 ⊕ O_FK(y_t, y_0) ⊕ ξ(y_t, y_0, O_FK) (``BaseOdometry``)."""

    name = "learned"

    def __init__(self, kinematics: Kinematics, model: LearnedModel, T_heading_pelvis0: NDArray | None = None):
        self.kinematics = kinematics
        if model.config.kind != "odometry":
            raise InvalidInputError(f"leg odometry needs an odometry model, got {model.config.kind}")
        self.model = model
        self.leg = model.config.hand
        self._anchor = OdometryAnchor(kinematics, T_heading_pelvis0)
        self._T_heading_pelvis0 = np.eye(4)
        self._y0: NDArray | None = None

    @classmethod
    def load(
        cls, kinematics: Kinematics, path: str | os.PathLike, T_heading_pelvis0: NDArray | None = None
    ) -> LearnedLegOdometry:
        return cls(kinematics, load_model(path), T_heading_pelvis0)

    def reset(self, obs: Proprioception, T_heading_pelvis0: NDArray | None = None) -> None:
        """Anchor at the start pose (``estimation.odometry.OdometryAnchor``) and take y_0 from ``obs``."""
        self._T_heading_pelvis0 = self._anchor.reset(obs, T_heading_pelvis0, self.T_heading_pelvis)
        self._y0 = [v.copy() for v in odometry_parts(obs.q, obs.quat_imu, self.model.config)]
        self._S0 = self.kinematics.T_pelvis_sole(self.leg, obs.q)

    def T_pelvis0_pelvis(self, obs: Proprioception) -> NDArray:
        if self._y0 is None:
            raise RuntimeError("LearnedLegOdometry.reset() must be called before use")
        O_fk = (
            odometry_fk(self._S0, self.kinematics.T_pelvis_sole(self.leg, obs.q))
            if self.model.config.residual
            else None
        )
        return self.model.predict(
            odometry_inputs(odometry_parts(obs.q, obs.quat_imu, self.model.config), self._y0), O_fk
        )

    def T_heading_pelvis(self, obs: Proprioception) -> NDArray:
        return compose(self._T_heading_pelvis0, self.T_pelvis0_pelvis(obs))


def write_history(model: LearnedModel, out: Path, stem: str) -> None:
    """``<stem>_history.json`` and ``<stem>_curves.png`` (train / validation loss and errors per epoch)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = model.history
    (out / f"{stem}_history.json").write_text(json.dumps({"config": asdict(model.config), **h}, indent=2))
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    ep = np.arange(1, len(h["train_loss"]) + 1)
    ax[0].semilogy(ep, h["train_loss"], label="train")
    ax[0].semilogy(ep, h["val_loss"], label="validation")
    ax[0].set(xlabel="epoch", ylabel="MSE (standardised)", title=f"{stem}: loss")
    ax[0].legend()
    ax[1].plot(ep, 100 * np.asarray(h["val_translation_m"]), label="uniform pairs")
    ax[1].set(xlabel="epoch", ylabel="cm", title="validation translation error")
    ax[2].plot(ep, np.rad2deg(h["val_rotation_rad"]), label="uniform pairs")
    ax[2].set(xlabel="epoch", ylabel="deg", title="validation rotation error")
    if h.get("val_start_translation_m"):
        ax[1].plot(ep, 100 * np.asarray(h["val_start_translation_m"]), label="from a standing start")
        ax[2].plot(ep, np.rad2deg(h["val_start_rotation_rad"]), label="from a standing start")
        ax[1].legend()
        ax[2].legend()
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / f"{stem}_curves.png", dpi=110)
    plt.close(fig)


def end_effector_checkpoints(models: str | os.PathLike) -> dict[Hand, Path]:
    """Where η for each palm lies in a `hero train` folder (fk_left.pt, fk_right.pt)."""
    return {h: Path(models) / f"{checkpoint_name('fk', h.value, True)}.pt" for h in Hand}


def odometry_checkpoint(
    models: str | os.PathLike, leg: Side = Side.LEFT, imu: bool = False, both_legs: bool = False
) -> Path:
    """Where ξ for one leg lies in a `hero train` folder (odometry_left.pt; odometry_imu_left.pt with ``imu``,
    odometry_legs_left.pt with ``both_legs``)."""
    return Path(models) / f"{checkpoint_name('odometry', leg.value, True, imu, both_legs)}.pt"


def load_learned_end_effector(models: str | os.PathLike, kinematics: Kinematics) -> LearnedEndEffector:
    """η for both palms from a `hero train` folder."""
    return LearnedEndEffector.load(kinematics, end_effector_checkpoints(models))


def load_learned_odometry(
    models: str | os.PathLike,
    kinematics: Kinematics,
    leg: Side = Side.LEFT,
    T_heading_pelvis0: NDArray | None = None,
    imu: bool = False,
    both_legs: bool = False,
) -> LearnedLegOdometry:
    """ξ for one leg from a `hero train` folder."""
    return LearnedLegOdometry.load(kinematics, odometry_checkpoint(models, leg, imu, both_legs), T_heading_pelvis0)
