"""RealG1 against `hero sim-server --lockstep` over loopback: the same reach as in process, CRC failures dropped,
the fault suite (each fault followed by damping at the very next control step)."""

from __future__ import annotations

import numpy as np
import pytest

from _dds_server import SimServer
from hero.deploy.dds import DdsConfig

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("dds")
    srv = SimServer(["--lockstep", "--truth-log", str(tmp / "truth.jsonl")], tmp / "server.log")
    srv.truth = tmp / "truth.jsonl"
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def dds(server):
    return DdsConfig(domain=server.domain, interface="lo")


@pytest.fixture(scope="module")
def control(dds):
    from hero.deploy.faults import SimControl

    c = SimControl(dds)
    c.wait_matched()
    return c


def _reset(control):
    import time

    t = time.monotonic()
    control.send("reset")
    control.wait("reset", t)


def test_reach_over_dds_equals_the_reach_in_process(server, dds, control):
    from hero.deploy.bringup import BringUpConfig
    from hero.deploy.reach import judge_reach, run_reach
    from hero.deploy.real_g1 import RealG1Config
    from hero.tasks.reach import ReachConfig, ReachEpisode

    _reset(control)
    cfg = ReachConfig(seconds=4.0, odometry="leg_fk", controller="wbc")
    rec = run_reach(
        cfg,
        RealG1Config(dds=dds, lockstep=True),
        BringUpConfig(ramp_seconds=0.0, hold_seconds=0.0, return_seconds=0.0, state_timeout=60.0),
    )
    over_dds = judge_reach(cfg, rec, server.truth)
    local = ReachEpisode(cfg).run()
    assert len(over_dds.palm_world) == len(local.palm_world) == 200
    assert np.linalg.norm(over_dds.palm_world[-1] - local.palm_world[-1]) < 0.002  # 0.2 cm
    assert not over_dds.fell[-1]
    # the reach moved the palm by far more than that: the agreement is not two robots standing still
    assert np.linalg.norm(local.palm_world[-1] - local.palm_world[0]) > 0.10


@pytest.fixture(scope="module")
def robot(dds):
    from hero.deploy.real_g1 import RealG1, RealG1Config

    r = RealG1(RealG1Config(dds=dds, lockstep=True, lockstep_timeout=3.0))
    r.wait_for_state(60.0)
    yield r
    r.close()


def test_states_with_a_bad_crc_are_dropped(robot, control):
    import time

    from hero.deploy.faults import FaultInjector

    FaultInjector(robot, control)._fresh_start()
    robot.damp()
    before_main, before_wire = robot.stats.crc_failures, robot.link.crc_failures
    control.send("corrupt_crc", 5)
    robot.hold(0.2)  # ten steps: the acknowledgements of the corrupted states come again in the keep-alives
    time.sleep(0.1)
    assert robot.stats.crc_failures - before_main == 5
    assert robot.link.crc_failures - before_wire == 5
    assert robot.tripped is None
    assert robot.read().time > 0


def test_a_command_with_a_bad_crc_is_dropped_by_the_server(dds, control):
    import time

    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    from hero.deploy.cdr import encode_signed
    from hero.deploy.dds import participant, write_bytes
    from hero.deploy.messages import LowCmd_

    dp = participant(dds)
    writer = DataWriter(dp, Topic(dp, "rt/lowcmd", LowCmd_))
    data = bytearray(encode_signed(LowCmd_(mode_machine=5)))
    data[-1] ^= 0xFF
    t = time.monotonic()
    event = None
    while event is None and time.monotonic() - t < 10:
        write_bytes(writer, bytes(data))
        try:
            event = control.wait("crc_dropped", t, timeout=0.5)
        except Exception:
            pass
    assert event is not None


def test_every_fault_is_followed_by_damping_at_the_next_step(server, robot, control):
    from hero.deploy.faults import EXPECTED, FAULTS, FaultInjector
    from hero.deploy.reach import read_truth_log

    injector = FaultInjector(robot, control)
    for fault in FAULTS:
        start = len(read_truth_log(server.truth))
        res = injector.inject(fault)
        assert res.reason == EXPECTED[fault].value, fault
        lines = read_truth_log(server.truth)[start:]
        if fault in ("nan_command", "limit_violation"):  # never sent: the step after the last good one damps
            by_seq = {x["seq"]: x for x in lines}
            assert by_seq[res.injected_seq]["command"] == "position", fault
            assert by_seq[res.injected_seq + 1]["command"] == "damping", fault
        else:  # the first state that shows the fault is followed by a damping step
            name = {"stale_state": "pause_state", "stop_button": "stop_button", "fall": "imu_tilt"}[fault]
            i = next(k for k, x in enumerate(lines) if name in x.get("faults", []))
            assert lines[i]["command"] == "position", fault
            assert lines[i + 1]["command"] == "damping", fault
