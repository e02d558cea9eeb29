"""`hero bench perception`: the perception chain on every grasping scene and the language suite, before any motion.

Per view (a scene built from its seed, the head camera rendered at the start pose) every query of that view runs
through the chain as the robot would run it (the believed camera extrinsic, the floor from the standing pose): the
scene's own query, and on the language suite's tables its paraphrase, attribute and use queries (those the matcher
was designed on, and the held-out ones). Judged against the simulator (judging only): the queried object is chosen
when the chosen mask lies on the target (most of its pixels are the target's in the rendered segmentation); the
mask's IoU with the target's visible pixels; the chosen grasp centre on the target (within its footprint radius and
height). Per view: the table fitted from depth against the scene's table in the heading frame (height, and the near
edge where the camera sees it), and every absent query — things outside the catalogue, and on the language tables a
catalogue object left off them — must be refused. Timing is the per-query perception time (table + detect + segment
+ cloud + propose + select; the model load excluded and reported once), medians. With ``probe``, a floating Dex-3
(``sim.hand_probe``) tries the chosen palm target of each view's first query. Views are appended to ``trials.jsonl`` as they
finish; a rerun with the same folder and chain resumes.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from hero.errors import InvalidInputError, NoMatchError, PerceptionError

NONSENSE_QUERY = "a purple elephant"


@dataclass(frozen=True)
class PerceptionTargets:
    """What the perception benchmark asks of the default chain (ours)."""

    chosen: float = 0.97  # share of queries whose chosen object is the queried one
    mask_iou: float = 0.8  # median IoU of the chosen mask with the target's pixels
    table_height_m: float = 0.01  # largest table-height error
    table_edge_m: float = 0.02  # largest near-edge error where the edge is in view
    time_s: float = 0.5  # median perception time per query (bench.paper_numbers.PERCEPTION_BUDGET_S)
    refused: float = 1.0  # share of absent queries refused


@dataclass(frozen=True)
class PerceptionBenchConfig:
    scenes: tuple[str, ...] = ()  # empty: every grasping scene and every language scene
    seeds: int = 3
    seed: int = 0
    probe: bool = False  # also try each chosen palm target with a floating Dex-3 (sim.hand_probe)
    perception: str = "embedded"  # tasks.perceive.PERCEPTIONS
    targets: PerceptionTargets = PerceptionTargets()

    def __post_init__(self) -> None:
        from hero.tasks.perceive import PERCEPTIONS

        if not 1 <= self.seeds <= 100:
            raise InvalidInputError(f"seeds must lie in [1, 100], got {self.seeds}")
        if not 0 <= self.seed <= 100_000:
            raise InvalidInputError(f"seed must lie in [0, 100000], got {self.seed}")
        if self.perception not in PERCEPTIONS or self.perception in ("grounding-dino", "owlv2"):
            raise InvalidInputError(f"the perception bench runs 'embedded' or 'oracle', got {self.perception!r}")


def all_scenes() -> tuple[str, ...]:
    from hero.sim.grasp_scenes import scene_names
    from hero.sim.language_suite import language_scene_names

    return scene_names() + language_scene_names()


def views(cfg: PerceptionBenchConfig) -> list[tuple[str, str | None, int]]:
    """(scene, Table-1 object or None, seed) of every view."""
    from hero.sim.grasp_scenes import TABLE_SETUPS
    from hero.sim.objects import TABLE1_OBJECTS

    scenes = cfg.scenes or all_scenes()
    for s in scenes:
        if s not in all_scenes():
            raise InvalidInputError(f"unknown scene {s!r}; valid scenes: {', '.join(all_scenes())}")
    out = []
    for s in scenes:
        targets = TABLE1_OBJECTS if s in TABLE_SETUPS else (None,)
        out += [(s, t, cfg.seed + k) for t in targets for k in range(cfg.seeds)]
    return out


def _key(scene: str, target: str | None, seed: int) -> str:
    return f"{scene}/{target or '-'}/{seed}"


def run_perception_bench(cfg: PerceptionBenchConfig, out: Path, command: str = "", progress: bool = True) -> dict:
    from tqdm import tqdm

    jobs = views(cfg)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "trials.jsonl"
    done = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            r = json.loads(line)
            if r.get("perception") == cfg.perception:
                done[r["key"]] = r
    todo = [j for j in jobs if _key(*j) not in done]
    load_s = None
    with (
        path.open("a") as f,
        tqdm(
            total=len(jobs), initial=len(jobs) - len(todo), desc="perception", unit="view", disable=not progress
        ) as bar,
    ):
        pipe_cache: dict = {}
        for scene, target, seed in todo:
            row, t_load = _run_view(cfg, scene, target, seed, pipe_cache)
            load_s = load_s if load_s is not None else t_load
            done[row["key"]] = row
            f.write(json.dumps(row) + "\n")
            f.flush()
            bar.update()
    rows = [done[_key(*j)] for j in jobs]
    summary = summarise(rows, cfg, command, load_s)
    (out / "results.json").write_text(json.dumps(summary, indent=2))
    (out / "report.md").write_text(report(summary))
    return summary


def _run_view(
    cfg: PerceptionBenchConfig, scene: str, target_name: str | None, seed: int, cache: dict
) -> tuple[dict, float]:
    """Render one view and run every query of it."""
    from hero.estimation.camera import CameraExtrinsicBelief
    from hero.kinematics.fk import Kinematics
    from hero.perception.oracle import SceneLabels
    from hero.robot.g1 import Hand
    from hero.sim.grasp_scenes import make_setup
    from hero.sim.language_suite import (
        ABSENT_HELD_OUT,
        ABSENT_QUERIES,
        LANGUAGE_SCENES_BY_NAME,
        make_language_setup,
    )
    from hero.sim.plant import Plant, PlantConfig
    from hero.tasks.perceive import PerceptionChoice, capture_frame, make_pipeline

    lang = LANGUAGE_SCENES_BY_NAME.get(scene)
    setup = make_language_setup(scene, seed) if lang else make_setup(scene, seed=seed, target=target_name)
    plant = Plant(PlantConfig(scene=setup.scene_config()))
    kin = cache.setdefault("kin", Kinematics())
    q = plant.read().q
    palms = {h: kin.T_pelvis_palm(h, q)[:3, 3] for h in Hand}
    T_heading_pelvis = kin.standing_pelvis_pose(q)
    floor = -float(T_heading_pelvis[2, 3])
    frame = capture_frame(plant, CameraExtrinsicBelief(kin))
    # the embedded chain needs nothing of the plant: one pipeline serves every view; the oracle reads this plant
    # (its sentence embedder, with the descriptions embedded, is kept from view to view)
    if cfg.perception == "oracle" or "pipe" not in cache:
        pipe = make_pipeline(PerceptionChoice(cfg.perception), plant)
        if cfg.perception == "oracle":
            pipe.detector.embedder = cache.setdefault("embedder", pipe.detector.embedder)
        t = time.perf_counter()
        pipe.warm_up()
        cache.setdefault("load_s", time.perf_counter() - t)
        cache["pipe"] = pipe
    pipe = cache["pipe"]
    # judging: the rendered segmentation of the target and the true poses
    truth = plant.privileged
    labels = SceneLabels.from_model(truth.model)
    objects = labels.object_image(plant.head_camera.segmentation())
    target_pixels = objects == [o.name for o in labels.objects].index(setup.target)
    T_world_pelvis = truth.pelvis_pose()
    place = setup.placement(setup.target)
    row: dict = {
        "key": _key(scene, target_name, seed),
        "scene": scene,
        "object": target_name,
        "seed": seed,
        "target": setup.target,
        "perception": cfg.perception,
        "table_height_m": setup.table.height,
        "language": lang is not None,
    }
    # the table, once per view
    try:
        from hero.perception.table import fit_table

        table = fit_table(frame, pipe.table, floor)
        est = table.in_heading(T_heading_pelvis)
        row["table"] = {
            "height_error_m": est.height - setup.table.height,
            "edge_error_m": est.edge_x - setup.table.edge_x,
            "edge_in_view": _edge_in_view(plant, setup),
        }
    except PerceptionError as exc:
        table = None
        row["table"] = {"failure": str(exc)}
    queries = [("scene", setup.query)]
    if lang is not None:
        queries = [("paraphrase", qq) for qq in lang.queries] + [("held_out", qq) for qq in lang.held_out]
    results = []
    for i, (kind, query) in enumerate(queries):
        r = {"kind": kind, "query": query}
        try:
            res = pipe.run(frame, query, palms, floor_height=floor)
        except NoMatchError as exc:
            r.update(outcome="no_match", chosen=False, message=str(exc))
        except PerceptionError as exc:
            r.update(outcome=type(exc).__name__, message=str(exc))
            try:  # what was detected, before the later stage failed
                _, det, mask = pipe.perceive(frame, query, table=table, floor_height=floor)
                r.update(_mask_judgement(mask, target_pixels, objects))
            except PerceptionError:
                r["chosen"] = False
        else:
            p = T_world_pelvis[:3, :3] @ res.selection.grasp.position + T_world_pelvis[:3, 3]
            on = (
                np.hypot(p[0] - place.x, p[1] - place.y) <= place.spec.footprint_radius
                and place.z <= p[2] <= place.z + place.spec.height
            )
            r.update(
                outcome="ok",
                label=res.detection.label,
                **_mask_judgement(res.mask, target_pixels, objects),
                perception_s=res.perception_time,
                timings={k: round(v, 4) for k, v in res.timings.items()},
                hand=res.dex3.hand.value,
                width_m=round(res.selection.grasp.width, 4),
            )
            r["grasp_on_target"] = bool(on and r["chosen"])
            if cfg.probe and i == 0:  # the view's first query
                from hero.sim.hand_probe import probe_grasp

                pr = probe_grasp(
                    res.dex3.hand,
                    place,
                    setup.table.height,
                    T_world_pelvis @ res.dex3.T_base_palm,
                    T_world_pelvis @ res.dex3.T_base_pregrasp,
                    res.dex3.closure,
                )
                r.update(probe_lifted=pr.lifted, probe_rise_m=round(pr.rise, 4))
        results.append(r)
    row["queries"] = results
    absent = [("outside", qq) for qq in ABSENT_QUERIES] + [("outside_held_out", qq) for qq in ABSENT_HELD_OUT]
    if NONSENSE_QUERY not in ABSENT_QUERIES:
        absent.insert(0, ("outside", NONSENSE_QUERY))
    if lang is not None:
        absent.append(("catalogue", lang.absent[0]))
    refused = []
    for kind, query in absent:
        try:
            _, det, _ = pipe.perceive(frame, query, table=table, floor_height=floor)
            refused.append(
                {"kind": kind, "query": query, "refused": False, "detected": det.label, "score": round(det.score, 3)}
            )
        except NoMatchError:
            refused.append({"kind": kind, "query": query, "refused": True})
        except PerceptionError as exc:  # no table: refused, but not by the matcher
            refused.append({"kind": kind, "query": query, "refused": True, "message": str(exc)})
    row["absent"] = refused
    plant.close()
    return row, cache.get("load_s", 0.0)


def _mask_judgement(mask, target_pixels, objects) -> dict:
    """Chosen: most of the mask's pixels are the target's; the mask's IoU with the target's visible pixels."""
    k = int((mask & target_pixels).sum())
    n = int(mask.sum())
    union = int((mask | target_pixels).sum())
    return {"chosen": bool(n and k / n > 0.5), "mask_iou": round(k / union, 4) if union else 0.0}


def _edge_in_view(plant, setup) -> bool:
    """Whether the table's near edge in front of the target is inside the image (the truth: judging only)."""
    cam = plant.head_camera
    T = cam.T_world_camera()
    p = np.array([setup.table.edge_x, setup.placement(setup.target).y, setup.table.height])
    c = T[:3, :3].T @ (p - T[:3, 3])
    if c[2] <= 0:
        return False
    k = cam.intrinsics
    u, v = k.fx * c[0] / c[2] + k.cx, k.fy * c[1] / c[2] + k.cy
    return bool(0 <= u < k.width and 0 <= v < k.height - 2)


