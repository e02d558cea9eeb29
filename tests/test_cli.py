"""The `hero` command end to end: a short reach writes its outputs; bad input gets a clear message and a
non-zero exit status without a traceback; an unreachable target is reported before any motion."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hero.cli.main import EXIT_BAD_INPUT, EXIT_NOT_FEASIBLE, main


def test_reach_writes_summary_log_and_plot(tmp_path, capsys):
    out = tmp_path / "r"
    rc = main(["reach", "--seconds", "6", "--out", str(out)])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("translation_error_cm", "rotation_error_deg", "joint_error_rad", "fell", "reached", "command"):
        assert key in summary
    assert summary["fell"] is False
    # the default target is reached to about a centimetre within 6 s
    assert summary["translation_error_cm"] < 1.5 and summary["reached"] is True
    log = np.load(out / "log.npz")
    assert log["q"].shape[1] == 29 and log["time"].size == 300
    assert (out / "error_vs_time.png").stat().st_size > 10_000
    assert "translation error" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["reach", "--target", "nan", "0", "0.9"], "finite"),
        (["reach", "--target", "0.4", "inf", "0.9"], "finite"),
        (["reach", "--target", "0.4", "x", "0.9"], "not a number"),
        (["reach", "--target", "0.4", "0.2"], "expected 3 arguments"),
        (["reach", "--hand", "middle"], "invalid choice"),
        (["reach", "--table-height", "3.0"], "table height must lie in [0.05, 1.5] m"),
        (["reach", "--seconds", "0.1"], "seconds must lie in [1, 600]"),
        (["reach", "--delay", "5"], "control delay must be 0, 1 or 2"),
        (["reach", "--target", "9", "0", "0.9"], "valid range is ≤ 3 m"),
        (["reach", "--model", "/nonexistent/g1.xml"], "robot model file not found"),
        (["bench", "reach", "--per-height", "3"], "even number"),
        (["bench", "reach", "--estimators", "learned/fk"], "need --models"),
        (["bench", "reach", "--robot", "twin-q"], "unknown twin robot"),
        (["bench", "reach", "--robot", "twin", "--models", "/nonexistent"], "lacks fk_left.pt"),
        (["reach", "--ee", "learned"], "need a models folder"),
        (["reach", "--robot", "robot-x"], "unknown twin robot"),
    ],
)
def test_bad_input_is_refused_clearly(argv, needle, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main(argv + ["--out", str(tmp_path / "x")] if argv[0] == "reach" else argv))
    assert exc.value.code == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert needle in err
    assert "Traceback" not in err
    assert not (tmp_path / "x" / "summary.json").exists()


def test_unreachable_target_is_reported_with_the_residual(capsys, tmp_path):
    rc = main(["reach", "--target", "1.5", "-0.2", "0.9", "--out", str(tmp_path / "u")])
    assert rc == EXIT_NOT_FEASIBLE
    err = capsys.readouterr().err
    assert "no IK solution" in err and "best residual" in err and "did not move" in err


def test_reach_video(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "v"
    assert main(["reach", "--seconds", "2", "--video", "--out", str(out)]) == 0
    assert (out / "reach.mp4").stat().st_size > 5_000
