"""MOCAP data collection on the digital twin (paper §3.2): the tracker sweeps a palm through the workspace
while the robot balances; encoders, IMU and MOCAP poses are recorded at 50 Hz.

The run is cut into chunks of ``chunk_seconds`` simulated seconds. Each chunk starts the robot standing
and visits random reachable palm targets with the HERO loop; chunk ``i`` is a pure function of
(robot, seed, i), so chunks are written independently (atomically, one NPZ each), an interrupted
collection resumes at the first missing chunk without losing any finished one, and workers can share
the chunks. The first ``train_fraction`` of the run (by time) is the training split, the rest validation
(paper: 3 h, first 2 h train, last 1 h validation).

File format (``FORMAT_VERSION``): a folder with ``metadata.json`` (format, configuration, command, twin
robot name — never its hidden parameters — and the split) and ``chunk_00000.npz`` … with, per 50 Hz step:

==================  ===========  =====================================================================
key                 shape        meaning
==================  ===========  =====================================================================
time                (T,)         s since the chunk's start
segment             (T,)         int; a new segment starts after a fall and reset (pairs never cross)
q, dq               (T, 29)      encoders (rad, rad/s), BODY_JOINTS order (what the robot reports)
quat_imu, gyro      (T, 4), (3)  pelvis IMU (w, x, y, z; rad/s)
hand                (T,)         int8, active hand (0 left, 1 right)
T_room_pelvis       (T, 4, 4)    MOCAP pose of the pelvis in the room frame (Kabsch–Umeyama on markers)
T_room_palm         (T, 2, 4, 4) MOCAP poses of the left, right palm
mocap_rmse          (T, 3)       marker-fit RMSE (m) of pelvis, left palm, right palm
true_T_world_*      (T, …)       the simulator's true pelvis / palm poses (diagnostics only: checks the
                                 MOCAP; a real robot has no such record, so no estimator trains on it)
==================  ===========  =====================================================================
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from hero.errors import HeroError, InvalidInputError

FORMAT_VERSION = "hero-mocap-1"
PAPER_HOURS = 3.0  # paper §3.2: 3 hours of MOCAP data
PAPER_TRAIN_FRACTION = 2.0 / 3.0  # paper §3.2: first 2 h train, last 1 h validation
CHUNK_GLOB = "chunk_*.npz"

# Targets of the sweep, in the heading frame: the paper's target range (§3.1: [0.1, −0.5, 0.65] to
# [0.5, 0.5, 1.15] m, yaw ±60°) with roll and pitch of our choice; y is limited to the active hand's side
# plus 0.15 m across the midline.
TARGET_LOW = (0.10, -0.50, 0.65)
TARGET_HIGH = (0.50, 0.50, 1.15)
TARGET_ACROSS_MIDLINE = 0.15
TARGET_YAW = np.deg2rad(60.0)
TARGET_ROLL = np.deg2rad(30.0)
TARGET_PITCH = (np.deg2rad(-45.0), np.deg2rad(30.0))
MAX_REFUSED_IN_ROW = 30  # then stand up again (a new segment)
MAX_FALLS_PER_CHUNK = 20
KABSCH_LIMIT_MM = 1.5  # paper §3.2: marker fits < 1.5 mm RMSE


class CollectionError(HeroError):
    """The sweep cannot make progress on this robot."""


@dataclass(frozen=True)
class CollectConfig:
    hours: float = PAPER_HOURS
    train_fraction: float = PAPER_TRAIN_FRACTION
    chunk_seconds: float = 60.0
    robot: str = "twin-a"
    seed: int = 0
    hold_seconds: float = 1.0  # s at each target after its reference ends, then the next target
    controller: str = "wbc"
    mocap_noise: float = 0.0002  # m, paper appendix (≤ 0.2 mm)
    sensor_noise: bool = False  # encoder noise on top of the twin's deviations
    # the sweep's own base odometry (tasks.reach.ODOMETRIES); the recorded data do not depend on how accurately
    # the sweep reaches its random targets
    odometry: str = "leg_fk"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.hours) and 0 < self.hours <= 24):
            raise InvalidInputError(f"hours must lie in (0, 24], got {self.hours}")
        if not 0 < self.train_fraction < 1:
            raise InvalidInputError(f"train fraction must lie in (0, 1), got {self.train_fraction}")
        if not 5 <= self.chunk_seconds <= 3600:
            raise InvalidInputError(f"chunk seconds must lie in [5, 3600], got {self.chunk_seconds}")
        if not 0 <= self.hold_seconds <= 30:
            raise InvalidInputError(f"hold seconds must lie in [0, 30], got {self.hold_seconds}")
        from hero.sim.twin import resolve_seed
        from hero.tasks.reach import ODOMETRIES

        resolve_seed(self.robot)
        if self.odometry not in ODOMETRIES or self.odometry.startswith("learned"):
            raise InvalidInputError(
                f"the sweep's odometry must be leg_fk, mocap or ground_truth, got {self.odometry!r}"
            )

    @property
    def n_chunks(self) -> int:
        return max(2, int(round(self.hours * 3600 / self.chunk_seconds)))

    @property
    def n_train_chunks(self) -> int:
        return min(self.n_chunks - 1, max(1, int(round(self.n_chunks * self.train_fraction))))


def chunk_path(out: Path, i: int) -> Path:
    return out / f"chunk_{i:05d}.npz"


class _Recorder:
    def __init__(self):
        self.rows: dict[str, list] = {
            k: []
            for k in (
                "time",
                "segment",
                "q",
                "dq",
                "quat_imu",
                "gyro",
                "hand",
                "T_room_pelvis",
                "T_room_palm",
                "mocap_rmse",
                "true_T_world_pelvis",
                "true_T_world_palm",
            )
        }

    def mark(self) -> int:
        return len(self.rows["time"])

    def truncate(self, n: int) -> None:
        for v in self.rows.values():
            del v[n:]

    def arrays(self) -> dict[str, np.ndarray]:
        out = {k: np.asarray(v) for k, v in self.rows.items()}
        for k in ("q", "dq", "quat_imu", "gyro"):
            out[k] = out[k].astype(np.float64)
        out["hand"] = out["hand"].astype(np.int8)
        out["segment"] = out["segment"].astype(np.int32)
        return out


def sample_target(rng: np.random.Generator):
    """A random palm goal (hand, T_heading_palm) in the sweep's target range."""
    from hero.kinematics.ik import target_pose
    from hero.robot.g1 import Hand

    hand = Hand.LEFT if rng.random() < 0.5 else Hand.RIGHT
    lo, hi = np.array(TARGET_LOW), np.array(TARGET_HIGH)
    p = rng.uniform(lo, hi)
    # keep y on the active hand's side (plus a little across the midline)
    y_lo, y_hi = (-TARGET_ACROSS_MIDLINE, hi[1]) if hand is Hand.LEFT else (lo[1], TARGET_ACROSS_MIDLINE)
    p[1] = rng.uniform(y_lo, y_hi)
    roll = rng.uniform(-TARGET_ROLL, TARGET_ROLL)
    pitch = rng.uniform(*TARGET_PITCH)
    yaw = rng.uniform(-TARGET_YAW, TARGET_YAW)
    return hand, target_pose(hand, p, roll, pitch, yaw)


