"""`hero bench grasp`: the paper's grasping evaluation (Table 1, Fig. 5, appendix "Language Sensitivity").

Suites, per controller: ``objects`` — Table 1's ten objects on the 0.74 m and 0.56 m tables, 3 trials each
with randomised placement; ``scenes`` — the ten testing scenes × 3; ``clutter`` — five cluttered layouts × 3;
``language`` — the red / green apple pair × 3; ``moving`` — objects slid 10–15 cm along the table during the reach
(appendix "Moving Object Grasping") × 3; ``paraphrase`` — Table 1's objects on the language suite's tables
(``sim.language_suite``) asked for in words that are not the catalogue's, with distractors in view; ``absent`` — the
same tables asked for something that is not on them, which must end in ``no_match`` before anything moves. The robot runs what a real G1 has by default (the embedded perception from
pixels and depth, analytical FK and leg odometry); ``--perception oracle --odometry ground_truth`` give the
privileged upper-bound rows. Every trial is appended to ``episodes.jsonl`` as it ends, so an interrupted run keeps
what it recorded and a rerun with the same folder resumes.
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hero.bench.metrics import wilson_interval
from hero.bench.paper_numbers import (
    GRASP_TARGETS,
    PAPER_GRASP_CLUTTER,
    PAPER_GRASP_LANGUAGE,
    PAPER_GRASP_MOVING,
    PAPER_GRASP_SCENES,
    PAPER_TABLE1_GRASP,
    PERCEPTION_BUDGET_S,
    TWIN_GRASP_TARGETS,
)
from hero.bench.report import read_episode_records, write_json
from hero.control.registry import TRACKERS
from hero.errors import InvalidInputError
from hero.sim.grasp_scenes import CLUTTER_LAYOUTS, LANGUAGE_PAIRS, MOVING_SCENES, TABLE_SETUPS, TESTING_SCENES
from hero.sim.language_suite import ABSENT_QUERIES, language_scene, make_language_setup
from hero.sim.language_suite import PREFIX as LANGUAGE_PREFIX
from hero.sim.objects import TABLE1_OBJECTS, get_object
from hero.tasks.perceive import PerceptionChoice

SUITES = ("objects", "scenes", "clutter", "language", "moving", "paraphrase", "absent")
DEFAULT_SUITES = SUITES
CONTROLLERS = TRACKERS


@dataclass(frozen=True)
class GraspTrial:
    """One trial: which suite, scene, object (Table 1 only), seed and controller; ``query`` for the language suite's
    tables (``paraphrase``, ``absent``)."""

    controller: str
    suite: str
    scene: str
    object: str | None
    seed: int
    query: str | None = None

    @property
    def key(self) -> str:
        return f"{self.controller}/{self.suite}/{self.scene}/{self.object or '-'}/{self.seed}"


@dataclass(frozen=True)
class GraspBenchConfig:
    controllers: tuple[str, ...] = ("wbc", "pd")
    suites: tuple[str, ...] = DEFAULT_SUITES
    trials: int = 3  # paper: 3 trials per object / scene / layout
    first_seed: int = 0  # trial k uses seed first_seed + k (a later first seed: trials no tuning has seen)
    quick: bool = False  # CI: two objects on the standard table, one scene, one layout, one pair, one trial
    workers: int = 2
    perception: PerceptionChoice = PerceptionChoice()
    odometry: str = "leg_fk"
    ee: str = "analytical"
    robot: str | None = None  # a twin name: the twin (paper's real-robot analogue)
    models: str | None = None
    camera_calibration: str | None = None

    @property
    def oracles(self) -> list[str]:
        from hero.tasks.grasp import GraspConfig

        return GraspConfig(perception=self.perception, odometry=self.odometry, ee=self.ee, models=self.models).oracles

    def __post_init__(self) -> None:
        for c in self.controllers:
            if c not in CONTROLLERS:
                raise InvalidInputError(f"controller must be one of {CONTROLLERS}, got {c!r}")
        for s in self.suites:
            if s not in SUITES:
                raise InvalidInputError(f"suite must be one of {SUITES}, got {s!r}")
        if not 1 <= self.trials <= 100:
            raise InvalidInputError(f"trials must lie in [1, 100], got {self.trials}")
        if not 0 <= self.first_seed <= 10_000:
            raise InvalidInputError(f"first seed must lie in [0, 10000], got {self.first_seed}")
        if not 1 <= self.workers <= 64:
            raise InvalidInputError(f"workers must lie in [1, 64], got {self.workers}")
        from hero.tasks.reach import check_models

        check_models(self.ee, self.odometry, self.models)


def grasp_trials(cfg: GraspBenchConfig) -> list[GraspTrial]:
    trials = 1 if cfg.quick else cfg.trials
    seeds = range(cfg.first_seed, cfg.first_seed + trials)
    out = []
    for c in cfg.controllers:
        for suite in cfg.suites:
            if suite == "objects":
                objects = TABLE1_OBJECTS[:2] if cfg.quick else TABLE1_OBJECTS
                tables = ("standard",) if cfg.quick else tuple(TABLE_SETUPS)
                out += [GraspTrial(c, suite, t, o, k) for o in objects for t in tables for k in seeds]
            elif suite == "scenes":
                scenes = TESTING_SCENES[:1] if cfg.quick else TESTING_SCENES
                out += [GraspTrial(c, suite, s.name, None, k) for s in scenes for k in seeds]
            elif suite == "clutter":
                layouts = CLUTTER_LAYOUTS[:1] if cfg.quick else CLUTTER_LAYOUTS
                out += [GraspTrial(c, suite, lay.name, None, k) for lay in layouts for k in seeds]
            elif suite == "language":
                pairs = list(LANGUAGE_PAIRS)[:1] if cfg.quick else list(LANGUAGE_PAIRS)
                out += [GraspTrial(c, suite, p, None, k) for p in pairs for k in seeds]
            elif suite == "moving":
                moving = list(MOVING_SCENES)[:1] if cfg.quick else list(MOVING_SCENES)
                out += [GraspTrial(c, suite, m, None, k) for m in moving for k in seeds]
            elif suite in ("paraphrase", "absent"):
                objects = TABLE1_OBJECTS[:1] if cfg.quick else TABLE1_OBJECTS
                for i, o in enumerate(objects):
                    lang = language_scene(LANGUAGE_PREFIX + o)
                    for j, k in enumerate(seeds):  # trial j asks with the j-th query, in turn
                        if suite == "paraphrase":
                            words = lang.queries + lang.held_out
                            q = words[j % len(words)]
                        else:  # first the catalogue object left off the table, then things outside the catalogue
                            q = lang.absent[0] if j == 0 else ABSENT_QUERIES[(i + j - 1) % len(ABSENT_QUERIES)]
                        out.append(GraspTrial(c, suite, lang.name, None, k, q))
    return out


def _run_trial(trial: GraspTrial, bench: GraspBenchConfig) -> dict[str, Any]:
    """One trial in this process (the perception models load once per process)."""
    from hero.tasks.grasp import GraspConfig, GraspEpisode

    cfg = GraspConfig(
        scene=trial.scene,
        object=trial.object,
        controller=trial.controller,
        seed=trial.seed,
        perception=bench.perception,
        odometry=bench.odometry,
        ee=bench.ee,
        robot=bench.robot,
        models=bench.models,
        camera_calibration=bench.camera_calibration,
        query=trial.query,
    )
    try:
        setup = make_language_setup(trial.scene, trial.seed, trial.query) if trial.query is not None else None
        episode = GraspEpisode(cfg, setup=setup)
        result, _, _, _ = episode.run()
        episode.plant.close()
        rec = result.to_dict()
        if trial.suite == "absent":  # refused before anything moved is the success here
            rec["grasped"] = rec["success"]
            rec["success"] = rec["failure_reason"] == "no_match"
    except Exception as exc:  # recorded, not hidden: the report counts these as failures ("error")
        rec = {
            "success": False,
            "failure_reason": "error",
            "failure_detail": f"{type(exc).__name__}: {exc}",
            "timings_s": {},
        }
    rec.update(
        key=trial.key,
        controller=trial.controller,
        suite=trial.suite,
        scene=trial.scene,
        object=trial.object,
        seed=trial.seed,
        query=trial.query or rec.get("query"),
    )
    return rec


def run_grasp_bench(cfg: GraspBenchConfig, out: Path, command: str = "", progress: bool = True) -> dict[str, Any]:
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    trials = grasp_trials(cfg)
    jsonl = out / "episodes.jsonl"
    done = read_episode_records(jsonl)
    todo = [t for t in trials if t.key not in done]
    bar = tqdm(
        total=len(trials),
        initial=len(trials) - len(todo),
        desc="bench grasp",
        unit="trial",
        file=sys.stderr,
        disable=not progress,
    )
    with jsonl.open("a") as f:

        def record(rec: dict[str, Any]) -> None:
            done[rec["key"]] = rec
            f.write(json.dumps(rec) + "\n")
            f.flush()
            bar.set_postfix_str(f"{rec['key']}: {'ok' if rec['success'] else rec['failure_reason']}")
            bar.update()

        if cfg.workers == 1 or len(todo) <= 1:
            for t in todo:
                record(_run_trial(t, cfg))
        else:
            with ProcessPoolExecutor(max_workers=cfg.workers) as pool:
                for fut in as_completed([pool.submit(_run_trial, t, cfg) for t in todo]):
                    record(fut.result())
    bar.close()
    return write_outputs(cfg, out, [done[t.key] for t in trials], command)


# ---------------------------------------------------------------------------------------------- report
def _frac(k: int, n: int) -> str:
    return f"{k}/{n}" if n else "–"


def _rate(recs: list[dict[str, Any]]) -> dict[str, Any]:
    k, n = sum(bool(r["success"]) for r in recs), len(recs)
    lo, hi = wilson_interval(k, n) if n else (float("nan"), float("nan"))
    return {"successes": k, "trials": n, "rate": k / n if n else None, "wilson95": [lo, hi]}


def summarise(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rates per controller and suite, failure-mode counts, per-stage timing medians."""
    res: dict[str, Any] = {}
    for c in sorted({r["controller"] for r in records}):
        mine = [r for r in records if r["controller"] == c]
        per = {}
        for s in SUITES:
            rs = [r for r in mine if r["suite"] == s]
            if rs:
                per[s] = _rate(rs) | {"failures": dict(Counter(r["failure_reason"] for r in rs if not r["success"]))}
        stages: dict[str, list[float]] = {}
        for r in mine:
            for k, v in r.get("timings_s", {}).items():
                stages.setdefault(k, []).append(v)
        timing = {k: float(np.median(v)) for k, v in sorted(stages.items())}
        res[c] = {
            "suites": per,
            "overall": _rate(mine),
            "timing_median_s": timing,
            "failures": dict(Counter(r["failure_reason"] for r in mine if not r["success"])),
        }
    return res


