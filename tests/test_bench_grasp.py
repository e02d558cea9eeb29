"""The grasp benchmark's trial list, resumable records and report (on synthetic trial records)."""

from __future__ import annotations

import json

import pytest

from hero.bench.grasp import SUITES, GraspBenchConfig, grasp_trials, report_markdown, summarise, write_outputs
from hero.errors import InvalidInputError


def test_full_protocol_has_the_papers_trial_counts():
    trials = grasp_trials(GraspBenchConfig(controllers=("wbc",)))
    by_suite = {s: sum(t.suite == s for t in trials) for s in SUITES}
    # the paper's: Table 1's 10 objects × 2 tables × 3, ten scenes × 3, five layouts × 3, the apple pair, and the
    # appendix's moving objects; ours: Table 1's objects asked for in other words, and absent objects, × 3
    assert by_suite == {
        "objects": 60,
        "scenes": 30,
        "clutter": 15,
        "language": 6,
        "moving": 15,
        "paraphrase": 30,
        "absent": 30,
    }
    assert len({t.key for t in trials}) == len(trials)
    quick = grasp_trials(GraspBenchConfig(controllers=("wbc",), quick=True))
    assert len(quick) == 8 and {t.suite for t in quick} == set(by_suite)
    held_out = grasp_trials(GraspBenchConfig(controllers=("wbc",), first_seed=3))
    assert {t.seed for t in held_out} == {3, 4, 5} and len(held_out) == len(trials)


def _rec(controller, suite, scene, obj, seed, ok, reason=None):
    return {
        "key": f"{controller}/{suite}/{scene}/{obj or '-'}/{seed}",
        "controller": controller,
        "suite": suite,
        "scene": scene,
        "object": obj,
        "seed": seed,
        "success": ok,
        "failure_reason": None if ok else reason,
        "timings_s": {"perception_total": 0.2, "perception_detect": 0.01, "episode_wall": 5.0, "simulated": 10.0},
    }


def test_report_counts_successes_failures_and_misses(tmp_path):
    recs = [_rec("wbc", "objects", "standard", "coke_can", k, k < 2, "slipped") for k in range(3)]
    recs += [_rec("wbc", "objects", "short", "coke_can", k, True) for k in range(3)]
    recs += [_rec("wbc", "scenes", "office", None, 0, False, "unreachable")]
    summary = summarise(recs)
    assert summary["wbc"]["suites"]["objects"]["successes"] == 5
    assert summary["wbc"]["suites"]["objects"]["failures"] == {"slipped": 1}
    md = report_markdown(recs, summary, "hero bench grasp")
    assert "| coke can | 2/3 / 0/3 | 3/3 / 3/3 | 2/3 / 3/3 |" in md
    assert "| scenes | 0.0 % | ≥ 85 % | **no** |" in md  # a miss is shown as a miss
    assert "| objects | 83.3 % | ≥ 95 % | **no** |" in md
    twin = report_markdown(recs, summary, "hero bench grasp --robot twin-a", robot="twin-a")
    assert "digital twin twin-a" in twin and "| objects | 83.3 % | ≥ 90 % | **no** |" in twin  # the twin's targets
    assert "| scenes | 0.0 % | ≥ 80 % | **no** |" in twin and "| language |" not in twin
    out = write_outputs(GraspBenchConfig(controllers=("wbc",)), tmp_path, recs, "cmd")
    assert json.loads((tmp_path / "results.json").read_text())["summary"]["wbc"]["overall"]["trials"] == 7
    assert (tmp_path / "success_rates.png").stat().st_size > 1000
    assert out["wbc"]["timing_median_s"]["perception_total"] == pytest.approx(0.2)


def test_bad_bench_config_is_refused():
    with pytest.raises(InvalidInputError):
        GraspBenchConfig(controllers=("mpc",))
    with pytest.raises(InvalidInputError):
        GraspBenchConfig(trials=0)
    with pytest.raises(InvalidInputError, match="first seed"):
        GraspBenchConfig(first_seed=-1)
