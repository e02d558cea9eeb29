"""Every command's file arguments refuse a missing path, a directory where a file belongs (or a file where a folder
belongs) and a file of the wrong kind: exit status 2, a message naming the path, no traceback, nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from hero.cli.main import EXIT_BAD_INPUT, main

# (argv with {path} and {out}, what the argument holds: "file" or "folder")
FILE_ARGUMENTS = [
    (["reach", "--model", "{path}", "--out", "{out}"], "file"),
    (["reach", "--ee", "learned", "--models", "{path}", "--out", "{out}"], "folder"),
    (["reach", "--odometry", "learned", "--models", "{path}", "--out", "{out}"], "folder"),
    (["grasp", "--ee", "learned", "--models", "{path}", "--out", "{out}"], "folder"),
    (["grasp", "--camera-calibration", "{path}", "--out", "{out}"], "file"),
    (["perceive", "coke can", "--camera-calibration", "{path}", "--out", "{out}"], "file"),
    (["perceive", "coke can", "--perception", "owlv2", "--detector-model", "{path}", "--out", "{out}"], "folder"),
    (["bench", "reach", "--robot", "twin-a", "--models", "{path}", "--out", "{out}"], "folder"),
    (["bench", "fk", "--data", "{path}", "--models", "{path}", "--out", "{out}"], "folder"),
    (["train", "fk", "--data", "{path}", "--out", "{out}"], "folder"),
    (["train", "odometry", "--data", "{path}", "--out", "{out}"], "folder"),
    (["view", "{path}"], "run"),
    (["export", "policy", "--checkpoint", "{path}", "--out", "{out}"], "file"),
    (["train", "policy", "--algo", "ppo", "--references", "{path}", "--out", "{out}"], "file"),
]


def _paths(tmp_path: Path, holds: str) -> dict[str, Path]:
    missing = tmp_path / "does_not_exist"
    folder = tmp_path / "a_folder"
    folder.mkdir()
    wrong = tmp_path / "not_what_it_should_be.txt"
    wrong.write_text("root:x:0:0:root:/root:/bin/bash\n")
    cases = {"missing": missing, "wrong kind": wrong}
    # a folder where a file belongs; where a folder belongs, an empty folder lacks what it should hold
    cases["folder" if holds in ("file", "run") else "empty folder"] = folder
    return cases


@pytest.mark.parametrize("argv, holds", FILE_ARGUMENTS, ids=[" ".join(a[:3]) for a, _ in FILE_ARGUMENTS])
def test_file_arguments_are_refused_cleanly(argv, holds, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("HERO_MJLAB_PYTHON", str(tmp_path / "no_python"))  # never reach the PPO environment
    for case, path in _paths(tmp_path, holds).items():
        out = tmp_path / f"out_{case.replace(' ', '_')}"
        args = [a.replace("{path}", str(path)).replace("{out}", str(out)) for a in argv]
        rc = main(args)
        err = capsys.readouterr().err
        assert rc == EXIT_BAD_INPUT, f"{case}: {args} returned {rc}: {err}"
        assert "Traceback" not in err, f"{case}: {args}: {err}"
        assert path.name in err, f"{case}: the message should name the path: {err}"
        assert not (out / "summary.json").exists()


def test_a_policy_file_that_is_not_an_onnx_model_is_refused(tmp_path, capsys, monkeypatch):
    wrong = tmp_path / "policy.onnx"
    wrong.write_text("not a network")
    monkeypatch.setenv("HERO_POLICY", str(wrong))
    rc = main(["reach", "--controller", "policy", "--seconds", "2", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert rc == EXIT_BAD_INPUT and "policy.onnx" in err and "Traceback" not in err
