"""`hero bench reach`: the authors' protocol end to end (--quick), target selection, how a row pairs the open-loop
hold with the closed loop, the configuration, and the twin's Tables 4 and 5."""

from __future__ import annotations

import json

import pytest

from hero.bench.protocol import HERO_BENCH_V1
from hero.bench.reach import ReachBenchConfig, reach_targets
from hero.cli.main import main
from hero.errors import InvalidInputError


@pytest.mark.slow
def test_quick_bench_reach_runs_reports_and_resumes(tmp_path, capsys):
    out = tmp_path / "bq"
    argv = ["bench", "reach", "--quick", "--controllers", "wbc", "--out", str(out)]
    assert main(argv) == 0
    report = (out / "report.md").read_text()
    assert "wbc fk/fk (full)" in report and "2.48 ± 1.15" in report  # ours beside the paper's Table 2
    assert "hero_bench_v1" in report and "20260906" in report
    results = json.loads((out / "results.json").read_text())["results"]["wbc fk/fk (full)"]
    assert results["n"] == 6 and results["n_fell"] == 0 and results["n_missing"] == 0
    # the whole-body controller reaches the benchmark's targets to about a centimetre with what the robot sees
    assert results["translation_cm"]["mean"] < 1.5
    assert results["C3"]["k"] == 6 and results["S5"]["n"] == 6
    # S7.5 / S5 come from the run without replanning: its hold window is the row's open-loop column
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(records) == 12 and {r["ablation"] for r in records} == {"full", "no_replan"}
    open_hold = [100 * r["metrics"]["hold"][0] for r in records if r["ablation"] == "no_replan"]
    assert results["hold"]["translation_cm"]["mean"] == pytest.approx(sum(open_hold) / 6)
    # every episode ran to 7 s after its first reach ended (the closed loop's padded end)
    for r in records:
        assert r["duration_s"] == pytest.approx(r["reach_end_s"] + 7.0, abs=0.03)
    for name in ("cdf_translation_controllers.png", "cdf_rotation_controllers.png", "error_vs_time_controllers.png"):
        assert (out / name).stat().st_size > 10_000
    # a rerun finds every episode recorded and runs nothing new
    assert main(argv) == 0
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 12


def test_benchmark_targets_are_the_first_accepted_candidates():
    from hero.bench.targets import candidate_pool

    cfg = ReachBenchConfig(per_height=4)
    targets, info = reach_targets(cfg)
    assert len(targets) == 12
    for h in info["heights"]:
        assert h["accepted"] == {"left": 2, "right": 2}
    pool = {c.name: c for c in candidate_pool(cfg.protocol)}
    checked = info["candidates_checked"]
    rejected = info["candidates_rejected"]
    assert checked == 12 + rejected  # the selection stops once every (height, hand) is full
    for t in targets:
        c = pool[t.name]
        assert t.T_heading_palm.tobytes() == c.T_heading_palm.tobytes() and t.base_drop == c.base_drop
        assert (t.position[1] > 0) == (t.hand.value == "left")
    # the IK's pelvis ends near the target's sampled height (it is pulled there, as in the authors' generator)
    assert info["pelvis_height_offset_cm_mean_abs"] < 1.0


def test_rows_pair_the_open_loop_hold_with_the_closed_loop():
    from dataclasses import replace

    from hero.bench.reach import _key, group_name, protocol_results
    from hero.bench.targets import candidate_pool

    cfg = ReachBenchConfig(
        controllers=("wbc",),
        ablations=("full", "no_goal_adjust"),
        estimators=("fk/fk", "fk/truth"),
        tables=("visual", "solid"),
        per_height=2,
        table_heights=(0.74,),
    )
    targets = [replace(t, index=i) for i, t in enumerate(candidate_pool(cfg.protocol)[:2])]

    def rec(c, a, e, m, t, hold, final, fell=False):
        return {
            "key": _key(c, a, e, m, t),
            "controller": c,
            "ablation": a,
            "estimators": e,
            "table": m,
            "target": t.name,
            "metrics": {"hold": [hold, 0.1, 0.1], "final": [final, 0.1, 0.1], "fell": fell, "hold_fell": False},
        }

    records = []
    for c, a, e, m in cfg.run_groups():
        for t in targets:
            # the open loop misses S5 (6 cm) on the first target; the closed loop meets C3 everywhere but on a fall
            hold = 0.06 if (a == "no_replan" and t.index == 0) else 0.01
            records.append(rec(c, a, e, m, t, hold, 0.005, fell=(a == "no_goal_adjust" and t.index == 1)))
    assert ("wbc", "no_replan", "fk/fk", "visual") in cfg.run_groups()
    assert ("wbc", "no_replan", "fk/fk", "visual") not in cfg.groups()
    res = protocol_results(cfg, records, targets)
    full = res["wbc fk/fk (full)"]
    assert full["S7.5"]["k"] == 2 and full["S5"]["k"] == 1 and full["C3"]["k"] == 2
    assert full["hold"]["translation_cm"]["mean"] == pytest.approx(3.5)
    assert res["wbc fk/fk (no goal adjust)"]["C3"]["k"] == 1 and res["wbc fk/fk (no goal adjust)"]["n_fell"] == 1
    assert "wbc fk/truth (full) — privileged" in res and "wbc fk/fk (full, solid table)" in res
    name = group_name(cfg, ("wbc", "full", "mocap/mocap", "solid"))
    assert name == "wbc mocap/mocap (full, solid table) — privileged"


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(controllers=("mpc",)),
        dict(ablations=("none",)),
        dict(per_height=3),
        dict(per_height=102),
        dict(workers=0),
        dict(tables=("glass",)),
        dict(tables=("visual", "visual")),
        dict(table_heights=(2.0,)),
    ],
)
def test_bench_config_validation(kwargs):
    with pytest.raises(InvalidInputError):
        ReachBenchConfig(**kwargs)


