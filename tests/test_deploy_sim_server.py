"""The simulator server: its motor law, the Dex-3 closure, the motion switcher, and `hero robot check` (which
listens and commands nothing) against it."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from _dds_server import SimServer
from hero.deploy.dds import DdsConfig
from hero.deploy.sim_server import SimServerConfig, closure_from_targets, motor_law_command
from hero.errors import InvalidInputError
from hero.robot import g1
from hero.robot.g1 import Hand

SRC = str(Path(__file__).parents[1] / "src")


def test_motor_law_with_other_gains():
    rng = np.random.default_rng(0)
    q, dq = rng.normal(size=29), rng.normal(size=29)
    c = {
        "enabled": np.ones(29, bool),
        "q": q + 0.1,
        "dq": np.zeros(29),
        "tau": np.full(29, 0.5),
        "kp": np.full(29, 10.0),
        "kd": np.full(29, 2.0),
    }
    c["enabled"][4] = False
    effort = np.array([m.effort for m in g1.BODY_MOTORS])
    cmd = motor_law_command(c, q, dq, effort, {Hand.LEFT: 0.0, Hand.RIGHT: 0.3})
    want = np.clip(10.0 * 0.1 + 2.0 * (0.0 - dq) + 0.5, -effort, effort)
    want[4] = 0.0  # a disabled motor gives no torque
    assert np.allclose(cmd.tau_ff, want)
    assert np.array_equal(cmd.q_target, q) and np.array_equal(cmd.dq_target, dq)
    assert cmd.hand_closure[Hand.RIGHT] == 0.3


def test_damping_law():
    dq = np.linspace(-1, 1, 29)
    kd = np.array([m.kd for m in g1.BODY_MOTORS])
    c = {
        "enabled": np.ones(29, bool),
        "q": np.zeros(29),
        "dq": np.zeros(29),
        "tau": np.zeros(29),
        "kp": np.zeros(29),
        "kd": kd,
    }
    cmd = motor_law_command(c, g1.default_body_pose(), dq, np.full(29, 1e3), {h: 0.0 for h in Hand})
    assert np.allclose(cmd.tau_ff, -kd * dq)


@pytest.mark.parametrize("closure", [0.0, 0.37, 1.0])
def test_closure_from_wire_targets(closure):
    from hero.deploy.real_g1 import HAND_WIRE_FROM_OURS

    for h in Hand:
        wire = g1.hand_pose(h, closure)[HAND_WIRE_FROM_OURS]
        assert closure_from_targets(h, wire) == pytest.approx(closure)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"scene": "moon"}, "unknown scene"),
        ({"robot": "twin-zz"}, "twin"),
        ({"camera_hz": 100.0}, "camera rate"),
        ({"mode_machine": 300}, "mode_machine"),
    ],
)
def test_config_validation(kw, match):
    with pytest.raises(InvalidInputError, match=match):
        SimServerConfig(**kw)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("dds_server")
    srv = SimServer(["--lockstep", "--scene", "empty"], tmp / "server.log")
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def control(server):
    from hero.deploy.faults import SimControl

    c = SimControl(DdsConfig(domain=server.domain, interface="lo"))
    c.wait_matched()
    return c


def _lowcmd_count(control) -> int:
    t = time.monotonic()
    control.send("counts")
    return int(control.wait("counts", t).value)


@pytest.mark.slow
def test_robot_check_reports_and_commands_nothing(server, control):
    before = _lowcmd_count(control)
    env = dict(os.environ, PYTHONPATH=SRC)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "hero.cli.main",
            "robot",
            "check",
            "--domain",
            str(server.domain),
            "--network-interface",
            "lo",
            "--seconds",
            "1.5",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "nothing was commanded" in out and "mode_machine 5 (G1 29-DoF)" in out and " 0 CRC failures" in out
    assert sum(name in out for name in g1.BODY_JOINTS) == 29
    assert "rt/lf/dex3/left/state" in out and "remote buttons pressed: none" in out
    assert _lowcmd_count(control) == before


@pytest.mark.slow
def test_robot_check_without_a_robot(tmp_path):
    from _dds_server import private_domain

    env = dict(os.environ, PYTHONPATH=SRC)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "hero.cli.main",
            "robot",
            "check",
            "--domain",
            str(private_domain()),
            "--network-interface",
            "lo",
            "--seconds",
            "0.5",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert r.returncode == 4 and "NO STATE" in r.stdout


@pytest.mark.slow
def test_motion_switcher(server, control):
    from hero.deploy.motion_switcher import MotionSwitcherClient

    t = time.monotonic()
    control.send("motion_mode", 1.0)
    control.wait("motion_mode", t)
    client = MotionSwitcherClient(DdsConfig(domain=server.domain, interface="lo"), timeout=10.0)
    assert client.check_mode() == {"form": "0", "name": "ai"}
    assert client.release_mode()
    assert client.check_mode()["name"] == ""


def test_cli_refuses_a_bad_scene():
    env = dict(os.environ, PYTHONPATH=SRC)
    r = subprocess.run(
        [sys.executable, "-m", "hero.cli.main", "sim-server", "--scene", "moon"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert r.returncode == 2 and "unknown scene 'moon'" in r.stderr and "Traceback" not in r.stderr
