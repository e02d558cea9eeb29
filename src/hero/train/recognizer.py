"""``hero train recognizer``: the embedded perception's image model, trained on rendered table-top scenes.

Each scene puts a table of random height, size and surface, one to six catalogue objects (random yaw and position,
2–5 cm apart) and up to two unknown primitives ("other") on a textured floor under random lights; a free camera with
the D435i's intrinsics looks at them from 0.3–1.2 m, 25–70° down and up to ±60° to the side, and its colour and
depth get sensor noise. The proposals of the embedded chain (``perception.proposals``, on the table fitted to the
noisy depth) are cropped exactly as at run time and labelled from the renderer's segmentation, which only training
reads: the catalogue object covering a proposal (IoU ≥ 0.5 with its visible pixels, ≥ 80 % of the proposal), else
"other" for unknown primitives and table fragments; mixed proposals are left out. Scene seeds start at 10 000, far
from every benchmark seed (0–11 tuning, 100–102 reporting). Shards of rendered crops are kept, so an interrupted
run resumes; the trained weights and a JSON record of how they were made are written to the output folder
(``hero/perception/models/`` holds the shipped copy, docs/perception.md).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError, PerceptionError
from hero.geometry import make_pose, quat_from_matrix
from hero.perception.proposals import ProposalConfig, propose_objects
from hero.perception.recognition import (
    CLASSES,
    CROP_SIZE,
    FEATURES,
    OTHER,
    build_network,
    crop_proposal,
    proposal_features,
)
from hero.perception.table import fit_table
from hero.robot.camera import CameraIntrinsics, RGBDFrame
from hero.sim.objects import OBJECTS, ObjectPlacement, add_object, body_name
from hero.sim.rendering import offscreen_renderer

BENCHMARK_SEEDS = range(1000)  # every seed a benchmark uses lies below 1000 (0–11 tuning, 100–102 reporting)
SHARD_SCENES = 25  # scenes per shard of rendered crops
_UNKNOWN_KINDS = ("box", "cylinder", "sphere", "ellipsoid", "capsule", "box", "cylinder", "ellipsoid")
_PARK = -3.0  # m: unused objects wait this far below the floor, out of every view


@dataclass(frozen=True)
class RecognizerDataConfig:
    scenes: int = 800
    views: int = 3  # camera poses per scene
    first_seed: int = 10_000
    objects: tuple[int, int] = (1, 6)  # catalogue objects per scene
    distance: tuple[float, float] = (0.3, 1.2)  # m, camera to the point it looks at
    elevation_deg: tuple[float, float] = (25.0, 70.0)
    azimuth_deg: float = 60.0  # ± about looking straight along the table
    table_height: tuple[float, float] = (0.40, 0.95)  # m
    gap: tuple[float, float] = (0.02, 0.05)  # m between objects' footprints
    rgb_noise: tuple[float, float] = (0.0, 6.0)  # σ in 8-bit levels
    depth_noise: float = 0.0015  # σ at 1 m (m), growing with the square of the depth as a stereo camera's does
    depth_dropout: float = 0.03  # up to this share of pixels without depth

    def __post_init__(self) -> None:
        if not 1 <= self.scenes <= 100_000 or not 1 <= self.views <= 20:
            raise InvalidInputError(
                f"scenes must lie in [1, 100000] and views in [1, 20], got {self.scenes}, {self.views}"
            )
        last = self.first_seed + self.scenes
        if self.first_seed < BENCHMARK_SEEDS.stop and last > BENCHMARK_SEEDS.start:
            raise InvalidInputError(
                f"training scene seeds must not meet the benchmarks' seeds "
                f"({BENCHMARK_SEEDS.start}–{BENCHMARK_SEEDS.stop - 1}); got {self.first_seed}–{last - 1}"
            )
        if not 1 <= self.objects[0] <= self.objects[1] <= len(OBJECTS):
            raise InvalidInputError(
                f"objects per scene must satisfy 1 ≤ min ≤ max ≤ {len(OBJECTS)}, got {self.objects}"
            )
        if not 0.1 <= self.distance[0] <= self.distance[1] <= 3.0:
            raise InvalidInputError(f"camera distance must lie in [0.1, 3] m, got {self.distance}")


@dataclass(frozen=True)
class RecognizerTrainConfig:
    epochs: int = 30
    batch: int = 128
    lr: float = 2e-3
    weight_decay: float = 1e-4
    label_smoothing: float = 0.05
    validation_share: float = 0.1  # the last scenes
    seed: int = 0
    threads: int = 1  # torch threads: on a shared 2-core machine two threads ran a batch 4× slower than one

    def __post_init__(self) -> None:
        if not 1 <= self.epochs <= 1000 or not 1 <= self.batch <= 4096:
            raise InvalidInputError(
                f"epochs must lie in [1, 1000] and batch in [1, 4096], got {self.epochs}, {self.batch}"
            )
        if not 0.0 < self.lr < 1.0 or not 0.0 <= self.validation_share < 1.0:
            raise InvalidInputError("lr must lie in (0, 1) and validation_share in [0, 1)")


# ---------------------------------------------------------------------------------------------- the scene
class TrainingScene:
    """One compiled model with every catalogue object, a pool of unknown primitives, a table, a floor, lights and a
    free camera; :meth:`arrange` draws a scene from a seed by moving them, :meth:`render` takes a view."""

    def __init__(self, intrinsics: CameraIntrinsics | None = None, n_unknown: int = len(_UNKNOWN_KINDS)):
        self.intr = intrinsics or CameraIntrinsics()
        spec = mujoco.MjSpec()
        spec.visual.global_.offwidth, spec.visual.global_.offheight = self.intr.width, self.intr.height
        spec.stat.extent = 2.0  # m: the renderer's near plane is 1 % of it
        rng = np.random.default_rng(0)
        builtins = (
            mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
            mujoco.mjtBuiltin.mjBUILTIN_FLAT,
        )
        self.materials = []
        for i in range(9):
            b = builtins[i % 3]
            tex = spec.add_texture(
                name=f"tex{i}",
                type=mujoco.mjtTexture.mjTEXTURE_2D,
                builtin=b,
                rgb1=rng.uniform(0.2, 1.0, 3).tolist(),
                rgb2=rng.uniform(0.0, 0.8, 3).tolist(),
                width=256,
                height=256,
                mark=mujoco.mjtMark.mjMARK_RANDOM if i % 2 else mujoco.mjtMark.mjMARK_NONE,
                random=0.02,
                markrgb=rng.uniform(0, 1, 3).tolist(),
            )
            spec.add_material(
                name=f"mat{i}", textures=["", tex.name], texrepeat=[float(1 + i % 4)] * 2, texuniform=True
            )
            self.materials.append(f"mat{i}")
        w = spec.worldbody
        w.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], material="mat0")
        w.add_geom(
            name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.7, 0.37], pos=[0.3, 0, 0.37], material="mat1"
        )
        for i in range(2):
            w.add_light(name=f"light{i}", pos=[0, 0, 3], dir=[0, 0, -1], castshadow=False)
        w.add_camera(name="cam", pos=[0, 0, 1], fovy=self.intr.fovy_deg)
        for i, o in enumerate(OBJECTS):
            add_object(spec, ObjectPlacement(o.name, 0.3 * i, 0.0, _PARK))
        kinds = {
            "box": mujoco.mjtGeom.mjGEOM_BOX,
            "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
            "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
            "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
            "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
        }
        self.unknown_kinds = _UNKNOWN_KINDS[:n_unknown]
        for i, k in enumerate(self.unknown_kinds):
            b = w.add_body(name=f"unknown_{i}", pos=[0.3 * i, 1.0, _PARK])
            b.add_freejoint(name=f"unknown_{i}_free")
            b.add_geom(name=f"unknown_{i}_geom", type=kinds[k], size=[0.03, 0.03, 0.03])
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.table_geom = m.geom("table").id
        self.floor_geom = m.geom("floor").id
        self.cam = m.camera("cam").id
        self.mat_ids = [m.material(n).id for n in self.materials]
        self.free_qpos = {o.name: m.jnt_qposadr[m.joint(f"{body_name(o.name)}_free").id] for o in OBJECTS}
        self.unknown_qpos = [m.jnt_qposadr[m.joint(f"unknown_{i}_free").id] for i in range(n_unknown)]
        self.unknown_geom = [m.geom(f"unknown_{i}_geom").id for i in range(n_unknown)]
        self.base_rgba = m.geom_rgba.copy()
        # the class each geom shows (index into CLASSES), −1 for the table and the floor
        self.geom_class = np.full(m.ngeom, -1, np.int64)
        for g in range(m.ngeom):
            name = m.body(int(m.geom_bodyid[g])).name
            for ci, o in enumerate(OBJECTS):
                if name == body_name(o.name):
                    self.geom_class[g] = ci
            if name.startswith("unknown_"):
                self.geom_class[g] = CLASSES.index(OTHER)
        self.renderer = offscreen_renderer(m, self.intr.height, self.intr.width)
        self.table_height = 0.74

    def close(self) -> None:
        self.renderer.close()

    def arrange(self, rng: np.random.Generator, cfg: RecognizerDataConfig) -> list[str]:
        """Draw a scene: table, surfaces, objects, unknown primitives and lights. Returns the catalogue objects placed."""
        m, d = self.model, self.data
        d.qpos[:] = m.qpos0
        for i, o in enumerate(OBJECTS):  # everything parked away first
            d.qpos[self.free_qpos[o.name] : self.free_qpos[o.name] + 3] = [0.3 * i, 0.0, _PARK]
        for i, a in enumerate(self.unknown_qpos):
            d.qpos[a : a + 3] = [0.3 * i, 1.0, _PARK]
        h = float(rng.uniform(*cfg.table_height))
        depth, width = float(rng.uniform(0.5, 1.0)), float(rng.uniform(0.9, 1.6))
        m.geom_size[self.table_geom] = [depth / 2, width / 2, h / 2]
        m.geom_pos[self.table_geom] = [depth / 2, 0.0, h / 2]
        self.table_height = h
        self.table_depth = depth
        mats = rng.choice(self.mat_ids, size=2, replace=False)
        m.geom_matid[self.floor_geom], m.geom_matid[self.table_geom] = int(mats[0]), int(mats[1])
        m.mat_rgba[mats[0]] = [*rng.uniform(0.2, 1.0, 3), 1.0]
        m.mat_rgba[mats[1]] = [*rng.uniform(0.3, 1.0, 3), 1.0]
        # catalogue objects, with a slight colour change (paint, light) that keeps their hue
        n = int(rng.integers(cfg.objects[0], cfg.objects[1] + 1))
        chosen = [OBJECTS[i] for i in rng.choice(len(OBJECTS), size=n, replace=False)]
        m.geom_rgba[:] = self.base_rgba
        gain = rng.uniform(0.9, 1.1, (m.ngeom, 1))
        m.geom_rgba[:, :3] = np.clip(self.base_rgba[:, :3] * gain, 0, 1)
        n_unknown = int(rng.choice([0, 1, 2], p=[0.5, 0.3, 0.2]))
        placed: list[tuple[float, float, float]] = []
        names = []
        x_hi = min(depth - 0.05, 0.5)
        for o in chosen:
            pos = self._free_spot(rng, o.footprint_radius, placed, x_hi, width, cfg)
            if pos is None:
                continue
            yaw = float(rng.uniform(-math.pi, math.pi))
            a = self.free_qpos[o.name]
            d.qpos[a : a + 7] = [pos[0], pos[1], h + 1e-4, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
            names.append(o.name)
        for i in rng.choice(len(self.unknown_qpos), size=n_unknown, replace=False):
            g = self.unknown_geom[i]
            size = rng.uniform(0.015, 0.06, 3)
            kind = self.unknown_kinds[i]
            half_h = {
                "box": size[2],
                "cylinder": size[1],
                "sphere": size[0],
                "ellipsoid": size[2],
                "capsule": size[0] + size[1],
            }[kind]
            m.geom_size[g] = size
            m.geom_rgba[g] = [*rng.uniform(0, 1, 3), 1.0]
            pos = self._free_spot(rng, float(np.linalg.norm(size[:2])), placed, x_hi, width, cfg)
            if pos is None:
                continue
            yaw = float(rng.uniform(-math.pi, math.pi))
            a = self.unknown_qpos[i]
            d.qpos[a : a + 7] = [pos[0], pos[1], h + half_h + 1e-4, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        # lights: direction, colour and strength; the headlight's share
        for li in range(m.nlight):
            m.light_pos[li] = [rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(1.5, 3.5)]
            m.light_dir[li] = -m.light_pos[li] / np.linalg.norm(m.light_pos[li])
            tint = rng.uniform(0.85, 1.0, 3)
            m.light_diffuse[li] = tint * rng.uniform(0.2, 0.8)
            m.light_specular[li] = rng.uniform(0.0, 0.5)
            m.light_ambient[li] = rng.uniform(0.0, 0.2)
        m.vis.headlight.diffuse[:] = rng.uniform(0.1, 0.6)
        m.vis.headlight.ambient[:] = rng.uniform(0.05, 0.35)
        mujoco.mj_kinematics(m, d)
        self._placed = placed
        return names

    @staticmethod
    def _free_spot(rng, radius: float, placed: list, x_hi: float, width: float, cfg: RecognizerDataConfig):
        for _ in range(100):
            x = float(rng.uniform(0.04 + radius, max(0.05 + radius, x_hi - radius)))
            y = float(rng.uniform(-min(0.4, width / 2 - radius - 0.02), min(0.4, width / 2 - radius - 0.02)))
            gap = float(rng.uniform(*cfg.gap))
            if all(math.hypot(x - px, y - py) >= radius + pr + gap for px, py, pr in placed):
                placed.append((x, y, radius))
                return x, y
        return None

    def look(self, rng: np.random.Generator, cfg: RecognizerDataConfig) -> NDArray[np.float64]:
        """Put the camera somewhere that sees the placed objects; returns T_world_camera (optical frame)."""
        pts = np.array([(x, y) for x, y, _ in self._placed]) if self._placed else np.array([[0.25, 0.0]])
        target = np.r_[pts[rng.integers(len(pts))] + rng.normal(0, 0.04, 2), self.table_height + rng.uniform(0, 0.08)]
        dist = float(rng.uniform(*cfg.distance))
        el = math.radians(rng.uniform(*cfg.elevation_deg))
        az = math.radians(rng.uniform(-cfg.azimuth_deg, cfg.azimuth_deg))
        pos = target + dist * np.array([-math.cos(el) * math.cos(az), -math.cos(el) * math.sin(az), math.sin(el)])
        z = (target - pos) / np.linalg.norm(target - pos)  # optical axis
        x = np.cross(z, [0.0, 0.0, 1.0])
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        roll = math.radians(rng.uniform(-5, 5))
        x, y = math.cos(roll) * x + math.sin(roll) * y, -math.sin(roll) * x + math.cos(roll) * y
        R = np.stack([x, y, z], axis=1)  # optical (x right, y down, z forward) in the world
        self.model.cam_pos[self.cam] = pos
        self.model.cam_quat[self.cam] = quat_from_matrix(R @ np.diag([1.0, -1.0, -1.0]))  # MuJoCo's camera frame
        return make_pose(R, pos)

    def render(self) -> tuple[NDArray[np.uint8], NDArray[np.float32], NDArray[np.int64]]:
        """Colour, depth (m) and per-pixel class index (−1 for the table, floor and sky) from the camera."""
        r, d = self.renderer, self.data
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_camlight(self.model, d)
        r.update_scene(d, camera=self.cam)
        rgb = r.render().copy()
        r.enable_depth_rendering()
        r.update_scene(d, camera=self.cam)
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        r.update_scene(d, camera=self.cam)
        seg = r.render()
        r.disable_segmentation_rendering()
        geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        cls = np.where(geom >= 0, self.geom_class[np.clip(geom, 0, None)], -1)
        return rgb, depth, cls


def add_sensor_noise(
    rgb: NDArray[np.uint8], depth: NDArray[np.float32], rng: np.random.Generator, cfg: RecognizerDataConfig
) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
    """Colour gain and noise; depth noise growing with depth², dropped pixels, no return beyond 3 m."""
    img = rgb.astype(np.float32) * rng.uniform(0.92, 1.08, 3) * rng.uniform(0.8, 1.2)
    img += rng.normal(0.0, rng.uniform(*cfg.rgb_noise), img.shape)
    sigma = cfg.depth_noise * rng.uniform(0.0, 1.0) * depth * depth
    d = depth + rng.normal(0.0, 1.0, depth.shape).astype(np.float32) * sigma
    d[rng.random(d.shape) < rng.uniform(0.0, cfg.depth_dropout)] = 0.0
    d[(d > 3.0) | (d < 0.105)] = 0.0
    return np.clip(img, 0, 255).astype(np.uint8), d.astype(np.float32)


def label_proposal(mask: NDArray[np.bool_], classes: NDArray[np.int64]) -> int | None:
    """The class index a proposal is trained with (see the module docstring), or None when it is mixed."""
    inside = classes[mask]
    ids, counts = np.unique(inside, return_counts=True)
    best = int(np.argmax(counts))
    c, share = int(ids[best]), counts[best] / len(inside)
    other = CLASSES.index(OTHER)
    if c < 0:
        return other if share >= 0.5 else None
    if c == other:
        return other if share >= 0.8 else None
    truth = classes == c
    iou = counts[best] / (truth.sum() + mask.sum() - counts[best])
    return c if share >= 0.8 and iou >= 0.5 else None


def render_shard(
    scene: TrainingScene, seeds: range, cfg: RecognizerDataConfig, proposals: ProposalConfig | None = None
) -> dict[str, NDArray]:
    """Crops, features, labels and scene seeds of every labelled proposal in the scenes ``seeds``."""
    images, feats, labels, where = [], [], [], []
    for s in seeds:
        rng = np.random.default_rng([s, 7])
        scene.arrange(rng, cfg)
        for _ in range(cfg.views):
            T = scene.look(rng, cfg)
            rgb, depth, cls = scene.render()
            rgb, depth = add_sensor_noise(rgb, depth, rng, cfg)
            frame = RGBDFrame(rgb, depth, scene.intr, T, np.array([0.0, 0.0, 1.0]))
            try:
                table = fit_table(frame, floor_height=0.0)
            except PerceptionError:
                continue  # the view holds too little table
            for p in propose_objects(frame, table, proposals):
                lab = label_proposal(p.mask, cls)
                if lab is None:
                    continue
                images.append(crop_proposal(rgb, p))
                feats.append(proposal_features(p))
                labels.append(lab)
                where.append(s)
    return {
        "images": np.array(images, np.uint8).reshape(-1, 4, CROP_SIZE, CROP_SIZE),
        "features": np.array(feats, np.float32).reshape(-1, len(FEATURES)),
        "labels": np.array(labels, np.int64),
        "scenes": np.array(where, np.int64),
    }


def render_dataset(cfg: RecognizerDataConfig, folder: Path, progress: bool = True) -> dict[str, NDArray]:
    """Render every shard not yet in ``folder`` (resumable) and return the whole data set."""
    import torch
    from tqdm import tqdm

    torch.set_num_threads(1)  # the crops' resampling: one core, the renderer has the other
    folder.mkdir(parents=True, exist_ok=True)
    starts = range(cfg.first_seed, cfg.first_seed + cfg.scenes, SHARD_SCENES)
    todo = [s for s in starts if not (folder / f"shard_{s}.npz").is_file()]
    if todo:
        scene = TrainingScene()
        try:
            bar = tqdm(
                total=len(starts), initial=len(starts) - len(todo), desc="render", unit="shard", disable=not progress
            )
            for s in todo:
                t = time.perf_counter()
                shard = render_shard(scene, range(s, min(s + SHARD_SCENES, cfg.first_seed + cfg.scenes)), cfg)
                np.savez_compressed(folder / f"shard_{s}.npz", **shard, wall_s=time.perf_counter() - t)
                bar.update()
            bar.close()
        finally:
            scene.close()
    parts = [np.load(folder / f"shard_{s}.npz") for s in starts]
    data = {k: np.concatenate([p[k] for p in parts]) for k in ("images", "features", "labels", "scenes")}
    walls = [float(p["wall_s"]) for p in parts if "wall_s" in p]
    data["render_wall_s"] = np.array(sum(walls) if len(walls) == len(parts) else np.nan)  # NaN: not all recorded
    return data


# ---------------------------------------------------------------------------------------------- training
def _augment(images, features, gen):
    """Mirror, shift by up to 4 px, colour gain on the RGB channels; size features ×U(0.95, 1.05)."""
    import torch

    n = images.shape[0]
    x = images.float()
    flip = torch.rand(n, generator=gen) < 0.5
    x[flip] = x[flip].flip(-1)
    pad = torch.nn.functional.pad(x, (4, 4, 4, 4), value=0.0)
    pad[:, :3][pad[:, 3:4].expand(-1, 3, -1, -1) == 0] = 128.0
    dx, dy = torch.randint(0, 9, (2,), generator=gen).tolist()
    x = pad[:, :, dy : dy + CROP_SIZE, dx : dx + CROP_SIZE]
    gain = 1.0 + 0.15 * (torch.rand(n, 3, 1, 1, generator=gen) - 0.5)
    m = x[:, 3:4] > 0
    x[:, :3] = torch.where(m, (x[:, :3] * gain).clamp(0, 255), x[:, :3])
    f = features.clone()
    f[:, :5] *= 1.0 + 0.1 * (torch.rand(n, 5, generator=gen) - 0.5)
    return x, f


def train_recognizer(data: dict[str, NDArray], cfg: RecognizerTrainConfig, progress: bool = True) -> tuple[dict, dict]:
    """Train on ``data`` (render_dataset's); returns (checkpoint, history)."""
    import torch
    from tqdm import tqdm

    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    gen = torch.Generator().manual_seed(cfg.seed)
    scenes = np.unique(data["scenes"])
    n_val = int(round(cfg.validation_share * len(scenes)))
    val_scenes = scenes[len(scenes) - n_val :] if n_val else scenes[:0]
    val = np.isin(data["scenes"], val_scenes)
    X, F, Y = (torch.from_numpy(data[k]) for k in ("images", "features", "labels"))
    tr, va = np.flatnonzero(~val), np.flatnonzero(val)
    if len(tr) == 0:
        raise InvalidInputError("no labelled crops to train on: render more scenes")
    net = build_network()
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps = cfg.epochs * math.ceil(len(tr) / cfg.batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=steps, pct_start=0.15)
    loss_fn = torch.nn.CrossEntropyLoss(label_smoothing=cfg.label_smoothing)
    history = {"epoch": [], "train_loss": [], "train_accuracy": [], "val_accuracy": []}
    for epoch in tqdm(range(cfg.epochs), desc="train", unit="epoch", disable=not progress):
        net.train()
        order = torch.from_numpy(tr)[torch.randperm(len(tr), generator=gen)]
        total, correct, n = 0.0, 0, 0
        for i in range(0, len(order), cfg.batch):
            idx = order[i : i + cfg.batch]
            x, f = _augment(X[idx], F[idx], gen)
            logits = net(x, f)
            loss = loss_fn(logits, Y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(idx)
            correct += int((logits.argmax(1) == Y[idx]).sum())
            n += len(idx)
        history["epoch"].append(epoch + 1)
        history["train_loss"].append(total / n)
        history["train_accuracy"].append(correct / n)
        history["val_accuracy"].append(_accuracy(net, X, F, Y, va) if len(va) else None)
    ckpt = {
        "state_dict": net.state_dict(),
        "classes": list(CLASSES),
        "features": list(FEATURES),
        "crop_size": CROP_SIZE,
    }
    history["val_confusion"] = _confusion(net, X, F, Y, va) if len(va) else None
    return ckpt, history


def _predict(net, X, F, idx) -> NDArray[np.int64]:
    import torch

    net.eval()
    out = []
    with torch.inference_mode():
        for i in range(0, len(idx), 512):
            j = torch.from_numpy(idx[i : i + 512])
            out.append(net(X[j], F[j]).argmax(1).numpy())
    return np.concatenate(out) if out else np.zeros(0, np.int64)


def _accuracy(net, X, F, Y, idx) -> float:
    return float((_predict(net, X, F, idx) == Y.numpy()[idx]).mean())


def _confusion(net, X, F, Y, idx) -> dict[str, dict[str, int]]:
    """Per true class: how often each class was predicted (non-zero entries only)."""
    pred, truth = _predict(net, X, F, idx), Y.numpy()[idx]
    out: dict[str, dict[str, int]] = {}
    for t, p in zip(truth, pred):
        row = out.setdefault(CLASSES[t], {})
        row[CLASSES[p]] = row.get(CLASSES[p], 0) + 1
    return out


def run_training(
    data_cfg: RecognizerDataConfig,
    train_cfg: RecognizerTrainConfig,
    out: Path,
    command: str = "",
    progress: bool = True,
) -> dict:
    """Render (or reuse) the data in ``out/data``, train, and write ``recognizer.pt`` and ``recognizer.json``."""
    import torch

    out.mkdir(parents=True, exist_ok=True)
    data = render_dataset(data_cfg, out / "data", progress)
    t_render = float(data.pop("render_wall_s"))  # over the shards, however many runs rendered them
    t1 = time.perf_counter()
    ckpt, history = train_recognizer(data, train_cfg, progress)
    t_train = time.perf_counter() - t1
    counts = np.bincount(data["labels"], minlength=len(CLASSES))
    meta = {
        "command": command,
        "data": asdict(data_cfg)
        | {
            "scene_seeds": [data_cfg.first_seed, data_cfg.first_seed + data_cfg.scenes - 1],
            "crops": len(data["labels"]),
            "crops_per_class": {c: int(k) for c, k in zip(CLASSES, counts)},
        },
        "training": asdict(train_cfg),
        "parameters": int(sum(v.numel() for v in ckpt["state_dict"].values() if v.dtype.is_floating_point)),
        "render_wall_s": None if np.isnan(t_render) else round(t_render, 1),
        "train_wall_s": round(t_train, 1),
        "final_train_accuracy": history["train_accuracy"][-1],
        "final_val_accuracy": history["val_accuracy"][-1],
    }
    ckpt["meta"] = {k: v for k, v in meta.items() if isinstance(v, (str, int, float))}
    torch.save(ckpt, out / "recognizer.pt")
    (out / "recognizer.json").write_text(json.dumps(meta, indent=2))
    (out / "history.json").write_text(json.dumps(history, indent=2))
    return meta