@pytest.fixture(scope="module")
def twin_models(tmp_path_factory):
    """Tiny η (both palms) and the default ξ (left leg, both legs' encoders and the IMU) trained for one epoch on 10 s
    of MOCAP data from twin-a."""
    from hero.estimation.learned import ModelConfig, checkpoint_name, train_model
    from hero.tasks.collect import CollectConfig, load_dataset, run_collect

    data = tmp_path_factory.mktemp("twin_data")
    run_collect(CollectConfig(hours=10.0 / 3600, chunk_seconds=5.0, train_fraction=0.5), data, command="test")
    ds = load_dataset(data)
    models = tmp_path_factory.mktemp("twin_models")
    for kind, side in (("fk", "left"), ("fk", "right"), ("odometry", "left")):
        extra = {"imu": True, "both_legs": True} if kind == "odometry" else {}
        cfg = ModelConfig(kind=kind, side=side, hidden=16, epochs=1, pairs_per_epoch=500, **extra)
        train_model(ds, cfg).save(models / f"{checkpoint_name(kind, side, True, **extra)}.pt")
    return models


@pytest.mark.slow
def test_twin_bench_reports_tables_4_and_5_and_its_targets(twin_models, tmp_path):
    from hero.bench.reach import run_reach_bench

    cfg = ReachBenchConfig(
        controllers=("wbc",),
        ablations=("full", "no_replan"),
        per_height=2,
        table_heights=(0.74,),
        robot="twin-a",
        estimators=("fk/fk", "learned/learned", "mocap/mocap"),
        models=str(twin_models),
        workers=2,
    )
    assert len(cfg.groups()) == 4  # the ablation runs with the learned estimators only
    results = run_reach_bench(cfg, tmp_path / "twin", command="test", progress=False)
    assert set(results) == {
        "wbc fk/fk (full)",
        "wbc learned/learned (full)",
        "wbc mocap/mocap (full) — privileged",
        "wbc learned/learned (no replan)",
    }
    for r in results.values():
        assert r["n"] == 2 and r["n_fell"] == 0
    # the twin's hidden deviations are visible to analytical FK; the MOCAP oracle measures the true palm
    assert (
        results["wbc mocap/mocap (full) — privileged"]["translation_cm"]["mean"]
        < results["wbc fk/fk (full)"]["translation_cm"]["mean"]
    )
    report = (tmp_path / "twin" / "report.md").read_text()
    assert "paper Table 4" in report and "4.67 ± 1.30" in report and "5.17 ± 2.21" in report
    targets = json.loads((tmp_path / "twin" / "results.json").read_text())["targets"]
    assert [t["target"].split(" ≤")[0].split(" within")[0] for t in targets] == ["learned/ξ both legs + IMU (ours)"] * 2
    assert (tmp_path / "twin" / "cdf_translation_estimators.png").stat().st_size > 10_000


def test_twin_bench_refuses_missing_models_and_sets_without_the_twin(tmp_path):
    with pytest.raises(InvalidInputError, match="fk_left.pt"):
        ReachBenchConfig(robot="twin-a", estimators=("learned/fk",), models=str(tmp_path))
    with pytest.raises(InvalidInputError, match="--models"):
        ReachBenchConfig(robot="twin-a", estimators=("fk/learned",))
    with pytest.raises(InvalidInputError, match="unknown twin"):
        ReachBenchConfig(robot="twin-z", estimators=("fk/fk",))


def test_the_policy_runs_the_full_loop_beside_wbc_with_the_robots_own_estimates():
    from hero.bench.reach import group_name

    cfg = ReachBenchConfig(controllers=("policy", "wbc"), ablations=("full", "no_replan"), estimators=("fk/fk",))
    # the ablations run for the first controller; every row is scored with its open loop beside it
    assert cfg.groups() == [
        ("policy", "full", "fk/fk", "visual"),
        ("policy", "no_replan", "fk/fk", "visual"),
        ("wbc", "full", "fk/fk", "visual"),
    ]
    assert ("wbc", "no_replan", "fk/fk", "visual") in cfg.run_groups()
    assert group_name(cfg, ("policy", "full", "fk/fk", "visual")) == "policy fk/fk (full)"
    assert group_name(cfg, ("wbc", "full", "fk/truth", "solid")).endswith("— privileged")


