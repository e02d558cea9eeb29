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


@pytest.fixture(scope="module")
def twin_models(tmp_path_factory):
    """Tiny η (both palms) and ξ (left leg) trained for one epoch on 10 s of MOCAP data from twin-a."""
    from hero.estimation.learned import ModelConfig, checkpoint_name, train_model
    from hero.tasks.collect import CollectConfig, load_dataset, run_collect

    data = tmp_path_factory.mktemp("twin_data")
    run_collect(CollectConfig(hours=10.0 / 3600, chunk_seconds=5.0, train_fraction=0.5), data, command="test")
    ds = load_dataset(data)
    models = tmp_path_factory.mktemp("twin_models")
    for kind, side in (("fk", "left"), ("fk", "right"), ("odometry", "left")):
        cfg = ModelConfig(kind=kind, side=side, hidden=16, epochs=1, pairs_per_epoch=500)
        train_model(ds, cfg).save(models / f"{checkpoint_name(kind, side, True)}.pt")
    return models


@pytest.mark.slow
def test_twin_bench_reports_tables_4_and_5_and_its_targets(twin_models, tmp_path):
    from hero.bench.reach import run_reach_bench

    cfg = ReachBenchConfig(controllers=("wbc",), ablations=("full", "no_replan"), per_height=2, table_heights=(0.74,),
                           robot="twin-a", estimators=("fk/fk", "learned/learned", "mocap/mocap"),
                           models=str(twin_models), workers=2, seconds=8.0)
    assert len(cfg.groups()) == 4  # the ablation runs with the learned estimators only
    results = run_reach_bench(cfg, tmp_path / "twin", command="test", progress=False)
    assert set(results) == {"wbc fk/fk (full)", "wbc learned/learned (full)", "wbc mocap/mocap (full)",
                            "wbc learned/learned (no replan)"}
    for r in results.values():
        assert r["n"] == 2 and r["n_fell"] == 0
    # the twin's hidden deviations are visible to analytical FK; the MOCAP oracle measures the true palm
    assert results["wbc mocap/mocap (full)"]["translation_cm"]["mean"] < results["wbc fk/fk (full)"]["translation_cm"]["mean"]
    report = (tmp_path / "twin" / "report.md").read_text()
    assert "paper Table 4" in report and "4.67 ± 1.30" in report and "5.17 ± 2.21" in report
    targets = json.loads((tmp_path / "twin" / "results.json").read_text())["targets"]
    assert [t["target"].split(" ")[0] for t in targets] == ["learned/learned", "learned/learned"]
    assert (tmp_path / "twin" / "cdf_translation_estimators.png").stat().st_size > 10_000


def test_twin_bench_refuses_missing_models_and_sets_without_the_twin(tmp_path):
    with pytest.raises(InvalidInputError, match="fk_left.pt"):
        ReachBenchConfig(robot="twin-a", estimators=("learned/fk",), models=str(tmp_path))
    with pytest.raises(InvalidInputError, match="--models"):
        ReachBenchConfig(robot="twin-a", estimators=("fk/learned",))
    with pytest.raises(InvalidInputError, match="digital twin"):
        ReachBenchConfig(estimators=("fk/learned",))
    with pytest.raises(InvalidInputError, match="unknown twin"):
        ReachBenchConfig(robot="twin-z", estimators=("fk/fk",))


def test_nominal_bench_runs_with_leg_odometry_on_request():
    from hero.bench.reach import _group_name, _job

    cfg = ReachBenchConfig(controllers=("policy", "wbc"), ablations=("full",), estimators=("fk/fk",))
    assert cfg.groups() == [("policy", "full", "fk/fk"), ("wbc", "full", "fk/fk")]
    assert _group_name(cfg, "policy", "full", "fk/fk") == "policy fk/fk (full)"
    assert _group_name(ReachBenchConfig(), "wbc", "full", "sim") == "wbc (full)"
    assert callable(_job)


def test_twin_ablations_run_with_the_chosen_estimator_sets():
    cfg = ReachBenchConfig(controllers=("wbc",), robot="twin-a", estimators=("fk/fk", "mocap/mocap"),
                           ablations=("full", "quiet_replan"), ablate_with=("mocap/mocap",))
    assert cfg.groups() == [("wbc", "full", "fk/fk"), ("wbc", "full", "mocap/mocap"), ("wbc", "quiet_replan", "mocap/mocap")]
    # by default the ablations run with η / ξ, so a twin run without them has the full loop only
    plain = ReachBenchConfig(controllers=("wbc",), robot="twin-a", estimators=("fk/fk",), ablations=("full", "no_replan"))
    assert plain.groups() == [("wbc", "full", "fk/fk")]
    with pytest.raises(InvalidInputError, match="ablate-with"):
        ReachBenchConfig(robot="twin-a", estimators=("fk/fk",), ablate_with=("mocap/mocap",))


def test_twin_estimator_sets_pair_any_ee_estimate_with_any_odometry(tmp_path):
    from hero.bench.reach import ESTIMATOR_SETS
    from hero.tasks.reach import EE_ESTIMATORS, ODOMETRIES

    assert all(ee in EE_ESTIMATORS and odo in ODOMETRIES for ee, odo in ESTIMATOR_SETS.values())
    # the mixed pairs that split a set's error between its palm estimate and its odometry
    assert ESTIMATOR_SETS["learned/mocap"] == ("learned", "mocap")
    assert ESTIMATOR_SETS["mocap/learned_legs_imu"] == ("mocap", "learned_legs_imu")
    with pytest.raises(InvalidInputError, match="odometry_legs_imu_left.pt"):
        ReachBenchConfig(robot="twin-a", estimators=("mocap/learned_legs_imu",), models=str(tmp_path))
    with pytest.raises(InvalidInputError, match="estimators must be among"):
        ReachBenchConfig(robot="twin-a", estimators=("mocap/imu",))
