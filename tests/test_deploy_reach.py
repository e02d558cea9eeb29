"""`hero reach --robot dds` end to end across processes: a controller stopped by SIGINT or SIGTERM mid-reach
leaves the robot in damping; robot-side estimators only."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from _dds_server import SimServer
from hero.deploy.reach import read_truth_log

pytestmark = pytest.mark.slow
SRC = str(Path(__file__).parents[1] / "src")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("dds_reach")
    srv = SimServer(["--lockstep", "--truth-log", str(tmp / "truth.jsonl")], tmp / "server.log")
    srv.truth = tmp / "truth.jsonl"
    srv.tmp = tmp
    yield srv
    srv.stop()


def _reach(server, out: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=SRC, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hero.cli.main",
            "reach",
            "--robot",
            "dds",
            "--lockstep",
            "--domain",
            str(server.domain),
            "--seconds",
            "30",
            "--ramp-seconds",
            "0",
            "--hold-seconds",
            "0",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _reset(server) -> None:
    from hero.deploy.dds import DdsConfig
    from hero.deploy.faults import SimControl

    c = SimControl(DdsConfig(domain=server.domain, interface="lo"))
    c.wait_matched()
    t = time.monotonic()
    c.send("reset")
    c.wait("reset", t)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_mid_reach_leaves_the_robot_damping(server, sig):
    _reset(server)
    start = len(read_truth_log(server.truth))
    proc = _reach(server, server.tmp / f"reach_{sig.name}")
    end = time.monotonic() + 180
    while sum(x["command"] == "position" for x in read_truth_log(server.truth)[start:]) < 40:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end, "the reach did not start"
        time.sleep(0.1)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 4, err
    assert f"{sig.name} received" in err and "damping" in err
    lines = read_truth_log(server.truth)[start:]
    kinds = [x["command"] for x in lines]
    first_damping = kinds.index("damping")
    assert all(k == "damping" for k in kinds[first_damping:])  # from the trip on, only damping was applied
    assert len(kinds) - first_damping >= 10  # and it was held (the bring-up's damping hold)


def test_robot_side_estimators_only(tmp_path):
    env = dict(os.environ, PYTHONPATH=SRC)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "hero.cli.main",
            "reach",
            "--robot",
            "dds",
            "--odometry",
            "ground_truth",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert r.returncode == 2
    assert "has no 'ground_truth' odometry" in r.stderr and "Traceback" not in r.stderr


def test_judge_needs_the_truth_log(tmp_path):
    from hero.deploy.reach import RobotReachRecord, judge_reach
    from hero.errors import InvalidInputError
    from hero.tasks.reach import ReachConfig

    with pytest.raises(InvalidInputError, match="truth log not found"):
        judge_reach(ReachConfig(), RobotReachRecord(), tmp_path / "none.jsonl")