def collect_chunk(cfg: CollectConfig, index: int) -> dict[str, np.ndarray]:
    """Simulate chunk ``index``: stand, then reach random targets one after another for chunk_seconds."""
    from hero.control.loop import LoopConfig
    from hero.kinematics.fk import Kinematics
    from hero.robot.g1 import Hand
    from hero.sim import Plant, PlantConfig
    from hero.sim.mocap import Mocap, MocapConfig
    from hero.sim.twin import DigitalTwin
    from hero.tasks.judging import TruthRecorder
    from hero.tasks.reach import SENSOR_NOISE, make_hero_loop

    rng = np.random.default_rng([cfg.seed, index])
    noise = {k: SENSOR_NOISE[k] for k in ("joint_pos_noise", "joint_vel_noise")} if cfg.sensor_noise else {}
    plant = Plant(PlantConfig(twin=DigitalTwin(cfg.robot), seed=int(rng.integers(1 << 31)), **noise))
    mocap = Mocap(plant, MocapConfig(noise_std=cfg.mocap_noise, seed=int(rng.integers(1 << 31))))
    truth = TruthRecorder(plant)
    kin = Kinematics()
    mocap_seed = int(rng.integers(1 << 31))

    def new_loop():  # after every stand-up: the odometry is anchored again from the standing robot
        return make_hero_loop(
            plant,
            cfg.controller,
            (),
            LoopConfig(goal_adjust=False),
            odometry=cfg.odometry,
            kinematics=kin,
            mocap_seed=mocap_seed,
        )

    loop = new_loop()
    rec = _Recorder()
    n_steps = int(round(cfg.chunk_seconds / plant.control_dt))
    hold_steps = int(round(cfg.hold_seconds / plant.control_dt))
    segment = refused_in_row = refused = 0
    t0 = plant.time
    while rec.mark() < n_steps:
        if segment > MAX_FALLS_PER_CHUNK:
            raise CollectionError(f"chunk {index}: the robot fell {segment} times; the twin or the sweep is too hard")
        if refused_in_row >= MAX_REFUSED_IN_ROW:  # stuck in a posture no target can be planned from
            plant.reset()
            loop = new_loop()
            segment += 1
            refused_in_row = 0
        hand, T_goal = sample_target(rng)
        try:
            loop.start(T_goal, hand)
        except HeroError:
            refused += 1
            refused_in_row += 1
            continue  # unreachable or no plan from here: draw another target
        refused_in_row = 0
        mark = rec.mark()
        steps = min(len(loop.trajectory) + hold_steps, n_steps - mark)
        fell = False
        for _ in range(steps):
            obs = plant.read()
            pel = mocap.link_pose("pelvis")
            palms = [mocap.link_pose("palm_left"), mocap.link_pose("palm_right")]
            r = rec.rows
            r["time"].append(plant.time - t0)
            r["segment"].append(segment)
            r["q"].append(obs.q)
            r["dq"].append(obs.dq)
            r["quat_imu"].append(obs.quat_imu)
            r["gyro"].append(obs.gyro)
            r["hand"].append(0 if hand is Hand.LEFT else 1)
            r["T_room_pelvis"].append(pel.T_room_link)
            r["T_room_palm"].append([palms[0].T_room_link, palms[1].T_room_link])
            r["mocap_rmse"].append([pel.rmse, palms[0].rmse, palms[1].rmse])
            T_pelvis, T_palms = truth.poses()
            r["true_T_world_pelvis"].append(T_pelvis)
            r["true_T_world_palm"].append(T_palms)
            loop.step()
            if truth.fell():
                fell = True
                break
        if fell:  # drop this target's record, stand up again, start a new segment
            rec.truncate(mark)
            plant.reset()
            loop = new_loop()
            segment += 1
    out = rec.arrays()
    out["resets"] = np.array(segment, dtype=np.int32)
    out["refused_targets"] = np.array(refused, dtype=np.int32)
    return out


