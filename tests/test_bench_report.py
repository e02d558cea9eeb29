"""Tests of hero.bench.report and hero.bench.paper_numbers: the Markdown reach table and JSON output."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest

from hero.bench.metrics import EpisodeLog, Window, aggregate, episode_metrics
from hero.bench.paper_numbers import PAPER_TABLE2_SIM, PAPER_TABLE5_ABLATION
from hero.bench.report import reach_table_markdown, to_jsonable, write_json
from hero.robot.g1 import Hand


def _agg(trans_list, n_expected=None, fell_last=False):
    t = np.arange(0.0, 8.0, 0.02)
    eps = []
    for i, x in enumerate(trans_list):
        log = EpisodeLog(
            t,
            np.full(t.size, x),
            np.full(t.size, np.deg2rad(8.0)),
            np.full(t.size, 0.15),
            fell=fell_last and i == len(trans_list) - 1,
        )
        eps.append(episode_metrics(log, (2.0, 4.0), Window.final(8.0)))
    return aggregate(eps, n_expected=n_expected)


def test_paper_numbers_match_table2_and_table5():
    assert PAPER_TABLE2_SIM["HERO"]["translation_cm"] == (2.48, 1.15)
    assert PAPER_TABLE2_SIM["HERO"]["rotation_deg"] == (11.23, 3.97)
    assert PAPER_TABLE2_SIM["HERO"]["joint_rad"] == (0.17, 0.03)
    assert PAPER_TABLE2_SIM["SONIC"]["joint_rad"] is None
    assert PAPER_TABLE2_SIM["FALCON"]["translation_cm"] == (13.57, 4.41)
    assert PAPER_TABLE5_ABLATION["w/o Replan"]["translation_cm"] == (5.17, 2.21)
    with pytest.raises(TypeError):
        PAPER_TABLE2_SIM["HERO"] = {}  # read-only


def test_table_contains_our_numbers_and_paper_rows():
    res = {"HERO (ours)": _agg([0.01, 0.02, 0.03, 0.04]), "w/o replan": _agg([0.05, 0.06])}
    md = reach_table_markdown(res, PAPER_TABLE2_SIM)
    lines = md.splitlines()
    assert lines[0].startswith("| source | method | trans. (cm)")
    assert set(lines[1]) <= {"|", "-"}
    ncols = lines[0].count("|")
    rows = [ln for ln in lines if ln.startswith("| ours") or ln.startswith("| paper")]
    assert len(rows) == 2 + 4
    assert all(r.count("|") == ncols for r in rows)
    ours = next(r for r in rows if "HERO (ours)" in r)
    assert "2.50 ± 1.12" in ours  # mean ± population std of 1, 2, 3, 4 cm
    assert "8.00 ± 0.00" in ours
    assert "0.150 ± 0.000" in ours
    assert "2.50/" in ours  # p50
    assert "100.0 % [" in ours and "(4/4)" in ours  # S7.5 with CI and counts
    assert "| 4/4 |" in ours
    assert "| 2.50 / 8.00 | 2.50 / 8.00 |" in ours  # fail-free and open-loop hold means
    hero = next(r for r in rows if r.startswith("| paper") and "| HERO |" in r)
    assert "2.48 ± 1.15" in hero and "11.23 ± 3.97" in hero and "0.17 ± 0.03" in hero
    sonic = next(r for r in rows if "| SONIC |" in r)
    assert "4.10 ± 2.12" in sonic and "16.65 ± 9.27" in sonic and "| – |" in sonic
    for name in ("AMO", "FALCON"):
        assert any(f"| {name} |" in r for r in rows)
    assert "8.29 ± 3.82" in md and "13.57 ± 4.41" in md and "19.33 ± 5.30" in md


def test_paired_paper_row_stands_under_ours():
    res = {"policy (full)": _agg([0.01, 0.02]), "wbc (full)": _agg([0.001])}
    rows = [
        ln
        for ln in reach_table_markdown(res, PAPER_TABLE2_SIM, pair={"policy (full)": "HERO"}).splitlines()
        if ln.startswith("| ours") or ln.startswith("| paper")
    ]
    assert "policy (full)" in rows[0] and "| HERO |" in rows[1] and "wbc (full)" in rows[2]
    assert sum("| HERO |" in r for r in rows) == 1 and len(rows) == 2 + 4


def test_missed_targets_and_falls_are_visible():
    md = reach_table_markdown({"HERO": _agg([0.01, 0.02, 0.03], n_expected=180, fell_last=True)}, {})
    row = next(ln for ln in md.splitlines() if ln.startswith("| ours"))
    assert "3/180 (**177 missing**)" in row
    assert "| 1/3 / 1/3 |" in row  # failed targets of the closed and the open-loop run
    assert "| 2.00 ± 0.82 |" in row and "| 1.50 / 8.00 |" in row  # every target; the fail-free ones apart
    assert "(2/180)" in row  # S7.5 counts the missing targets as failures
    assert "Missed targets: HERO: 177." in md


def test_empty_results_render_dashes():
    md = reach_table_markdown({"none": aggregate([])}, PAPER_TABLE5_ABLATION, paper_label="paper Tab. 5")
    row = next(ln for ln in md.splitlines() if ln.startswith("| ours"))
    assert row.count("–") >= 8
    assert "| paper Tab. 5 | w/o Goal Adj. | 2.71 ± 0.87 | 9.38 ± 2.72 | 0.20 ± 0.03 |" in md


@dataclass(frozen=True)
class _Thing:
    a: np.ndarray
    hand: Hand


def test_write_json_handles_numpy_and_friends(tmp_path):
    obj = {
        "f": np.float32(1.5),
        "i": np.int64(3),
        "b": np.bool_(True),
        "arr": np.arange(3),
        "nan": float("nan"),
        "inf": np.inf,
        "hand": Hand.LEFT,
        "tuple": (1, 2),
        "dc": _Thing(np.eye(2), Hand.RIGHT),
        Hand.RIGHT: "key",
        "path": tmp_path,
    }
    p = write_json(tmp_path / "sub" / "out.json", obj)
    data = json.loads(p.read_text())
    assert data["f"] == 1.5 and data["i"] == 3 and data["b"] is True
    assert data["arr"] == [0, 1, 2] and data["nan"] is None and data["inf"] is None
    assert data["hand"] == "left" and data["tuple"] == [1, 2]
    assert data["dc"] == {"a": [[1.0, 0.0], [0.0, 1.0]], "hand": "right"}
    assert data["right"] == "key" and data["path"] == str(tmp_path)
    assert "NaN" not in p.read_text()
    assert list((tmp_path / "sub").iterdir()) == [p]  # no temporary file left behind


def test_write_json_round_trips_aggregate(tmp_path):
    agg = _agg([0.01, 0.02])
    data = json.loads(write_json(tmp_path / "a.json", agg).read_text())
    assert data["translation_cm"]["mean"] == pytest.approx(1.5)
    assert data["S5"]["ci95"] == pytest.approx(agg["S5"]["ci95"])


def test_to_jsonable_rejects_unknown_types():
    with pytest.raises(TypeError):
        to_jsonable(object())
