"""`hero workspace` on a coarse grid writes its table beside the paper's, JSON, voxels and plots; `hero bench
workspace` compares the batched solver with the mink reference on a small sample."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hero.bench.paper_numbers import PAPER_TABLE7_WORKSPACE_M3
from hero.bench.workspace import MinkReference
from hero.cli.main import EXIT_BAD_INPUT, main
from hero.kinematics.batched_ik import BatchedIK
from hero.robot.g1 import Hand


def test_workspace_command_coarse_grid(tmp_path, capsys):
    out = tmp_path / "ws"
    assert main(["workspace", "--resolution", "0.1", "--out", str(out)]) == 0
    for name in ("report.md", "results.json", "voxels.npz", "slices.png", "view3d.png"):
        assert (out / name).stat().st_size > 0, name
    res = json.loads((out / "results.json").read_text())
    assert res["command"].startswith("hero ")  # sys.argv of the process (pytest here)
    assert res["paper_table7_m3"]["arms_waist"]["both"] == PAPER_TABLE7_WORKSPACE_M3["arms_waist"]["both"]
    assert res["volumes_m3"]["arms_waist"]["both"] > res["volumes_m3"]["arms_only"]["both"] > 0
    vox = np.load(out / "voxels.npz")
    assert vox["left_arms_waist"].shape == (len(vox["x"]), len(vox["y"]), len(vox["z"]))
    assert vox["left_arms_waist"].sum() * 0.1**3 == pytest.approx(res["volumes_m3"]["arms_waist"]["single_left"])
    md = (out / "report.md").read_text()
    assert "| Arms-only (14 DoFs) |" in md and "0.523" in md and "0.166" in md
    assert "report.md" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["workspace", "--resolution", "0"], "resolution"),
        (["workspace", "--tolerance", "-1"], "position_tolerance"),
        (["bench", "workspace", "--points", "3"], "points"),
    ],
)
def test_bad_input_is_refused(argv, needle, capsys, tmp_path):
    assert main(argv + ["--out", str(tmp_path / "x")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_reference_agrees_on_a_small_sample():
    """The batched solver and mink agree on FK-generated reachable targets and on far targets."""
    s = BatchedIK(Hand.RIGHT, waist=True)
    ref = MinkReference(s)
    rng = np.random.default_rng(0)
    q = s.chain.random_q(60, rng)
    q = q[~s.in_collision(q)][:15]
    p = np.vstack([s.chain.fk(q).p, [[0.9, -0.9, 0.9], [0.0, -0.9, -0.5]]])
    batched = s.solve_multistart(p, s.seed_library(3000, rng).seeds(p, 4)).converged
    reference = np.array([ref.solve(x, rng)[0] for x in p])
    assert not reference[-2:].any() and not batched[-2:].any()
    assert (batched == reference).mean() >= 0.9


def test_bench_workspace_small_run(tmp_path):
    out = tmp_path / "bw"
    assert main(["bench", "workspace", "--points", "40", "--resolution", "0.1", "--no-table", "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())
    assert res["points"] == 40 and 0.0 <= res["agreement"] <= 1.0
    assert res["reference_seconds"] > 0 and res["batched_seconds"] > 0
    assert sum(v["points"] for v in res["per_setting"].values()) == 40
    assert "| agreement with the reference |" in (out / "report.md").read_text()