def _median(v: list[float]) -> float | None:
    return round(float(np.median(v)), 4) if v else None


def summarise(rows: list[dict], cfg: PerceptionBenchConfig, command: str, load_s: float | None) -> dict:
    qs = [q | {"scene": r["scene"], "language": r["language"]} for r in rows for q in r["queries"]]
    ok = [q for q in qs if q.get("outcome") == "ok"]
    absent = [a | {"scene": r["scene"]} for r in rows for a in r["absent"]]
    tables = [r["table"] for r in rows]
    fitted = [t for t in tables if "failure" not in t]
    edge = [abs(t["edge_error_m"]) for t in fitted if t["edge_in_view"]]

    def rate(items, key):
        return {"k": sum(bool(i.get(key)) for i in items), "n": len(items)}

    groups = {
        "scene": [q for q in qs if q["kind"] == "scene"],
        "paraphrase": [q for q in qs if q["kind"] == "paraphrase"],
        "held_out": [q for q in qs if q["kind"] == "held_out"],
    }
    stages = {}
    for k in ("table", "detect", "segment", "cloud", "propose", "select", "retarget"):
        v = [q["timings"][k] for q in ok if k in q["timings"]]
        stages[k] = round(float(np.median(v)) * 1000, 1) if v else None
    per_scene: dict[str, dict] = {}
    for r in rows:
        name = r["scene"] if r["object"] is None else f"{r['scene']} {r['table_height_m']:.2f} m: {r['object']}"
        s = per_scene.setdefault(
            name,
            {
                "views": 0,
                "queries": 0,
                "chosen": 0,
                "grasp_on_target": 0,
                "absent": 0,
                "refused": 0,
                "ious": [],
                "failures": {},
            },
        )
        s["views"] += 1
        for q in r["queries"]:
            s["queries"] += 1
            s["chosen"] += int(bool(q.get("chosen")))
            s["grasp_on_target"] += int(bool(q.get("grasp_on_target")))
            if "mask_iou" in q:
                s["ious"].append(q["mask_iou"])
            if q.get("outcome") != "ok":
                s["failures"][q.get("outcome", "?")] = s["failures"].get(q.get("outcome", "?"), 0) + 1
        s["absent"] += len(r["absent"])
        s["refused"] += sum(a["refused"] for a in r["absent"])
    for s in per_scene.values():
        s["median_iou"] = _median(s.pop("ious"))
    t = cfg.targets
    times = [q["perception_s"] for q in ok]
    ious = [q["mask_iou"] for q in qs if q.get("chosen") and "mask_iou" in q]
    # the target is judged on the scenes' queries and the language suite as designed; the held-out queries are
    # reported beside it (and in chosen_all)
    chosen = rate(groups["scene"] + groups["paraphrase"], "chosen")
    refused = rate(absent, "refused")
    summary = {
        "command": command,
        "perception": cfg.perception,
        "privileged": cfg.perception == "oracle",
        "seeds": [cfg.seed, cfg.seed + cfg.seeds - 1],
        "views": len(rows),
        "queries": len(qs),
        "chosen": chosen,
        "chosen_all": rate(qs, "chosen"),
        "chosen_by_kind": {k: rate(v, "chosen") for k, v in groups.items()},
        "grasp_on_target": rate(qs, "grasp_on_target"),
        "mask_iou_median": _median(ious),
        "mask_iou_p10": round(float(np.percentile(ious, 10)), 4) if ious else None,
        "absent": refused,
        "absent_by_kind": {
            k: rate([a for a in absent if a["kind"] == k], "refused")
            for k in ("outside", "outside_held_out", "catalogue")
        },
        "absent_accepted": [f"{a['scene']}: {a['query']!r} → {a.get('detected')}" for a in absent if not a["refused"]],
        "table": {
            "fitted": len(fitted),
            "views": len(tables),
            "height_error_max_m": round(max(abs(x["height_error_m"]) for x in fitted), 4) if fitted else None,
            "height_error_median_m": _median([abs(x["height_error_m"]) for x in fitted]),
            "edge_error_max_m": round(max(edge), 4) if edge else None,
            "edge_error_median_m": _median(edge),
            "edge_in_view": len(edge),
            "edge_error_out_of_view_median_m": _median([x["edge_error_m"] for x in fitted if not x["edge_in_view"]]),
        },
        "perception_median_s": _median(times),
        "perception_p90_s": round(float(np.percentile(times, 90)), 4) if times else None,
        "stage_median_ms": stages,
        "model_load_s": round(load_s, 2) if load_s is not None else None,
        "missed": [
            f"{q['scene']}: {q['query']!r} ({q.get('outcome')}; {q.get('label', '-')})"
            for q in qs
            if not q.get("chosen")
        ],
        "probe_lifted": rate([q for q in qs if "probe_lifted" in q], "probe_lifted") if cfg.probe else None,
        "targets": asdict(t),
        "per_scene": per_scene,
    }
    table = summary["table"]
    summary["met"] = {
        "chosen": chosen["n"] > 0 and chosen["k"] / chosen["n"] >= t.chosen,
        "mask_iou": summary["mask_iou_median"] is not None and summary["mask_iou_median"] >= t.mask_iou,
        "table_height": table["height_error_max_m"] is not None and table["height_error_max_m"] <= t.table_height_m,
        "table_edge": table["edge_error_max_m"] is not None and table["edge_error_max_m"] <= t.table_edge_m,
        "time": summary["perception_median_s"] is not None and summary["perception_median_s"] <= t.time_s,
        "refused": refused["n"] > 0 and refused["k"] / refused["n"] >= t.refused,
    }
    return summary


