"""MOCAP collection on the twin: chunked, resumable, documented format; and `hero bench fk` on it (quick)."""

import json
import os

import numpy as np
import pytest

from hero.bench.fk import METHODS, FkBenchConfig, run_fk_bench
from hero.cli.main import main
from hero.errors import InvalidInputError
from hero.estimation.learned import ModelConfig, checkpoint_name, train_model
from hero.tasks.collect import CollectConfig, chunk_path, load_dataset, run_collect

CFG = CollectConfig(hours=10.0 / 3600, chunk_seconds=5.0, train_fraction=0.5)


@pytest.fixture(scope="module")
def collection(tmp_path_factory):
    out = tmp_path_factory.mktemp("collect")
    run_collect(CFG, out, command="test")
    return out


def test_collection_format_and_split(collection):
    meta = json.loads((collection / "metadata.json").read_text())
    assert meta["format"] == "hero-mocap-1" and meta["n_chunks"] == 2 and meta["n_train_chunks"] == 1
    ds = load_dataset(collection)
    a = ds.arrays
    assert len(ds) == 2 * 250 and a["q"].shape == (500, 29) and a["T_room_palm"].shape == (500, 2, 4, 4)
    assert ds.split("train").max() < ds.split("val").min()  # first part trains, last part validates
    assert a["mocap_rmse"].max() < 0.0015
    # encoders are the twin's, not the simulator's links: analytical FK misses the MOCAP palm by millimetres
    from hero.estimation.learned import FkData

    d = FkData(ds, ModelConfig(kind="fk", side="right"))
    assert np.linalg.norm(d.T_fk[:, :3, 3] - d.T_true[:, :3, 3], axis=1).mean() > 0.003


def test_resume_rewrites_only_missing_chunks(collection):
    t0 = os.path.getmtime(chunk_path(collection, 0))
    before = np.load(chunk_path(collection, 1))["q"]
    chunk_path(collection, 1).unlink()
    run_collect(CFG, collection)
    assert os.path.getmtime(chunk_path(collection, 0)) == t0
    np.testing.assert_array_equal(np.load(chunk_path(collection, 1))["q"], before)  # chunks are deterministic
    with pytest.raises(InvalidInputError, match="another configuration"):
        run_collect(CollectConfig(hours=CFG.hours, chunk_seconds=5.0, robot="twin-b"), collection)


def test_bench_fk_quick(collection, tmp_path):
    ds = load_dataset(collection)
    models = tmp_path / "models"
    for kind, sides in (("fk", ("left", "right")), ("odometry", ("left",))):
        for side in sides:
            for residual in (True, False):
                cfg = ModelConfig(kind=kind, side=side, residual=residual, hidden=16, epochs=1, pairs_per_epoch=500)
                train_model(ds, cfg).save(models / f"{checkpoint_name(kind, side, residual)}.pt")
    cfg = FkBenchConfig(val_pairs=300, calib_samples=100, calib_iterations=3, timing_calls=50, val_stride=8)
    r = run_fk_bench(collection, models, tmp_path / "bench", cfg, command="test")
    assert r["missing_checkpoints"] == []
    assert r["rows"]["analytical"]["ee_cm"] > 0.3  # the twin's gap is visible
    assert all(r["rows"][m]["ee_cm"] is not None and r["rows"][m]["odom_cm"] is not None for m in METHODS)
    assert all(r["rows"][m]["odom_start_cm"] is not None for m in METHODS)  # pairs from a standing start
    assert "eta_ms" in r["timing_ms"] and "xi_ms" in r["timing_ms"]
    # against the simulator's truth from standing, with the tilt part no larger than the whole rotation error
    ana = r["rows"]["analytical"]
    assert 0 < ana["odom_start_truth_tilt_deg"] <= ana["odom_start_truth_deg"] + 1e-9
    report = (tmp_path / "bench" / "report.md").read_text()
    assert "Kinematic calibration" in report and "1.30 / 6.03" in report
    assert (tmp_path / "bench" / "errors_cdf.png").stat().st_size > 0


def test_cli_refuses_bad_input(tmp_path, capsys):
    assert main(["collect", "--hours", "0", "--out", str(tmp_path / "c")]) == 2
    assert main(["bench", "fk", "--data", str(tmp_path / "none"), "--out", str(tmp_path / "b")]) == 2
    assert main(["train", "fk", "--data", str(tmp_path / "none"), "--out", str(tmp_path / "t")]) == 2
    assert "no metadata.json" in capsys.readouterr().err


def test_tilt_errors_separate_tipping_the_vertical_from_yaw():
    from hero.bench.fk import tilt_errors
    from hero.geometry import make_pose, matrix_from_rotvec

    T_true = np.stack([np.eye(4)] * 3)
    R_world_frame = matrix_from_rotvec([0.0, 0.3, 0.0])  # the true end frame, pitched
    frames = np.stack([make_pose(R_world_frame, np.zeros(3))] * 3)
    T_est = np.stack(
        [
            make_pose(matrix_from_rotvec(v), np.zeros(3))
            for v in (
                R_world_frame.T @ [0, 0, 0.02],  # about the world's vertical, seen in the frame: pure yaw
                [0.0, 0.01, 0.0],  # about the frame's y axis, which is horizontal: pure tilt
                [0.0, 0.0, 0.0],
            )
        ]
    )
    np.testing.assert_allclose(tilt_errors(T_est, T_true, frames), [0.0, 0.01, 0.0], atol=1e-6)
