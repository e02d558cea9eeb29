"""`hero bench reach --quick` end to end: targets, episodes, the report beside the paper's numbers,
plots, and resuming from the episodes already recorded."""

from __future__ import annotations

import json

import pytest

from hero.bench.reach import ReachBenchConfig, reach_targets
from hero.cli.main import main
from hero.errors import InvalidInputError


@pytest.mark.slow
def test_quick_bench_reach_runs_reports_and_resumes(tmp_path, capsys):
    out = tmp_path / "bq"
    argv = ["bench", "reach", "--quick", "--controllers", "wbc", "--out", str(out)]
    assert main(argv) == 0
    report = (out / "report.md").read_text()
    assert "wbc (full)" in report and "2.48 ± 1.15" in report  # ours beside the paper's Table 2
    results = json.loads((out / "results.json").read_text())["results"]["wbc (full)"]
    assert results["n"] == 6 and results["n_fell"] == 0
    # the whole-body controller reaches the benchmark's targets to about a centimetre
    assert results["translation_cm"]["mean"] < 1.5
    assert results["C3"]["k"] == 6
    for name in ("cdf_translation_controllers.png", "cdf_rotation_controllers.png", "error_vs_time_controllers.png"):
        assert (out / name).stat().st_size > 10_000
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 6
    # a rerun finds every episode recorded and runs nothing new
    assert main(argv) == 0
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 6


def test_benchmark_targets_follow_the_protocol():
    targets, info = reach_targets(ReachBenchConfig(per_height=4))
    assert len(targets) == 12
    for h in info["heights"]:
        assert h["accepted"] == {"left": 2, "right": 2}
    for t in targets:
        assert 0.05 - 1e-9 <= t.position[2] - t.table_height <= 0.15 + 0.1  # raised for the hand envelope
        assert (t.position[1] > 0) == (t.hand.value == "left")


@pytest.mark.parametrize("kwargs", [dict(controllers=("mpc",)), dict(ablations=("none",)), dict(per_height=3),
                                    dict(workers=0), dict(seconds=1.0)])
def test_bench_config_validation(kwargs):
    with pytest.raises(InvalidInputError):
        ReachBenchConfig(**kwargs)
