"""A library of reach reference clips for training the tracking policy: HERO's own IK and planner on the CPU.

Paper appendix ("Architecture and Training"): reaching targets are sampled in the robot frame from
[0.1, −0.5, 0.65] m to [0.5, 0.5, 1.15] m with yaw in [−60°, 60°], and a motion planner turns each target into
upper-body and end-effector reference trajectories. Here each sampled target goes through
:class:`~hero.kinematics.ik.ReachIK` (whole-body goal: base height and 29 joints) and
:class:`~hero.planning.planner.ReferencePlanner` (collision-free 50 Hz reference from the standing pose), and the
clips are stored in one NPZ that the mjlab task loads (``load_library``). Loading needs only numpy; building
imports the IK and planner.

NPZ fields (F frames over C clips, concatenated clip after clip):
``q_body`` (F, 29) BODY_JOINTS order; ``base_height`` (F,) m; ``palm_pos`` (F, 2, 3) and ``palm_quat`` (F, 2, 4,
w x y z) of the left and right palm in the pelvis frame; ``palm_pos_walk`` / ``palm_quat_walk`` the same with the
waist at zero (the arm reference while walking, as in the authors' ``hero_isaacsim/utils/ee_residual.py``);
``clip_start`` and ``clip_length`` (C,); ``clip_hand`` (C,) 0 = left, 1 = right; ``dt`` (s); ``format``
(LIBRARY_FORMAT).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError, ModelNotFoundError
from hero.robot import g1
from hero.robot.g1 import Hand

LIBRARY_FORMAT = "hero-reference-library-v1"
HANDS = (Hand.LEFT, Hand.RIGHT)  # palm axis order in the arrays


@dataclass(frozen=True)
class LibraryConfig:
    """Target sampling for the clip library (SI units, heading frame of the standing robot)."""

    clips: int = 64
    # Paper appendix "Architecture and Training": targets sampled in the robot frame from
    # [0.1 m, −0.5 m, 0.65 m] to [0.5 m, 0.5 m, 1.15 m], yaw in [−60°, 60°].
    x_range: tuple[float, float] = (0.1, 0.5)
    y_range: tuple[float, float] = (-0.5, 0.5)
    z_range: tuple[float, float] = (0.65, 1.15)
    yaw_range: tuple[float, float] = (float(np.deg2rad(-60.0)), float(np.deg2rad(60.0)))
    # The paper gives no pitch / roll range; the authors' benchmark placement (data_tools/reach_specs.py) uses
    # pitch −15°..10°, roll ±10°.
    pitch_range: tuple[float, float] = (float(np.deg2rad(-15.0)), float(np.deg2rad(10.0)))
    roll_range: tuple[float, float] = (float(np.deg2rad(-10.0)), float(np.deg2rad(10.0)))
    # a target's y must not lie further than this across the midline from its hand (m): the box's far
    # side is the other hand's
    max_cross_midline: float = 0.1
    max_attempts_per_clip: int = 20
    seed: int = 0

    def __post_init__(self) -> None:
        if int(self.clips) != self.clips or not 1 <= self.clips <= 100_000:
            raise InvalidInputError(f"clips must be an integer in [1, 100000], got {self.clips}")
        for name in ("x_range", "y_range", "z_range", "yaw_range", "pitch_range", "roll_range"):
            lo, hi = getattr(self, name)
            if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
                raise InvalidInputError(f"LibraryConfig.{name} must be finite with low ≤ high, got {(lo, hi)}")
        if not 0.0 <= self.max_cross_midline <= 0.5:
            raise InvalidInputError(f"max_cross_midline must lie in [0, 0.5] m, got {self.max_cross_midline}")
        if int(self.max_attempts_per_clip) != self.max_attempts_per_clip or self.max_attempts_per_clip < 1:
            raise InvalidInputError("max_attempts_per_clip must be an integer ≥ 1")
        if int(self.seed) != self.seed or self.seed < 0:
            raise InvalidInputError(f"seed must be an integer ≥ 0, got {self.seed}")


@dataclass(frozen=True)
class ReferenceLibrary:
    """The loaded clips (see the module docstring for the fields)."""

    q_body: NDArray[np.float32]
    base_height: NDArray[np.float32]
    palm_pos: NDArray[np.float32]
    palm_quat: NDArray[np.float32]
    palm_pos_walk: NDArray[np.float32]
    palm_quat_walk: NDArray[np.float32]
    clip_start: NDArray[np.int64]
    clip_length: NDArray[np.int64]
    clip_hand: NDArray[np.int64]
    dt: float

    @property
    def num_clips(self) -> int:
        return int(self.clip_start.shape[0])

    @property
    def num_frames(self) -> int:
        return int(self.q_body.shape[0])


def _quat_wxyz(R: NDArray) -> NDArray:
    from hero.geometry import quat_from_matrix

    return quat_from_matrix(R)


def sample_target(cfg: LibraryConfig, rng: np.random.Generator) -> tuple[Hand, NDArray[np.float64]]:
    """One (hand, T_heading_palm) drawn from the configured box; the hand is chosen first, y on its side."""
    from hero.kinematics.ik import target_pose

    hand = HANDS[int(rng.integers(2))]
    lo, hi = cfg.y_range
    side_lo, side_hi = (-cfg.max_cross_midline, hi) if hand is Hand.LEFT else (lo, cfg.max_cross_midline)
    y = rng.uniform(max(lo, side_lo), min(hi, side_hi))
    p = (rng.uniform(*cfg.x_range), y, rng.uniform(*cfg.z_range))
    return hand, target_pose(
        hand, p, roll=rng.uniform(*cfg.roll_range), pitch=rng.uniform(*cfg.pitch_range), yaw=rng.uniform(*cfg.yaw_range)
    )


def build_library(cfg: LibraryConfig, progress: Callable[[int, int], None] | None = None) -> dict[str, np.ndarray]:
    """Sample targets, solve and plan each from the standing pose; the NPZ arrays (see module docstring).

    A target the IK cannot reach within tolerance, or the planner cannot connect, is redrawn (at most
    ``max_attempts_per_clip`` times per clip)."""
    from hero.errors import HeroError
    from hero.kinematics.fk import Kinematics
    from hero.kinematics.ik import ReachIK
    from hero.planning.collision import CollisionWorld
    from hero.planning.planner import ReferencePlanner

    rng = np.random.default_rng(cfg.seed)
    kin = Kinematics()
    ik = ReachIK(kin)
    planner = ReferencePlanner(CollisionWorld())
    q0 = g1.default_body_pose()
    T0 = kin.standing_pelvis_pose(q0)
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("q", "h", "pp", "pq", "ppw", "pqw")}
    lengths, hands, rejected = [], [], 0
    t_start = time.perf_counter()
    while len(lengths) < cfg.clips:
        for _ in range(cfg.max_attempts_per_clip):
            hand, T_target = sample_target(cfg, rng)
            sol = ik.solve(T_target, hand, q0, T0)
            if not sol.success:
                rejected += 1
                continue
            try:
                traj = planner.plan(q0, T0, sol.q_body, sol.T_heading_pelvis, hand)
            except HeroError:
                rejected += 1
                continue
            break
        else:
            raise InvalidInputError(
                f"no reachable, plannable target in {cfg.max_attempts_per_clip} draws; widen the sampling box"
            )
        q = traj.q_body
        q_walk = q.copy()
        q_walk[:, g1.WAIST_SLICE] = 0.0
        T = np.stack([traj.T_pelvis_palm[h] for h in HANDS], axis=1)  # (T, 2, 4, 4)
        T_walk = np.stack([kin.T_pelvis_palm_batch(h, q_walk) for h in HANDS], axis=1)
        parts["q"].append(q)
        parts["h"].append(traj.base_height)
        parts["pp"].append(T[..., :3, 3])
        parts["pq"].append(_quat_wxyz(T[..., :3, :3]))
        parts["ppw"].append(T_walk[..., :3, 3])
        parts["pqw"].append(_quat_wxyz(T_walk[..., :3, :3]))
        lengths.append(len(q))
        hands.append(HANDS.index(hand))
        if progress is not None:
            progress(len(lengths), cfg.clips)
    lengths_a = np.asarray(lengths, dtype=np.int64)
    return {
        "format": np.array(LIBRARY_FORMAT),
        "dt": np.array(planner.config.dt),
        "q_body": np.concatenate(parts["q"]).astype(np.float32),
        "base_height": np.concatenate(parts["h"]).astype(np.float32),
        "palm_pos": np.concatenate(parts["pp"]).astype(np.float32),
        "palm_quat": np.concatenate(parts["pq"]).astype(np.float32),
        "palm_pos_walk": np.concatenate(parts["ppw"]).astype(np.float32),
        "palm_quat_walk": np.concatenate(parts["pqw"]).astype(np.float32),
        "clip_start": np.concatenate([[0], np.cumsum(lengths_a)[:-1]]).astype(np.int64),
        "clip_length": lengths_a,
        "clip_hand": np.asarray(hands, dtype=np.int64),
        "rejected_targets": np.array(rejected),
        "build_seconds": np.array(time.perf_counter() - t_start),
        "seed": np.array(cfg.seed),
    }


def save_library(arrays: dict[str, np.ndarray], path: str | Path, command: str = "") -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(p, command=np.array(command), **arrays)
    return p


def load_library(path: str | Path) -> ReferenceLibrary:
    """Read and check a library NPZ (raises ModelNotFoundError / InvalidInputError with the reason)."""
    p = Path(path)
    if not p.is_file():
        raise ModelNotFoundError(f"reference library not found: {p} (build one with `hero train references`)")
    try:
        z = np.load(p, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise InvalidInputError(f"{p} is not a readable NPZ file: {exc}") from None
    with z:
        if "format" not in z or str(z["format"]) != LIBRARY_FORMAT:
            raise InvalidInputError(f"{p} is not a {LIBRARY_FORMAT} file")
        lib = ReferenceLibrary(
            q_body=z["q_body"],
            base_height=z["base_height"],
            palm_pos=z["palm_pos"],
            palm_quat=z["palm_quat"],
            palm_pos_walk=z["palm_pos_walk"],
            palm_quat_walk=z["palm_quat_walk"],
            clip_start=z["clip_start"],
            clip_length=z["clip_length"],
            clip_hand=z["clip_hand"],
            dt=float(z["dt"]),
        )
    n = lib.num_frames
    shapes = {
        "q_body": (n, 29),
        "base_height": (n,),
        "palm_pos": (n, 2, 3),
        "palm_quat": (n, 2, 4),
        "palm_pos_walk": (n, 2, 3),
        "palm_quat_walk": (n, 2, 4),
    }
    for name, shape in shapes.items():
        if getattr(lib, name).shape != shape:
            raise InvalidInputError(f"{p}: {name} has shape {getattr(lib, name).shape}, expected {shape}")
    c = lib.num_clips
    if c < 1 or lib.clip_length.shape != (c,) or lib.clip_hand.shape != (c,):
        raise InvalidInputError(f"{p}: clip_start, clip_length and clip_hand must be (C,) with C ≥ 1")
    if np.any(lib.clip_length < 1) or int(lib.clip_start[-1] + lib.clip_length[-1]) != n:
        raise InvalidInputError(f"{p}: the clips must tile the {n} frames")
    if not all(np.all(np.isfinite(getattr(lib, k))) for k in shapes):
        raise InvalidInputError(f"{p}: non-finite values in the clips")
    return lib


def add_library_arguments(parser) -> None:
    """The options of ``hero train references``."""
    parser.add_argument("--clips", type=int, default=2000, help="number of reference clips (default: 2000)")
    parser.add_argument("--out", default="runs/ppo/references.npz", help="library NPZ to write")
    parser.add_argument("--seed", type=int, default=0)


def library_config_from_args(args) -> LibraryConfig:
    return LibraryConfig(clips=args.clips, seed=args.seed)