def _target_line(name: str, rate: float | None, target: float) -> str:
    if rate is None:
        return f"| {name} | – | ≥ {100 * target:.0f} % | not run |"
    return f"| {name} | {100 * rate:.1f} % | ≥ {100 * target:.0f} % | {'yes' if rate >= target else '**no**'} |"


def report_markdown(
    records: list[dict[str, Any]], summary: dict[str, Any], command: str, robot: str | None = None
) -> str:
    """The report; ``robot``: the twin the trials ran on (None: the nominal robot), whose targets apply."""
    by = {(r["controller"], r["suite"], r["scene"], r["object"]): [] for r in records}
    for r in records:
        by[(r["controller"], r["suite"], r["scene"], r["object"])].append(r)

    def cell(c: str, suite: str, scene: str, obj: str | None) -> str:
        rs = by.get((c, suite, scene, obj), [])
        return _frac(sum(bool(r["success"]) for r in rs), len(rs))

    ctrls = [c for c in CONTROLLERS if c in summary]
    first = records[0] if records else {}
    oracles = first.get("oracles") or []
    lines = [
        "# Grasp benchmark",
        "",
        f"Command: `{command}`",
        "",
        f"Simulated G1 + Dex-3 ({'digital twin ' + robot if robot else 'nominal robot'}), head-camera RGB-D, "
        f"perception `{first.get('perception', '?')}`, odometry `{first.get('odometry', '?')}`, palm estimate "
        f"`{first.get('ee', '?')}`"
        + (f" — **privileged: {', '.join(oracles)}**" if oracles else " — what a real G1 has, nothing more")
        + "; HERO loop; success = the object ends ≥ 5 cm above its start and touches the hand at every step of "
        "a 2.5 s hold. The paper's numbers are real-robot trials.",
        "",
    ]
    if any(r["suite"] == "objects" for r in records):
        lines += [
            "## Table 1 — objects on the general (0.74 m) and short (0.56 m) tables",
            "",
            "| language query | paper PD 0.74 / 0.56 | paper HERO 0.74 / 0.56 | "
            + " | ".join(f"ours {c} 0.74 / 0.56" for c in ctrls)
            + " |",
            "|---|---|---|" + "---|" * len(ctrls),
        ]
        objs = [o for o in TABLE1_OBJECTS if any(r["object"] == o for r in records)]
        for o in objs:
            p = PAPER_TABLE1_GRASP[o]
            ours = " | ".join(f"{cell(c, 'objects', 'standard', o)} / {cell(c, 'objects', 'short', o)}" for c in ctrls)
            lines.append(
                f"| {get_object(o).query} | {p['PD Controller'][0]}/3 / {p['PD Controller'][1]}/3 | "
                f"{p['HERO'][0]}/3 / {p['HERO'][1]}/3 | {ours} |"
            )
        tot = {
            m: (
                sum(PAPER_TABLE1_GRASP[o][m][0] for o in TABLE1_OBJECTS),
                sum(PAPER_TABLE1_GRASP[o][m][1] for o in TABLE1_OBJECTS),
            )
            for m in ("PD Controller", "HERO")
        }
        ours_tot = []
        for c in ctrls:
            parts = []
            for t in ("standard", "short"):
                rs = [r for r in records if r["controller"] == c and r["suite"] == "objects" and r["scene"] == t]
                parts.append(_frac(sum(bool(r["success"]) for r in rs), len(rs)))
            ours_tot.append(" / ".join(parts))
        lines.append(
            f"| **total** | {tot['PD Controller'][0]}/30 / {tot['PD Controller'][1]}/30 | "
            f"{tot['HERO'][0]}/30 / {tot['HERO'][1]}/30 | " + " | ".join(f"**{x}**" for x in ours_tot) + " |"
        )
        lines.append("")
    for suite, title, items, paper in (
        (
            "scenes",
            "Fig. 5 — the ten testing scenes",
            [(s.name, f"{s.table_height:.2f} m", s.query) for s in TESTING_SCENES],
            PAPER_GRASP_SCENES,
        ),
        (
            "clutter",
            "Fig. 5 — cluttered layouts",
            [(c.name, f"{c.table_height:.2f} m", c.query) for c in CLUTTER_LAYOUTS],
            PAPER_GRASP_CLUTTER,
        ),
        (
            "language",
            "Language sensitivity — the apple pair",
            [(n, "0.74 m", q) for n, (q, _, _) in LANGUAGE_PAIRS.items()],
            PAPER_GRASP_LANGUAGE,
        ),
        (
            "moving",
            "Moving objects (appendix) — slid along the table during the reach",
            [(n, f"{h:.2f} m", get_object(o).query) for n, (o, h) in MOVING_SCENES.items()],
            PAPER_GRASP_MOVING,
        ),
    ):
        if not any(r["suite"] == suite for r in records):
            continue
        lines += [
            f"## {title}",
            "",
            "| scene | table | query | " + " | ".join(f"ours {c}" for c in ctrls) + " |",
            "|---|---|---|" + "---|" * len(ctrls),
        ]
        for name, h, q in items:
            if any(r["scene"] == name for r in records):
                lines.append(
                    f"| {name} | {h} | {q!r} | " + " | ".join(cell(c, suite, name, None) for c in ctrls) + " |"
                )
        totals = " | ".join(
            f"**{_frac(summary[c]['suites'][suite]['successes'], summary[c]['suites'][suite]['trials'])}**"
            if suite in summary[c]["suites"]
            else "–"
            for c in ctrls
        )
        lines += [f"| **total** (paper HERO {paper[0]}/{paper[1]}) | | | {totals} |", ""]
    for suite, title in (
        ("paraphrase", "Language suite — Table 1's objects asked for in other words, distractors in view"),
        (
            "absent",
            "Language suite — asked for what is not on the table (success: refused, no_match, before anything moves)",
        ),
    ):
        recs = [r for r in records if r["suite"] == suite]
        if not recs:
            continue
        lines += [
            f"## {title}",
            "",
            "| scene | seed | query | " + " | ".join(f"ours {c}" for c in ctrls) + " |",
            "|---|---|---|" + "---|" * len(ctrls),
        ]
        for scene, seed, query in dict.fromkeys((r["scene"], r["seed"], r.get("query")) for r in recs):
            cells = []
            for c in ctrls:
                rs = [r for r in recs if r["controller"] == c and r["scene"] == scene and r["seed"] == seed]
                cells.append("–" if not rs else ("ok" if rs[0]["success"] else rs[0]["failure_reason"] or "grasped"))
            lines.append(f"| {scene} | {seed} | {query!r} | " + " | ".join(cells) + " |")
        totals = " | ".join(
            f"**{_frac(summary[c]['suites'][suite]['successes'], summary[c]['suites'][suite]['trials'])}**"
            if suite in summary[c]["suites"]
            else "–"
            for c in ctrls
        )
        lines += [f"| **total** | | | {totals} |", ""]
    main = ctrls[0] if ctrls else "wbc"
    targets = TWIN_GRASP_TARGETS if robot else GRASP_TARGETS
    lines += [
        f"## Targets ({main}{', on the twin' if robot else ''})",
        "",
        "| suite | ours | target | met |",
        "|---|---|---|---|",
    ]
    wbc = summary.get(main, {"suites": {}})
    for s in SUITES:
        if s in targets:
            lines.append(_target_line(s, wbc["suites"].get(s, {}).get("rate"), targets[s]))
    lines += [
        "",
        "## Failure modes",
        "",
        "| controller | suite | trials | successes | "
        + " | ".join(
            ("no_match", "no_grasp", "unreachable", "not_reached", "knocked_over", "slipped", "robot_fell", "error")
        )
        + " |",
        "|---|---|---|---|" + "---|" * 8,
    ]
    for c in ctrls:
        for s, st in summary[c]["suites"].items():
            f = st["failures"]
            lines.append(
                f"| {c} | {s} | {st['trials']} | {st['successes']} | "
                + " | ".join(
                    str(f.get(k, 0))
                    for k in (
                        "no_match",
                        "no_grasp",
                        "unreachable",
                        "not_reached",
                        "knocked_over",
                        "slipped",
                        "robot_fell",
                        "error",
                    )
                )
                + " |"
            )
    lines += [
        "",
        "## Timing (medians over trials)",
        "",
        "| controller | perception (detect+segment+cloud+propose+select) | "
        "detect | segment | cloud | propose | select | episode wall | simulated | within 0.5 s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in ctrls:
        t = summary[c]["timing_median_s"]

        def ms(k: str) -> str:
            return f"{1e3 * t[k]:.0f} ms" if k in t else "–"

        p = t.get("perception_total")
        lines.append(
            f"| {c} | {ms('perception_total')} | {ms('perception_detect')} | {ms('perception_segment')} | "
            f"{ms('perception_cloud')} | {ms('perception_propose')} | {ms('perception_select')} | "
            f"{t.get('episode_wall', float('nan')):.1f} s | {t.get('simulated', float('nan')):.1f} s | "
            f"{'–' if p is None else ('yes' if p <= PERCEPTION_BUDGET_S else '**no**')} |"
        )
    return "\n".join(lines) + "\n"


def write_outputs(cfg: GraspBenchConfig, out: Path, records: list[dict[str, Any]], command: str) -> dict[str, Any]:
    summary = summarise(records)
    (out / "report.md").write_text(report_markdown(records, summary, command, cfg.robot))
    write_json(
        out / "results.json",
        {
            "command": command,
            "config": {
                "controllers": cfg.controllers,
                "suites": cfg.suites,
                "trials": cfg.trials,
                "first_seed": cfg.first_seed,
                "quick": cfg.quick,
                "perception": cfg.perception.label,
                "odometry": cfg.odometry,
                "ee": cfg.ee,
                "robot": cfg.robot,
                "models": cfg.models,
                "camera_calibration": cfg.camera_calibration,
                "oracles": cfg.oracles,
            },
            "summary": summary,
        },
    )
    _plot(out / "success_rates.png", summary)
    return summary


def _plot(path: Path, summary: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paper = {
        "objects": sum(sum(v["HERO"]) for v in PAPER_TABLE1_GRASP.values()) / 60,
        "scenes": PAPER_GRASP_SCENES[0] / PAPER_GRASP_SCENES[1],
        "clutter": PAPER_GRASP_CLUTTER[0] / PAPER_GRASP_CLUTTER[1],
        "language": PAPER_GRASP_LANGUAGE[0] / PAPER_GRASP_LANGUAGE[1],
        "moving": PAPER_GRASP_MOVING[0] / PAPER_GRASP_MOVING[1],
    }
    fig, ax = plt.subplots(figsize=(7, 3.5))
    x = np.arange(len(SUITES))
    ctrls = [c for c in CONTROLLERS if c in summary]
    w = 0.8 / (len(ctrls) + 1)
    for i, c in enumerate(ctrls):
        st = summary[c]["suites"]
        rates = [st[s]["rate"] if s in st else np.nan for s in SUITES]
        err = np.array(
            [[r - st[s]["wilson95"][0], st[s]["wilson95"][1] - r] if s in st else [0, 0] for s, r in zip(SUITES, rates)]
        ).T
        ax.bar(x + i * w, rates, w, yerr=err, capsize=3, label=f"ours ({c})")
    ax.bar(x + len(ctrls) * w, [paper.get(s, np.nan) for s in SUITES], w, color="0.7", label="paper HERO (real G1)")
    ax.set_xticks(x + w * len(ctrls) / 2, SUITES)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("Grasping success (Wilson 95 % intervals)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