def test_twin_ablations_run_with_the_chosen_estimator_sets():
    cfg = ReachBenchConfig(
        controllers=("wbc",),
        robot="twin-a",
        estimators=("fk/fk", "mocap/mocap"),
        ablations=("full", "paper_replan"),
        ablate_with=("mocap/mocap",),
    )
    assert cfg.groups() == [
        ("wbc", "full", "fk/fk", "visual"),
        ("wbc", "full", "mocap/mocap", "visual"),
        ("wbc", "paper_replan", "mocap/mocap", "visual"),
    ]
    # by default the ablations run with η / ξ, so a twin run without them has the full loop only
    plain = ReachBenchConfig(
        controllers=("wbc",), robot="twin-a", estimators=("fk/fk",), ablations=("full", "no_replan")
    )
    assert plain.groups() == [("wbc", "full", "fk/fk", "visual")]
    with pytest.raises(InvalidInputError, match="ablate-with"):
        ReachBenchConfig(robot="twin-a", estimators=("fk/fk",), ablate_with=("mocap/mocap",))


def test_twin_estimator_sets_pair_any_ee_estimate_with_any_odometry(tmp_path):
    from hero.bench.reach import ESTIMATOR_SETS
    from hero.tasks.reach import EE_ESTIMATORS, ODOMETRIES

    assert all(ee in EE_ESTIMATORS and odo in ODOMETRIES for ee, odo in ESTIMATOR_SETS.values())
    # the mixed pairs that split a set's error between its palm estimate and its odometry
    assert ESTIMATOR_SETS["learned/mocap"] == ("learned", "mocap")
    assert ESTIMATOR_SETS["mocap/learned_legs"] == ("mocap", "learned_legs")
    with pytest.raises(InvalidInputError, match="odometry_legs_left.pt"):
        ReachBenchConfig(robot="twin-a", estimators=("mocap/learned_legs",), models=str(tmp_path))
    with pytest.raises(InvalidInputError, match="estimators must be among"):
        ReachBenchConfig(robot="twin-a", estimators=("mocap/imu",))


@pytest.mark.slow
def test_an_episode_uses_the_targets_base_and_logs_what_the_fail_rule_needs():
    import numpy as np

    from hero.bench.reach import judge_protocol
    from hero.kinematics.ik import BaseTarget
    from hero.robot.g1 import Hand
    from hero.tasks.reach import ReachConfig, ReachEpisode

    base = BaseTarget(pelvis_height=0.68, pelvis_pitch=0.15, waist_pitch=0.25)
    cfg = ReachConfig(
        hand=Hand.RIGHT,
        position=(0.40, -0.22, 0.80),
        rpy=(0.0, -0.1, 0.2),
        table_height=0.74,
        table_edge_x=0.30,
        base=base,
        table_collides=False,
        stop_after_fall=False,
        run_after_reach=1.0,
    )
    log = ReachEpisode(cfg).run()
    assert log.time[-1] == pytest.approx(log.reach_end_time + 1.0, abs=0.03)
    # the first plan's pelvis: where the robot stood at the start, then at the base it was pulled to
    assert np.linalg.norm(log.reference_pelvis_world[0] - log.pelvis_world[0]) < 0.01
    assert log.reference_pelvis_world[-1][2] == pytest.approx(0.68, abs=0.01)
    assert abs(log.pelvis_world[-1][2] - 0.68) < 0.02  # the tracked pelvis followed
    assert log.arm_joint_error.shape == log.time.shape and log.arm_joint_error[-1] < 0.05
    m, first_fail = judge_protocol(log)
    assert not m.fell and first_fail == {"fall": None, "anchor_xy": None}


def test_an_episode_that_cannot_start_is_recorded_with_its_error(monkeypatch):
    from dataclasses import replace

    import hero.bench.reach as br
    from hero.bench.targets import candidate_pool
    from hero.errors import PlanningError, UnreachableTargetError

    target = replace(candidate_pool()[0], index=0)
    calls = []

    class Failing:
        def __init__(self, cfg):
            calls.append(cfg)

        def run(self):
            raise PlanningError("no verified reference within the OMPL time budget")

    monkeypatch.setattr(br, "ReachEpisode", Failing)
    rec = br._job("wbc", "full", "fk/fk", "visual", target, HERO_BENCH_V1)
    # the planner's budget counts collision checks, not seconds: the same failure would repeat, so it is not retried
    assert len(calls) == 1 and rec["error"].startswith("PlanningError")
    # the episode it would have run: the target's base, the visual table, 7 s past the reach, no stop after a fall
    cfg = calls[0]
    assert cfg.base.pelvis_height == pytest.approx(HERO_BENCH_V1.standing_root_z - target.base_drop)
    assert not cfg.table_collides and cfg.run_after_reach == 7.0 and not cfg.stop_after_fall

    class Unreachable(Failing):
        def run(self):
            raise UnreachableTargetError("far", 0.1, 0.1)

    calls.clear()
    monkeypatch.setattr(br, "ReachEpisode", Unreachable)
    rec = br._job("wbc", "full", "fk/fk", "visual", target, HERO_BENCH_V1)
    assert len(calls) == 1 and rec["error"].startswith("UnreachableTargetError")
