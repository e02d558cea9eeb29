"""`hero bench robustness`: trackers under a push, a control delay and the ends of the randomised palm-mass range,
with the palm's high-frequency jitter while it holds (paper appendix "Sim2Real Domain Randomization": without
end-effector mass randomisation the policy's hands oscillate).

Every (case, controller, target) episode is one job on a process pool; finished episodes are appended to
``episodes.jsonl`` at once, so a rerun with the same output folder resumes.
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hero.bench.report import read_episode_records, write_json
from hero.errors import HeroError, InvalidInputError
from hero.sim.plant import PushConfig

PUSH = PushConfig(force=(50.0, 0.0, 0.0), start=1.0, duration=0.2)  # 50 N · 0.2 s forward, during the reach
# the palm (wrist_yaw link, 0.457 kg nominal) at the ends of the randomised range m·U(0.5, 3) + U(0, 1.5) kg
# (sim.randomization.RandomizationConfig)
PALM_NOMINAL_KG = 0.457
PALM_LIGHT_KG = 0.5 * PALM_NOMINAL_KG
PALM_HEAVY_KG = 3.0 * PALM_NOMINAL_KG + 1.5
CASES = ("nominal", "push", "delay", "palm_light", "palm_heavy")
JITTER_CUTOFF_HZ = 5.0


@dataclass(frozen=True)
class RobustnessConfig:
    controllers: tuple[str, ...] = ("policy", "wbc")
    cases: tuple[str, ...] = CASES
    per_height: int = 4  # benchmark targets per table height (half per hand)
    odometry: str = "leg_fk"
    workers: int = 2

    def __post_init__(self) -> None:
        from hero.control.registry import TRACKERS

        bad = [c for c in self.controllers if c not in TRACKERS]
        if bad or not self.controllers:
            raise InvalidInputError(f"controllers must be among {TRACKERS}, got {self.controllers}")
        bad = [c for c in self.cases if c not in CASES]
        if bad or not self.cases:
            raise InvalidInputError(f"cases must be among {CASES}, got {self.cases}")
        if self.per_height < 2 or self.per_height % 2:
            raise InvalidInputError(f"targets per height must be an even number ≥ 2, got {self.per_height}")
        if self.odometry not in ("ground_truth", "leg_fk"):
            raise InvalidInputError(f"odometry must be ground_truth or leg_fk, got {self.odometry!r}")
        if not 1 <= self.workers <= 64:
            raise InvalidInputError(f"workers must lie in [1, 64], got {self.workers}")


def palm_mass(mass: float):
    """A scene hook that sets both palms' mass (kg), inertia scaled with it."""
    from hero.sim.randomization import Randomization, palm_bodies

    return Randomization(
        com_offsets=(),
        palm_mass=tuple((b, float(mass)) for b in palm_bodies()),
        friction=1.0,
        control_delay_steps=0,
        push=None,
    )


def hold_jitter(time: np.ndarray, palm: np.ndarray, start: float, seconds: float = 3.0) -> dict[str, float]:
    """Over [start, start + seconds): RMS of the palm position's second difference (mm) and the RMS amplitude of
    its spectrum above JITTER_CUTOFF_HZ (mm), from the 50 Hz true palm positions."""
    m = (time >= start) & (time < start + seconds)
    p = palm[m]
    if len(p) < 16:
        return {"d2_rms_mm": float("nan"), "above_5hz_rms_mm": float("nan")}
    d2 = p[2:] - 2 * p[1:-1] + p[:-2]
    x = p - p.mean(axis=0)
    x = x - np.outer(np.linspace(-0.5, 0.5, len(x)), x[-1] - x[0])  # remove the window's drift
    spec = np.fft.rfft(x, axis=0)
    f = np.fft.rfftfreq(len(x), d=float(np.median(np.diff(time))))
    band = f > JITTER_CUTOFF_HZ
    # Parseval: the band's share of the signal's mean square (one-sided spectrum, doubled but for DC/Nyquist)
    power = 2 * np.sum(np.abs(spec[band]) ** 2, axis=0) / len(x) ** 2
    return {
        "d2_rms_mm": 1e3 * float(np.sqrt(np.mean(np.sum(d2**2, axis=1)))),
        "above_5hz_rms_mm": 1e3 * float(np.sqrt(np.sum(power))),
    }