def _write_chunk(out: Path, i: int, arrays: dict[str, np.ndarray]) -> None:
    tmp = out / f".chunk_{i:05d}.tmp.npz"
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, chunk_path(out, i))  # atomic: a chunk file is either complete or absent


def _work(args: tuple[CollectConfig, int, str]) -> int:
    cfg, i, out = args
    _write_chunk(Path(out), i, collect_chunk(cfg, i))
    return i


_EXTENSIBLE = ("hours", "train_fraction")


def write_metadata(out: Path, cfg: CollectConfig, command: str) -> dict:
    meta_path = out / "metadata.json"
    meta = {
        "format": FORMAT_VERSION,
        "config": asdict(cfg),
        "command": command,
        "n_chunks": cfg.n_chunks,
        "n_train_chunks": cfg.n_train_chunks,
        "control_rate_hz": 50,
        "split": "chunks [0, n_train_chunks) train, the rest validation (paper §3.2: first 2 h / last 1 h)",
    }
    if meta_path.exists():
        old = json.loads(meta_path.read_text())
        # Chunk i depends on everything but the length and the split, so a longer run extends a shorter one.
        same = {k: v for k, v in meta["config"].items() if k not in _EXTENSIBLE}
        if {k: v for k, v in old.get("config", {}).items() if k not in _EXTENSIBLE} != same:
            raise InvalidInputError(
                f"{out} holds a collection with another configuration ({old.get('config')}); "
                "use a new --out folder or the same options to resume"
            )
        if old["config"] == meta["config"]:
            meta["command"] = old.get("command", command)
    meta_path.write_text(json.dumps(meta, indent=2))
    return meta


def run_collect(cfg: CollectConfig, out: Path, workers: int = 1, command: str = "") -> Path:
    """Collect every missing chunk (resumable), with a progress bar in simulated minutes."""
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    write_metadata(out, cfg, command)
    todo = [i for i in range(cfg.n_chunks) if not chunk_path(out, i).exists()]
    done = cfg.n_chunks - len(todo)
    minutes = cfg.chunk_seconds / 60
    bar = tqdm(
        total=cfg.n_chunks * minutes,
        initial=done * minutes,
        desc="collect",
        unit="sim min",
        file=sys.stderr,
        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} simulated min [{elapsed}<{remaining}]",
    )
    jobs = [(cfg, i, str(out)) for i in todo]
    if workers <= 1:
        for job in jobs:
            _work(job)
            bar.update(minutes)
    else:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(workers) as pool:
            for _ in pool.imap_unordered(_work, jobs):
                bar.update(minutes)
    bar.close()
    return out


