"""`hero bench perception` on one scene: judged trials, refusal, timing, report files."""

import json

import numpy as np

from hero.cli.main import main


def test_bench_perception_judges_detection_grasp_and_refusal(tmp_path, capsys):
    out = tmp_path / "bp"
    assert main(["bench", "perception", "--scenes", "apple_pair_red", "--seeds", "2", "--probe", "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())
    assert res["trials"] == 2 and res["detected"] == 2 and res["grasp_on_target"] == 2 and res["nonsense_refused"] == 2
    assert 0 < res["perception_median_s"] < 5 and "command" in res
    rows = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert [r["seed"] for r in rows] == [0, 1] and all(r["outcome"] == "ok" and r["target"] == "red_apple" for r in rows)
    report = (out / "report.md").read_text()
    assert "hand probe lifted" in report and f"| apple_pair_red | 2 | 2 | 2 | 2 | – | {res['probe_lifted']} |" in report
    assert all(isinstance(r["probe_lifted"], bool) and np.isfinite(r["probe_rise_m"]) for r in rows)
    assert main(["bench", "perception", "--scenes", "moon", "--out", str(out)]) == 2