def _job(case: str, controller: str, target, odometry: str) -> dict[str, Any]:
    from hero.bench.reach import judge
    from hero.tasks.reach import ReachConfig, ReachEpisode

    extra: dict[str, Any] = {}
    if case == "push":
        extra["push"] = PUSH
    elif case == "delay":
        extra["control_delay_steps"] = 2
    elif case == "palm_light":
        extra["scene_builders"] = (palm_mass(PALM_LIGHT_KG),)
    elif case == "palm_heavy":
        extra["scene_builders"] = (palm_mass(PALM_HEAVY_KG),)
    cfg = ReachConfig(
        hand=target.hand,
        position=tuple(target.position),
        rpy=(target.roll, target.pitch, target.yaw),
        table_height=target.table_height,
        table_edge_x=target.table_edge_x,
        controller=controller,
        pad_horizon=True,
        seed=target.index,
        odometry=odometry,
        **extra,
    )
    rec: dict[str, Any] = {
        "key": f"{case}/{controller}/{target.name}",
        "case": case,
        "controller": controller,
        "target": target.name,
    }
    try:
        log = ReachEpisode(cfg).run()
    except HeroError as exc:
        rec["error"] = f"{type(exc).__name__}: {exc}"
        return rec
    m = judge(log)
    rec.update(
        translation_cm=100 * m.final_translation,
        rotation_deg=float(np.rad2deg(m.final_rotation)),
        fell=bool(np.any(log.fell)),
        **hold_jitter(log.time, log.palm_world, log.reach_end_time),
    )
    return rec


def run_robustness(cfg: RobustnessConfig, out: Path, command: str = "", progress: bool = True) -> str:
    from tqdm import tqdm

    from hero.bench.reach import ReachBenchConfig, reach_targets

    out.mkdir(parents=True, exist_ok=True)
    targets, _ = reach_targets(ReachBenchConfig(per_height=cfg.per_height, controllers=("wbc",), ablations=("full",)))
    jobs = [(c, k, t) for c in cfg.cases for k in cfg.controllers for t in targets]
    path = out / "episodes.jsonl"
    done = read_episode_records(path)
    todo = [j for j in jobs if f"{j[0]}/{j[1]}/{j[2].name}" not in done]
    bar = tqdm(
        total=len(jobs),
        initial=len(jobs) - len(todo),
        desc="bench robustness",
        unit="episode",
        file=sys.stderr,
        disable=not progress,
    )
    with path.open("a") as f, ProcessPoolExecutor(cfg.workers) as pool:
        futures = [pool.submit(_job, c, k, t, cfg.odometry) for c, k, t in todo]
        for fut in as_completed(futures):
            rec = fut.result()
            done[rec["key"]] = rec
            f.write(json.dumps(rec) + "\n")
            f.flush()
            bar.update()
    bar.close()
    rows = []
    lines = [
        "# Robustness benchmark",
        "",
        f"Command: `{command}`",
        "",
        f"{len(targets)} reach-benchmark targets per case; odometry `{cfg.odometry}`; final-second errors of the "
        f"true palm pose (fallen episodes excluded, counted in falls). Push: {PUSH.force[0]:.0f} N forward on the "
        f"pelvis for {PUSH.duration} s at t = {PUSH.start} s (during the reach). Delay: 2 control steps. Palm mass: "
        f"{PALM_LIGHT_KG:.2f} / {PALM_HEAVY_KG:.2f} kg per palm (nominal {PALM_NOMINAL_KG} kg), the ends of the "
        "training randomisation. Jitter over the 3 s hold after the reference ends: RMS of the palm position's "
        f"second difference at 50 Hz, and the RMS amplitude of its spectrum above {JITTER_CUTOFF_HZ:g} Hz.",
        "",
        "| case | controller | trans. (cm) | orient. (deg) | falls | jitter: 2nd diff. RMS (mm) | > 5 Hz RMS (mm) | n |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in cfg.cases:
        for k in cfg.controllers:
            recs = [done[f"{c}/{k}/{t.name}"] for t in targets]
            ok = [r for r in recs if "error" not in r and not r["fell"]]

            def mean(key: str, rs=ok) -> float:
                vals = [r[key] for r in rs if np.isfinite(r.get(key, np.nan))]
                return float(np.mean(vals)) if vals else float("nan")

            row = {
                "case": c,
                "controller": k,
                "translation_cm": mean("translation_cm"),
                "rotation_deg": mean("rotation_deg"),
                "falls": sum(1 for r in recs if r.get("fell")),
                "refused": sum(1 for r in recs if "error" in r),
                "d2_rms_mm": mean("d2_rms_mm"),
                "above_5hz_rms_mm": mean("above_5hz_rms_mm"),
                "n": len(recs),
            }
            rows.append(row)
            lines.append(
                f"| {c} | {k} | {row['translation_cm']:.2f} | {row['rotation_deg']:.2f} | {row['falls']} | "
                f"{row['d2_rms_mm']:.3f} | {row['above_5hz_rms_mm']:.3f} | {row['n']} |"
            )
    report = "\n".join(lines) + "\n"
    (out / "report.md").write_text(report)
    write_json(out / "results.json", {"command": command, "config": cfg, "rows": rows})
    return report