@dataclass
class MocapDataset:
    """A loaded collection: arrays concatenated over chunks, with chunk and split indices per step."""

    arrays: dict[str, np.ndarray]
    chunk: np.ndarray  # (T,) chunk index of each step
    train: np.ndarray  # (T,) bool
    metadata: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.chunk)

    def split(self, name: str) -> np.ndarray:
        """Indices of the 'train' or 'val' steps."""
        if name not in ("train", "val"):
            raise InvalidInputError(f"split must be 'train' or 'val', got {name!r}")
        return np.flatnonzero(self.train if name == "train" else ~self.train)

    def trajectory_id(self) -> np.ndarray:
        """One id per continuous trajectory (chunk × segment): temporal pairs are drawn within one."""
        return self.chunk.astype(np.int64) * 10_000 + self.arrays["segment"]


def load_dataset(folder: str | os.PathLike) -> MocapDataset:
    """Load every chunk of a collection folder; refuses a folder that is not one."""
    folder = Path(folder)
    meta_path = folder / "metadata.json"
    if not meta_path.is_file():
        raise InvalidInputError(f"{folder} is not a MOCAP collection (no metadata.json); run `hero collect` first")
    meta = json.loads(meta_path.read_text())
    if meta.get("format") != FORMAT_VERSION:
        raise InvalidInputError(f"{folder}: unknown format {meta.get('format')!r}, expected {FORMAT_VERSION}")
    n_train = int(meta["n_train_chunks"])
    parts, chunk_ids = [], []
    for i in range(int(meta["n_chunks"])):
        p = chunk_path(folder, i)
        if not p.exists():
            continue
        with np.load(p) as z:
            parts.append({k: z[k] for k in z.files if z[k].ndim > 0})
        chunk_ids.append(np.full(len(parts[-1]["time"]), i))
    if not parts:
        raise InvalidInputError(f"{folder} has no finished chunks yet")
    arrays = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    chunk = np.concatenate(chunk_ids)
    ds = MocapDataset(arrays=arrays, chunk=chunk, train=chunk < n_train, metadata=meta)
    if not ds.train.any() or ds.train.all():
        raise InvalidInputError(f"{folder} needs finished chunks on both sides of the train/validation split")
    return ds


def summarize(ds: MocapDataset, out: Path, stride: int = 10) -> str:
    """What a collection holds and how good its MOCAP is (against the simulator's truth); also writes
    ``summary.json``. The analytical-FK gap the twin produces is measured by ``hero bench fk``."""
    from hero.geometry import inverse, pose_error

    a = ds.arrays
    idx = np.arange(0, len(ds), stride)
    errs = []
    for k in idx:
        h = int(a["hand"][k])
        T_mocap = inverse(a["T_room_pelvis"][k]) @ a["T_room_palm"][k, h]
        T_true = inverse(a["true_T_world_pelvis"][k]) @ a["true_T_world_palm"][k, h]
        errs.append(pose_error(T_mocap, T_true))
    errs = np.array(errs)
    rate = float(ds.metadata.get("control_rate_hz", 50))
    summary = {
        "command": ds.metadata.get("command", ""),
        "robot": ds.metadata["config"]["robot"],
        "steps": len(ds),
        "train_hours": float(ds.train.sum() / rate / 3600),
        "val_hours": float((~ds.train).sum() / rate / 3600),
        "chunks": int(len(np.unique(ds.chunk))),
        "trajectories": int(len(np.unique(ds.trajectory_id()))),
        "mocap_rmse_mm": {"mean": 1e3 * float(a["mocap_rmse"].mean()), "max": 1e3 * float(a["mocap_rmse"].max())},
        "mocap_palm_in_pelvis_error": {
            "mean_mm": 1e3 * float(errs[:, 0].mean()),
            "mean_deg": float(np.rad2deg(errs[:, 1].mean())),
        },
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return (
        f"{summary['steps']} steps at 50 Hz: {summary['train_hours'] * 60:.1f} min train, "
        f"{summary['val_hours'] * 60:.1f} min validation, {summary['trajectories']} trajectories; MOCAP marker "
        f"fit RMSE {summary['mocap_rmse_mm']['mean']:.2f} mm (max {summary['mocap_rmse_mm']['max']:.2f}, limit "
        f"{KABSCH_LIMIT_MM} mm); MOCAP palm-in-pelvis vs the simulator's truth "
        f"{summary['mocap_palm_in_pelvis_error']['mean_mm']:.2f} mm / "
        f"{summary['mocap_palm_in_pelvis_error']['mean_deg']:.2f}°; wrote {out}/summary.json"
    )
