"""`hero bench fk`: the paper's Table 6 on the digital twin — end-effector pose and base-odometry errors of
analytical FK, kinematic calibration, learned FK without residual and learned residual FK, on the
validation part of a MOCAP collection, with the paper's numbers beside ours and the inference time of η, ξ.

Ground truth is MOCAP (palm in pelvis; pelvis motion between two instants of one trajectory), as in the
paper. The EE rows pool both palms over every validation step; the odometry rows use temporal pairs of the
validation part (gap ≤ ``ModelConfig.max_pair_gap_s``) and one leg, the paper's O_FK(y_t, y_0).
"""

from __future__ import annotations

import json
import statistics
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from hero.bench.paper_numbers import FK_INFERENCE_BUDGET_MS, FK_MIN_IMPROVEMENT, PAPER_TABLE6_FK
from hero.errors import InvalidInputError
from hero.geometry import rotation_angle

METHODS = ("analytical", "calibrated", "learned_direct", "learned_residual")
# ours, not in the paper: ξ that also sees the other leg's encoders, the IMU's gravity direction, or both
EXTRA = ("learned_residual_legs", "learned_residual_imu", "learned_residual_legs_imu")
LABELS = {
    "analytical": "Analytical FK",
    "calibrated": "Kinematic calibration",
    "learned_direct": "Learned FK, no residual",
    "learned_residual": "Learned FK (residual η / ξ)",
    "learned_residual_legs": "ξ with both legs (ours, not in the paper)",
    "learned_residual_imu": "ξ + IMU gravity (ours, not in the paper)",
    "learned_residual_legs_imu": "ξ with both legs + IMU gravity (ours, not in the paper)",
}


@dataclass(frozen=True)
class FkBenchConfig:
    leg: str = "left"
    val_pairs: int = 20_000
    calib_samples: int = 4_000
    calib_iterations: int = 40
    timing_calls: int = 2_000
    val_stride: int = 1
    seed: int = 0

    def __post_init__(self) -> None:
        if self.leg not in ("left", "right"):
            raise InvalidInputError(f"leg must be 'left' or 'right', got {self.leg!r}")
        for name in ("val_pairs", "calib_samples", "calib_iterations", "timing_calls", "val_stride"):
            if getattr(self, name) < 1:
                raise InvalidInputError(f"{name} must be ≥ 1")

    @classmethod
    def quick(cls) -> FkBenchConfig:
        return cls(val_pairs=1_000, calib_samples=300, calib_iterations=8, timing_calls=200, val_stride=4)


