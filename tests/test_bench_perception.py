"""`hero bench perception` on one language table: judged queries, refusals, the table, the report, resuming, and the
oracle labelled privileged."""

import json

from hero.cli.main import main


def test_bench_perception_judges_queries_refusals_and_the_table(tmp_path):
    out = tmp_path / "bp"
    args = ["bench", "perception", "--scenes", "lang_coke_can", "--seeds", "1", "--seed", "500", "--out", str(out)]
    assert main(args) == 0
    res = json.loads((out / "results.json").read_text())
    assert res["perception"] == "embedded" and not res["privileged"] and res["seeds"] == [500, 500]
    assert res["queries"] == 4 and res["chosen"] == {"k": 3, "n": 3} and res["mask_iou_median"] >= 0.8
    assert res["absent"]["n"] == 19 and res["absent"]["k"] == 19  # everything outside the catalogue, and a kettle
    assert res["table"]["fitted"] == 1 and res["table"]["height_error_max_m"] <= 0.01
    assert res["perception_median_s"] > 0 and res["command"]
    rows = (out / "trials.jsonl").read_text().splitlines()
    row = json.loads(rows[0])
    assert len(rows) == 1 and row["key"] == "lang_coke_can/-/500" and row["target"] == "coke_can"
    assert [q["kind"] for q in row["queries"]] == ["paraphrase"] * 3 + ["held_out"]
    assert "what a real G1 has" in (out / "report.md").read_text()
    assert main(args) == 0  # a rerun resumes: nothing left to do, the same trials
    assert (out / "trials.jsonl").read_text().splitlines() == rows
    assert main(["bench", "perception", "--scenes", "moon", "--out", str(out)]) == 2


def test_bench_perception_labels_the_oracle_privileged_and_probes_the_grasp(tmp_path):
    out = tmp_path / "oracle"
    assert (
        main(
            [
                "bench",
                "perception",
                "--scenes",
                "apple_pair_red",
                "--seeds",
                "1",
                "--seed",
                "500",
                "--perception",
                "oracle",
                "--probe",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    res = json.loads((out / "results.json").read_text())
    assert res["privileged"] and res["chosen"] == {"k": 1, "n": 1} and res["absent"]["k"] == res["absent"]["n"]
    assert res["probe_lifted"]["n"] == 1
    assert "privileged" in (out / "report.md").read_text()
