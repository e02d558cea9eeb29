"""`hero bench perception`: the embedded perception chain on every grasping scene — does it find the queried
object, does it choose a grasp on it, how long does it take — before any motion.

Per trial: build the scene from its seed, render the head camera at the start pose, run detect → segment →
propose → select → retarget, and judge against the simulator's placement (judging only): the detected
object is the target, the chosen grasp centre lies on the target (within its footprint radius and height).
Also per scene: a query naming nothing in view must be refused. With ``probe``, a floating Dex-3
(``sim.hand_probe``) tries each chosen palm target: approach, close, lift 10 cm, hold 2 s. Timing is the per-query perception time
(detect + segment + cloud + propose + select; the model load is excluded and reported once), medians.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hero.errors import InvalidInputError, NoMatchError, PerceptionError

NONSENSE_QUERY = "a purple elephant"


@dataclass(frozen=True)
class PerceptionBenchConfig:
    scenes: tuple[str, ...] = ()  # empty: every scene
    seeds: int = 3
    seed: int = 0
    probe: bool = False  # also try each chosen palm target with a floating Dex-3 (sim.hand_probe)
    perception: str = "oracle"  # tasks.perceive.PERCEPTIONS

    def __post_init__(self) -> None:
        if not 1 <= self.seeds <= 100:
            raise InvalidInputError(f"seeds must lie in [1, 100], got {self.seeds}")


def run_perception_bench(cfg: PerceptionBenchConfig, out: Path, command: str = "") -> dict:
    from tqdm import tqdm

    from hero.estimation.camera import CameraExtrinsicBelief
    from hero.kinematics.fk import Kinematics
    from hero.robot.g1 import Hand
    from hero.sim.grasp_scenes import TABLE_SETUPS, make_setup, scene_names
    from hero.sim.objects import TABLE1_OBJECTS
    from hero.sim.plant import Plant, PlantConfig
    from hero.tasks.perceive import PerceptionChoice, capture_frame, make_pipeline

    scenes = cfg.scenes or scene_names()
    for s in scenes:
        if s not in scene_names():
            raise InvalidInputError(f"unknown scene {s!r}; valid scenes: {', '.join(scene_names())}")
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    kin = None
    load_s = None
    jobs = []  # the two tables of Table 1 get each of its ten objects; the other scenes fix their own
    for s in scenes:
        targets = TABLE1_OBJECTS if s in TABLE_SETUPS else (None,)
        jobs += [(s, t, cfg.seed + k) for t in targets for k in range(cfg.seeds)]
    for scene, target_name, seed in tqdm(jobs, desc="perception", unit="trial"):
        setup = make_setup(scene, seed=seed, target=target_name)
        plant = Plant(PlantConfig(scene=setup.scene_config()))
        kin = kin or Kinematics()
        q = plant.read().q
        palms = {h: kin.T_pelvis_palm(h, q)[:3, 3] for h in Hand}
        frame = capture_frame(plant, CameraExtrinsicBelief(kin))
        pipe = make_pipeline(PerceptionChoice(cfg.perception), plant)
        t = time.perf_counter()
        pipe.warm_up()
        load_s = load_s if load_s is not None else time.perf_counter() - t
        row = {"scene": scene, "seed": seed, "query": setup.query, "target": setup.target,
               "table_height_m": setup.table.height}
        try:  # detection on its own first, so a later stage's failure still records what was detected
            _, det, _ = pipe.perceive(frame, setup.query)
            row.update(detected=det.label, correct=det.label == setup.target)
        except (NoMatchError, PerceptionError):
            row.update(detected=None, correct=False)
        try:
            res = pipe.run(frame, setup.query, palms)
        except (NoMatchError, PerceptionError) as exc:
            row.update(outcome=type(exc).__name__, message=str(exc))
        else:
            target = setup.placement(setup.target)
            T = plant.privileged.pelvis_pose()
            p = T[:3, :3] @ res.selection.grasp.position + T[:3, 3]
            on = (np.hypot(p[0] - target.x, p[1] - target.y) <= target.spec.footprint_radius
                  and target.z <= p[2] <= target.z + target.spec.height)
            row.update(
                outcome="ok", grasp_on_target=bool(on and res.detection.label == setup.target), hand=res.dex3.hand.value,
                width_m=round(res.selection.grasp.width, 4),
                approach_elevation_deg=round(float(np.degrees(np.arcsin(min(1.0, abs(res.selection.grasp.approach @ frame.up_base))))), 1),
                yaw_clipped=res.dex3.yaw_clipped, grasps=len(res.grasps), perception_s=res.perception_time,
                timings={k: round(v, 4) for k, v in res.timings.items()},
            )
            if cfg.probe:
                from hero.sim.hand_probe import probe_grasp

                pr = probe_grasp(res.dex3.hand, target, setup.table.height, T @ res.dex3.T_base_palm,
                                 T @ res.dex3.T_base_pregrasp, res.dex3.closure)
                row.update(probe_lifted=pr.lifted, probe_rise_m=round(pr.rise, 4))
        try:
            pipe.run(frame, NONSENSE_QUERY, palms)
            row["nonsense_refused"] = False
        except NoMatchError:
            row["nonsense_refused"] = True
        rows.append(row)
        plant.close()
    summary = _summarise(rows, load_s or 0.0, cfg, command)
    (out / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (out / "results.json").write_text(json.dumps(summary, indent=2))
    (out / "report.md").write_text(_report(summary))
    return summary


def _summarise(rows: list[dict], load_s: float, cfg: PerceptionBenchConfig, command: str) -> dict:
    ok = [r for r in rows if r["outcome"] == "ok"]
    times = np.array([r["perception_s"] for r in ok]) if ok else np.zeros(0)
    per_scene = {}
    for r in rows:
        key = r["scene"] if r["scene"] not in ("standard", "short") else f"{r['scene']} {r['table_height_m']:.2f} m: {r['target']}"
        s = per_scene.setdefault(key, {"trials": 0, "detected": 0, "grasp_on_target": 0, "refused_nonsense": 0,
                                               "failures": {}})
        s["trials"] += 1
        s["detected"] += int(r.get("correct", False))
        s["grasp_on_target"] += int(r.get("grasp_on_target", False))
        s["refused_nonsense"] += int(r["nonsense_refused"])
        s["probe_lifted"] = s.get("probe_lifted", 0) + int(r.get("probe_lifted", False))
        if r["outcome"] != "ok":
            s["failures"][r["outcome"]] = s["failures"].get(r["outcome"], 0) + 1
    stages = {}
    for k in ("detect", "segment", "cloud", "propose", "select", "retarget"):
        v = [r["timings"][k] for r in ok]
        stages[k] = round(float(np.median(v)) * 1000, 1) if v else None
    return {
        "command": command, "seeds": cfg.seeds, "trials": len(rows),
        "detected": sum(int(r.get("correct", False)) for r in rows),
        "grasp_on_target": sum(int(r.get("grasp_on_target", False)) for r in rows),
        "nonsense_refused": sum(int(r["nonsense_refused"]) for r in rows),
        "probe_lifted": sum(int(r.get("probe_lifted", False)) for r in rows) if cfg.probe else None,
        "perception_median_s": round(float(np.median(times)), 4) if len(times) else None,
        "perception_p90_s": round(float(np.percentile(times, 90)), 4) if len(times) else None,
        "target_median_s": 0.5, "stage_median_ms": stages,
        "approach_elevation_median_deg": round(float(np.median([r["approach_elevation_deg"] for r in ok])), 1) if ok else None,
        "yaw_clipped": sum(int(r.get("yaw_clipped", False)) for r in ok), "model_load_s": round(load_s, 2), "per_scene": per_scene,
    }


def _report(s: dict) -> str:
    lines = [
        "# Embedded perception on the grasping scenes",
        "",
        f"Command: `{s['command']}` — {s['trials']} trials ({s['seeds']} seeds per scene).",
        "",
        f"- queried object detected: {s['detected']}/{s['trials']}",
        f"- grasp chosen on the queried object: {s['grasp_on_target']}/{s['trials']}",
        f"- \"{NONSENSE_QUERY}\" refused: {s['nonsense_refused']}/{s['trials']}",
        *([f"- floating Dex-3 at the chosen palm target (sim.hand_probe) lifted the object ≥ 5 cm and held it 2 s: "
           f"{s['probe_lifted']}/{s['trials']}"] if s["probe_lifted"] is not None else []),
        f"- perception per query (detect + segment + cloud + propose + select): median {s['perception_median_s']} s, "
        f"p90 {s['perception_p90_s']} s (target ≤ {s['target_median_s']} s median; "
        f"{'met' if s['perception_median_s'] is not None and s['perception_median_s'] <= s['target_median_s'] else '**missed**'})",
        "- stage medians (ms): " + ", ".join(f"{k} {v}" for k, v in s["stage_median_ms"].items()),
        f"- chosen approach, angle to the table plane: median {s['approach_elevation_median_deg']}°; "
        f"palm yaw clipped at 70° in {s['yaw_clipped']} trials",
        f"- model load, once per process: {s['model_load_s']} s",
        "",
        "| scene | trials | detected | grasp on target | nonsense refused | failures |"
        + (" hand probe lifted |" if s["probe_lifted"] is not None else ""),
        "|---|---|---|---|---|---|" + ("---|" if s["probe_lifted"] is not None else ""),
    ]
    for name, r in s["per_scene"].items():
        fails = ", ".join(f"{k} {v}" for k, v in r["failures"].items()) or "–"
        probe = f" {r['probe_lifted']} |" if s["probe_lifted"] is not None else ""
        lines.append(f"| {name} | {r['trials']} | {r['detected']} | {r['grasp_on_target']} | {r['refused_nonsense']} | {fails} |{probe}")
    return "\n".join(lines) + "\n"