def pose_errors(T_est: np.ndarray, T_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample translation (m) and geodesic rotation (rad) errors of (N, 4, 4) poses."""
    te = np.linalg.norm(T_est[:, :3, 3] - T_true[:, :3, 3], axis=1)
    re = np.asarray(rotation_angle(np.swapaxes(T_true[:, :3, :3], -1, -2) @ T_est[:, :3, :3]))
    return te, re


def tilt_errors(T_est: np.ndarray, T_true: np.ndarray, T_world_frame: np.ndarray) -> np.ndarray:
    """Per-sample tilt part (rad) of the rotation error of relative poses (N, 4, 4): how far the error tips
    the world's vertical, seen in the true end frame (``T_world_frame``, (N, 4, 4)); the rest is yaw."""
    E = np.swapaxes(T_est[:, :3, :3], -1, -2) @ T_true[:, :3, :3]
    up = T_world_frame[:, 2, :3]  # the world's z axis in the frame: the third row of R_world_frame
    cos = np.einsum("nij,nj,ni->n", E, up, up)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def _load(models: Path, stem: str):
    from hero.estimation.learned import load_model

    p = models / f"{stem}.pt"
    return load_model(p) if p.is_file() else None


def _median_ms(fn, calls: int) -> float:
    times = []
    for i in range(calls):
        t = time.perf_counter()
        fn(i)
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def run_fk_bench(data: Path, models: Path, out: Path, cfg: FkBenchConfig | None = None, command: str = "") -> dict:
    from hero.estimation.calibration import calibrate_arm, calibrate_leg, save_calibration
    from hero.estimation.learned import (
        FkData,
        LearnedEndEffector,
        LearnedLegOdometry,
        ModelConfig,
        OdometryData,
        checkpoint_name,
    )
    from hero.kinematics.fk import Kinematics
    from hero.robot.g1 import Hand
    from hero.robot.interface import Proprioception
    from hero.tasks.collect import load_dataset

    cfg = cfg or FkBenchConfig()
    ds = load_dataset(data)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(cfg.seed)
    errs = {"ee": {m: [] for m in METHODS + EXTRA}}  # the odometry parts are added below
    missing: list[str] = []
    loaded: dict[str, object] = {}

    # ---------------------------------------------------------------- end-effector pose, both palms
    for hand in Hand:
        d = FkData(ds, ModelConfig(kind="fk", side=hand.value))
        val = d.val[:: cfg.val_stride]
        T_true = d.T_true[val]
        errs["ee"]["analytical"].append(pose_errors(d.T_fk[val], T_true))
        fit = rng.choice(d.train, size=min(cfg.calib_samples, len(d.train)), replace=False)
        cal = calibrate_arm(d.state[fit], d.T_true[fit], hand, cfg.calib_iterations)
        save_calibration(cal, out / f"calibration_arm_{hand.value}.json")
        errs["ee"]["calibrated"].append(pose_errors(cal.chain.forward(d.state[val], cal.params), T_true))
        for method, residual in (("learned_direct", False), ("learned_residual", True)):
            stem = checkpoint_name("fk", hand.value, residual)
            model = _load(models, stem)
            if model is None:
                missing.append(stem)
                continue
            loaded[stem] = model
            errs["ee"][method].append(
                pose_errors(model.predict(d.state[val], d.T_fk[val] if residual else None), T_true)
            )

    # ---------------------------------------------------------------- base odometry, temporal pairs, one leg
    # Table 6's pairs are uniform over the validation hour; "start" pairs begin where a trajectory starts,
    # the robot standing, which is how the HERO loop anchors its odometry at a goal (ours, not in the paper).
    from hero.estimation.learned import odometry_fk
    from hero.geometry import inverse

    leg = Hand(cfg.leg)
    od = OdometryData(ds, ModelConfig(kind="odometry", side=leg.value))
    mf, kf = od.pairs(od.train, cfg.calib_samples, np.random.default_rng(cfg.seed + 2))
    O_fit = inverse(od.T_room_pelvis[mf]) @ od.T_room_pelvis[kf]
    cal_leg = calibrate_leg(od.state[kf], od.state[mf], O_fit, leg, cfg.calib_iterations)
    save_calibration(cal_leg, out / f"calibration_leg_{leg.value}.json")
    chain, p = cal_leg.chain, cal_leg.params
    xi_models = {}
    for method, residual, imu, legs in (
        ("learned_direct", False, False, False),
        ("learned_residual", True, False, False),
        ("learned_residual_legs", True, False, True),
        ("learned_residual_imu", True, True, False),
        ("learned_residual_legs_imu", True, True, True),
    ):
        stem = checkpoint_name("odometry", leg.value, residual, imu, legs)
        model = _load(models, stem)
        if model is None:
            if method in METHODS:
                missing.append(stem)
            continue
        loaded[stem] = xi_models[method] = model
    # Ours: the standing-start pairs also against the simulator's true pelvis motion (no MOCAP noise), with the
    # tilt part of the rotation error; a collection without the truth (a real robot's) has no such row.
    T_sim = ds.arrays.get("true_T_world_pelvis")
    parts = [("odom", 0.0, False), ("odom_start", 1.0, False)]
    if T_sim is not None:
        parts.append(("odom_start_truth", 1.0, True))
    tilt: dict[str, float] = {}
    for part, start_fraction, truth in parts:
        errs[part] = {mm: [] for mm in METHODS + EXTRA}
        m, k = od.pairs(od.val, cfg.val_pairs, np.random.default_rng(cfg.seed + 1), start_fraction)
        O_fk = odometry_fk(od.T_pelvis_sole[m], od.T_pelvis_sole[k])
        T_ref = T_sim if truth else od.T_room_pelvis
        O_true = inverse(T_ref[m]) @ T_ref[k]
        estimates = {
            "analytical": O_fk,
            "calibrated": chain.forward(od.state[m], p) @ inverse(chain.forward(od.state[k], p)),
        }
        for method, model in xi_models.items():
            x = od.features(m, k, model.config)
            estimates[method] = model.predict(x, O_fk if model.config.residual else None)
        for method, O_est in estimates.items():
            errs[part][method].append(pose_errors(O_est, O_true))
            if truth:
                tilt[method] = float(np.rad2deg(tilt_errors(O_est, O_true, T_sim[k]).mean()))

    # ---------------------------------------------------------------- summary
    rows: dict[str, dict] = {}
    for method in METHODS + EXTRA:
        row = {}
        for part in ("ee", "odom", "odom_start", "odom_start_truth"):
            e = errs.get(part, {}).get(method)
            if not e:
                row[f"{part}_cm"] = row[f"{part}_deg"] = None
                continue
            te = np.concatenate([a for a, _ in e])
            re = np.concatenate([b for _, b in e])
            row[f"{part}_cm"] = 100 * float(te.mean())
            row[f"{part}_deg"] = float(np.rad2deg(re.mean()))
            row[f"{part}_n"] = int(len(te))
        row["odom_start_truth_tilt_deg"] = tilt.get(method)
        rows[method] = row

    # ---------------------------------------------------------------- inference time of η and ξ (median per call)
    timing: dict[str, float | None] = {}
    kin = Kinematics()
    a = ds.arrays
    vi = ds.split("val")
    obs = [
        Proprioception(time=0.0, q=a["q"][i], dq=a["dq"][i], q_hands={}, quat_imu=a["quat_imu"][i], gyro=a["gyro"][i])
        for i in vi[np.linspace(0, len(vi) - 1, 100).astype(int)]
    ]
    timing["analytical_fk_ms"] = _median_ms(
        lambda i: kin.T_pelvis_palm(Hand.RIGHT, obs[i % 100].q + 0.0), cfg.timing_calls
    )
    eta = loaded.get(checkpoint_name("fk", "right", True))
    if eta is not None:
        est = LearnedEndEffector(kin, {Hand.RIGHT: eta})
        timing["eta_ms"] = _median_ms(lambda i: est.T_pelvis_palm(Hand.RIGHT, obs[i % 100]), cfg.timing_calls)
    # ξ as the paper defines it, and our widest variant (both legs + IMU gravity, 39 inputs)
    for key, stem in (
        ("xi_ms", checkpoint_name("odometry", leg.value, True)),
        ("xi_legs_imu_ms", checkpoint_name("odometry", leg.value, True, imu=True, both_legs=True)),
    ):
        xi = loaded.get(stem)
        if xi is not None:
            odo = LearnedLegOdometry(kin, xi)
            odo.reset(obs[0])
            timing[key] = _median_ms(lambda i: odo.T_heading_pelvis(obs[i % 100]), cfg.timing_calls)

    checks = _targets(rows, timing)
    results = {
        "command": command,
        "data": str(data),
        "models": str(models),
        "config": asdict(cfg),
        "collection": {
            "steps": len(ds),
            "train_steps": int(ds.train.sum()),
            "val_steps": int((~ds.train).sum()),
            "robot": ds.metadata["config"]["robot"],
            "collect_command": ds.metadata.get("command"),
        },
        "rows": rows,
        "paper": {k: dict(v) for k, v in PAPER_TABLE6_FK.items()},
        "timing_ms": timing,
        "targets": checks,
        "missing_checkpoints": missing,
    }
    (out / "results.json").write_text(json.dumps(results, indent=2))
    (out / "report.md").write_text(render_report(results))
    _plot(errs, out)
    return results


def _targets(rows: dict, timing: dict) -> list[dict]:
    """The targets: the paper's learned-FK row, ≥ 40 % better than analytical, ≤ 0.2 ms a call."""
    paper = PAPER_TABLE6_FK["learned_residual"]
    out = []
    for key in ("ee_cm", "ee_deg", "odom_cm", "odom_deg"):
        ours, ana = rows["learned_residual"].get(key), rows["analytical"].get(key)
        out.append(
            {"target": f"learned {key} ≤ {paper[key]}", "value": ours, "met": ours is not None and ours <= paper[key]}
        )
        gain = None if ours is None or not ana else 1 - ours / ana
        out.append(
            {
                "target": f"learned {key} ≥ {FK_MIN_IMPROVEMENT:.0%} below analytical",
                "value": gain,
                "met": gain is not None and gain >= FK_MIN_IMPROVEMENT,
            }
        )
    for method, label in (
        ("learned_residual_legs", "ξ both legs"),
        ("learned_residual_imu", "ξ + IMU"),
        ("learned_residual_legs_imu", "ξ both legs + IMU"),
    ):
        variant = rows.get(method, {})
        for key in ("odom_cm", "odom_deg"):
            if variant.get(key) is not None:
                v, ana = variant[key], rows["analytical"][key]
                out.append(
                    {"target": f"{label} {key} ≤ {paper[key]} (our variant)", "value": v, "met": v <= paper[key]}
                )
                out.append(
                    {
                        "target": f"{label} {key} ≥ {FK_MIN_IMPROVEMENT:.0%} below analytical (our variant)",
                        "value": 1 - v / ana,
                        "met": 1 - v / ana >= FK_MIN_IMPROVEMENT,
                    }
                )
    for key in ("eta_ms", "xi_ms", "xi_legs_imu_ms"):
        v = timing.get(key)
        if v is None and key == "xi_legs_imu_ms":  # our variant: checked only when its checkpoint is there
            continue
        out.append(
            {
                "target": f"{key[:-3]} inference ≤ {FK_INFERENCE_BUDGET_MS} ms per call (median)",
                "value": v,
                "met": v is not None and v <= FK_INFERENCE_BUDGET_MS,
            }
        )
    return out


def _fmt(v: float | None, digits: int = 2) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def render_report(r: dict) -> str:
    c = r["collection"]
    lines = [
        "# FK and odometry accuracy on the digital twin (paper Table 6)",
        "",
        f"Command: `{r['command']}`  ",
        f"Data: `{r['data']}` (robot `{c['robot']}`, collected with "
        f"`{c['collect_command']}`): {c['train_steps'] / 50 / 60:.1f} min train, {c['val_steps'] / 50 / 60:.1f} min "
        "validation at 50 Hz; models from `" + r["models"] + "`.",
        "",
        "Errors are means against MOCAP on the validation part: EE = both palms in the pelvis frame at every "
        f"validation step (stride {r['config']['val_stride']}); odometry = pelvis motion over "
        f"{r['config']['val_pairs']} temporal pairs (≤ 20 s apart) from the {r['config']['leg']} leg.",
        "",
        "The last column is ours, not in the paper: the odometry error over pairs that begin where a trajectory "
        "starts, the robot standing, which is how the HERO loop anchors its odometry when a goal starts.",
        "",
        "| method | EE trans. (cm) | EE rot. (deg) | odom. trans. (cm) | odom. rot. (deg) | paper EE (cm / deg) | "
        "paper odom. (cm / deg) | odom. from standing (cm / deg) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for m in METHODS + EXTRA:
        row, p = r["rows"][m], r["paper"].get(m)
        if m in EXTRA and row.get("odom_cm") is None:
            continue
        paper = f"{p['ee_cm']:.2f} / {p['ee_deg']:.2f} | {p['odom_cm']:.2f} / {p['odom_deg']:.2f}" if p else "– | –"
        lines.append(
            f"| {LABELS[m]} | {_fmt(row.get('ee_cm'))} | {_fmt(row.get('ee_deg'))} | {_fmt(row.get('odom_cm'))} | "
            f"{_fmt(row.get('odom_deg'))} | {paper} | {_fmt(row.get('odom_start_cm'))} / "
            f"{_fmt(row.get('odom_start_deg'))} |"
        )
    truth_rows = [m for m in METHODS + EXTRA if r["rows"][m].get("odom_start_truth_cm") is not None]
    if truth_rows:
        lines += [
            "",
            "Ours, not in the paper: the odometry from a standing start against the simulator's true pelvis "
            "motion (the twin's truth, free of MOCAP noise), and the part of the rotation error that tips the "
            "vertical (tilt); the rest is yaw.",
            "",
            "| method | trans. (cm) | rot. (deg) | of which tilt (deg) |",
            "|---|---|---|---|",
        ]
        for m in truth_rows:
            row = r["rows"][m]
            lines.append(
                f"| {LABELS[m]} | {_fmt(row['odom_start_truth_cm'])} | {_fmt(row['odom_start_truth_deg'])} | "
                f"{_fmt(row.get('odom_start_truth_tilt_deg'))} |"
            )
    t = r["timing_ms"]
    lines += [
        "",
        "Inference, median per call on this machine (one process, wall clock, FK included): "
        f"analytical FK {_fmt(t.get('analytical_fk_ms'), 3)} ms, η {_fmt(t.get('eta_ms'), 3)} ms, "
        f"ξ {_fmt(t.get('xi_ms'), 3)} ms, ξ with both legs + IMU (ours) {_fmt(t.get('xi_legs_imu_ms'), 3)} ms.",
        "",
        "| target | ours | met |",
        "|---|---|---|",
    ]
    for chk in r["targets"]:
        v = chk["value"]
        shown = "–" if v is None else (f"{100 * v:.0f} %" if "below analytical" in chk["target"] else f"{v:.3f}")
        lines.append(f"| {chk['target']} | {shown} | {'yes' if chk['met'] else '**no**'} |")
    if r["missing_checkpoints"]:
        lines += [
            "",
            "Missing checkpoints (rows left empty): "
            + ", ".join(r["missing_checkpoints"])
            + " — train them with `hero train fk|odometry [--no-residual]`.",
        ]
    lines += ["", "![error CDFs](errors_cdf.png)", ""]
    return "\n".join(lines)


def _plot(errs: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(16, 3.6))
    titles = [
        ("ee", 0, "EE translation (cm)", 100),
        ("ee", 1, "EE rotation (deg)", 57.2958),
        ("odom", 0, "odometry translation (cm)", 100),
        ("odom", 1, "odometry rotation (deg)", 57.2958),
    ]
    for ax, (part, j, title, scale) in zip(axes, titles):
        for m in METHODS + EXTRA:
            if not errs[part][m]:
                continue
            v = np.sort(np.concatenate([e[j] for e in errs[part][m]])) * scale
            ax.plot(v, np.linspace(0, 1, len(v)), label=LABELS[m])
        ax.set(xlabel=title, ylabel="fraction", title=title)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "errors_cdf.png", dpi=110)
    plt.close(fig)