def _frac(r: dict) -> str:
    return f"{r['k']}/{r['n']} ({100 * r['k'] / r['n']:.1f} %)" if r["n"] else "–"


def report(s: dict) -> str:
    t, met, tab = s["targets"], s["met"], s["table"]

    def yes(k: str) -> str:
        return "met" if met[k] else "**missed**"

    who = (
        "**privileged: the oracle reads the simulator's segmentation and object identities (an upper bound)**"
        if s["privileged"]
        else "what a real G1 has: the head camera's colour and depth, nothing more"
    )
    lines = [
        f"# Perception on the grasping scenes and the language suite — `{s['perception']}`",
        "",
        f"Command: `{s['command']}` — {s['views']} views (seeds {s['seeds'][0]}–{s['seeds'][1]}), {s['queries']} queries; "
        f"{who}.",
        "",
        "| measure | result | target | |",
        "|---|---|---|---|",
        f"| queried object chosen (scene queries and the language suite) | {_frac(s['chosen'])} | "
        f"≥ {100 * t['chosen']:.0f} % | {yes('chosen')} |",
        f"| … with the held-out language queries too | {_frac(s['chosen_all'])} | | |",
        f"| median mask IoU (chosen) | {s['mask_iou_median']} (p10 {s['mask_iou_p10']}) | ≥ {t['mask_iou']} | "
        f"{yes('mask_iou')} |",
        f"| table height error, max | {_cm(tab['height_error_max_m'])} (median {_cm(tab['height_error_median_m'])}) | "
        f"≤ {_cm(t['table_height_m'])} | {yes('table_height')} |",
        f"| near-edge error, max (edge in view: {tab['edge_in_view']} of {tab['fitted']} views) | "
        f"{_cm(tab['edge_error_max_m'])} (median {_cm(tab['edge_error_median_m'])}) | ≤ {_cm(t['table_edge_m'])} | "
        f"{yes('table_edge')} |",
        f"| median perception time per query | {s['perception_median_s']} s (p90 {s['perception_p90_s']} s) | "
        f"≤ {t['time_s']} s | {yes('time')} |",
        f"| absent objects refused | {_frac(s['absent'])} | {100 * t['refused']:.0f} % | {yes('refused')} |",
        "",
        f"- chosen by kind: scene queries {_frac(s['chosen_by_kind']['scene'])}, language suite (designed on) "
        f"{_frac(s['chosen_by_kind']['paraphrase'])}, language suite held out {_frac(s['chosen_by_kind']['held_out'])}",
        f"- refused by kind: outside the catalogue {_frac(s['absent_by_kind']['outside'])}, held out "
        f"{_frac(s['absent_by_kind']['outside_held_out'])}, catalogue objects not on the table "
        f"{_frac(s['absent_by_kind']['catalogue'])}",
        f"- grasp chosen on the queried object: {_frac(s['grasp_on_target'])}",
        f"- where the near edge is below the image, the first table row seen lies a median "
        f"{_cm(tab['edge_error_out_of_view_median_m'])} beyond it",
        "- stage medians (ms): " + ", ".join(f"{k} {v}" for k, v in s["stage_median_ms"].items()),
        f"- model load, once per process: {s['model_load_s']} s",
        *(
            [f"- floating Dex-3 at the chosen palm target lifted the object: {_frac(s['probe_lifted'])}"]
            if s["probe_lifted"] is not None
            else []
        ),
        "",
        "| scene | views | queries | chosen | grasp on target | median IoU | absent refused | failures |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in s["per_scene"].items():
        fails = ", ".join(f"{k} {v}" for k, v in r["failures"].items()) or "–"
        lines.append(
            f"| {name} | {r['views']} | {r['queries']} | {r['chosen']} | {r['grasp_on_target']} | "
            f"{r['median_iou']} | {r['refused']}/{r['absent']} | {fails} |"
        )
    if s["missed"]:
        lines += ["", "Queries whose chosen object was not the queried one:", ""] + [f"- {m}" for m in s["missed"]]
    if s["absent_accepted"]:
        lines += ["", "Absent queries that were not refused:", ""] + [f"- {m}" for m in s["absent_accepted"]]
    return "\n".join(lines) + "\n"


def _cm(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.2f} cm"
