"""The viewer benchmark: it runs the three reaches and reports each one's update rate; the headless-browser
helper finds Chromium and refuses clearly without one."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from hero.deploy.viewer_bench import (
    TARGET_HZ,
    HeadlessClient,
    ViewBenchConfig,
    find_chromium,
    report_markdown,
    run_view_bench,
)
from hero.errors import HeroError, InvalidInputError


def test_config_ranges():
    with pytest.raises(InvalidInputError, match="seconds"):
        ViewBenchConfig(seconds=0.5)
    with pytest.raises(InvalidInputError, match="max rate"):
        ViewBenchConfig(max_rate_hz=0.0)


def test_find_chromium_prefers_the_environment_and_skips_what_cannot_run(monkeypatch, tmp_path):
    fake = tmp_path / "chromium"
    fake.write_text("#!/bin/sh\n")
    monkeypatch.setenv("HERO_CHROMIUM", str(fake))
    assert find_chromium() != str(fake)  # not executable
    os.chmod(fake, 0o755)
    assert find_chromium() == str(fake)


def test_no_chromium_is_a_clear_error(monkeypatch, tmp_path, capsys):
    pytest.importorskip("playwright.sync_api")
    from hero.cli.main import EXIT_BAD_INPUT, main

    monkeypatch.setattr("hero.deploy.viewer_bench.find_chromium", lambda: None)
    with pytest.raises(HeroError, match="apt-get install chromium"):
        HeadlessClient("http://127.0.0.1:1")
    assert main(["bench", "view", "--out", str(tmp_path / "b")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "no Chromium found" in err and "--no-browser" in err and "Traceback" not in err
    assert not (tmp_path / "b").exists()  # refused before any reach ran


@pytest.mark.slow
def test_bench_reports_the_rate_of_each_reach(tmp_path):
    res = run_view_bench(ViewBenchConfig(seconds=1.0, browser=False), tmp_path, command="hero bench view")
    runs = res["runs"]
    assert set(runs) == {"no_viewer", "viewer_unpaced", "viewer_real_time"}
    assert all(r["control_steps"] == 50 for r in runs.values())
    for name in ("viewer_unpaced", "viewer_real_time"):
        r = runs[name]
        assert 3 <= r["updates"] <= 51 and np.isfinite(r["median_hz"]) and r["p10_hz"] <= r["median_hz"] * 1.0001
        assert r["meets_target"] == (r["median_hz"] >= TARGET_HZ)
    # real time: one simulated second takes about a second of wall time
    assert runs["viewer_real_time"]["wall_s"] >= 0.9
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["runs"]["viewer_unpaced"]["updates"] == runs["viewer_unpaced"]["updates"]
    report = (tmp_path / "report.md").read_text()
    assert "viewer_real_time" in report and "hero bench view" in report


def test_report_marks_a_missed_target():
    res = {
        "config": {"seconds": 8.0},
        "machine": {"cpus": 2},
        "target_hz": 30.0,
        "browser": True,
        "command": "",
        "runs": {
            "no_viewer": {"wall_s": 1.0, "steps_per_s": 400.0},
            "viewer_unpaced": {
                "wall_s": 2.0,
                "steps_per_s": 200.0,
                "updates": 40,
                "median_hz": 20.0,
                "p10_hz": 10.0,
                "mean_hz": 20.0,
                "meets_target": False,
            },
        },
    }
    md = report_markdown(res)
    assert "| viewer_unpaced | 2.00 | 200 | 40 | 20.0 | 10.0 | 20.0 | no |" in md
    assert "| no_viewer | 1.00 | 400 | – |" in md
