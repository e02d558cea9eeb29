"""`hero train policy --algo ppo`: option validation and the hand-over to the mjlab environment."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from hero.cli.main import main
from hero.errors import InvalidInputError, MissingEnvironmentError
from hero.train import ppo


@pytest.fixture()
def refs(tmp_path):
    p = tmp_path / "refs.npz"
    np.savez(p, clip_length=np.array([1]))  # an NPZ is what the config checks; the trainer reads it
    return str(p)


def test_bad_options_exit_2_with_the_valid_range(refs, capsys):
    assert main(["train", "policy", "--algo", "ppo", "--references", refs, "--num-envs", "0"]) == 2
    assert "--num-envs must lie in [1, 65536]" in capsys.readouterr().err
    assert main(["train", "policy", "--algo", "ppo", "--references", refs, "--device", "cpu", "--gpus", "0,1"]) == 2
    assert main(["train", "policy", "--algo", "ppo", "--references", str(Path(refs).with_name("none.npz"))]) == 2
    assert "hero train references" in capsys.readouterr().err


def test_missing_mjlab_environment_says_how_to_make_it(refs, monkeypatch, capsys):
    monkeypatch.setenv(ppo.MJLAB_PYTHON_ENV_VAR, "/nonexistent/python")
    assert main(["train", "policy", "--algo", "ppo", "--references", refs]) == 2
    err = capsys.readouterr().err
    assert "make mjlab-env" in err and "Traceback" not in err
    with pytest.raises(MissingEnvironmentError):
        ppo.mjlab_python()


def test_trainer_command_carries_every_option(refs, tmp_path):
    parser = argparse.ArgumentParser()
    ppo.add_ppo_arguments(parser)
    parser.add_argument("--out")
    parser.add_argument("--seed", type=int)
    student = tmp_path / "student.pt"
    student.write_bytes(b"x")
    args = parser.parse_args(
        [
            "--references",
            refs,
            "--num-envs",
            "8",
            "--max-iterations",
            "3",
            "--gpus",
            "0,1",
            "--init-from",
            str(student),
            "--out",
            str(tmp_path / "o"),
            "--save-interval",
            "2",
        ]
    )
    cfg = ppo.config_from_args(args)
    cmd = ppo.trainer_command(cfg, Path("/py"))
    assert cmd[:3] == ["/py", "-m", "hero.train.mjlab_task.train"]
    opts = dict(zip(cmd[3::2], cmd[4::2]))
    assert opts["--num-envs"] == "8" and opts["--max-iterations"] == "3" and opts["--device"] == "cuda"
    assert opts["--gpus"] == "0,1" and opts["--init-from"] == str(student.resolve())
    assert opts["--save-interval"] == "2" and opts["--references"] == str(Path(refs).resolve())
    with pytest.raises(InvalidInputError, match="init-from"):
        ppo.PpoConfig(references=refs, init_from=str(tmp_path / "none.pt"))
