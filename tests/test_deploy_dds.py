"""DDS configuration: loopback is unicast on 127.0.0.1 only; one participant per process; raw writes."""

import socket
import time

import pytest

from hero.deploy.dds import DdsConfig, claim_loopback_domain, participant, qos_history, write_bytes
from hero.errors import InvalidInputError


def test_loopback_config_is_unicast_on_127_0_0_1():
    xml = DdsConfig(domain=1, interface="lo").xml()
    assert '<NetworkInterface name="lo"/>' in xml
    assert "<AllowMulticast>false</AllowMulticast>" in xml
    assert '<Peer Address="127.0.0.1"/>' in xml
    assert '<Domain id="1">' in xml


def test_robot_config_names_the_interface():
    xml = DdsConfig(domain=0, interface="enp3s0").xml()
    assert 'name="enp3s0"' in xml and "Peer" not in xml and "AllowMulticast" not in xml


@pytest.mark.parametrize(
    "kw, match", [({"domain": -1}, "domain"), ({"domain": 300}, "domain"), ({"interface": "eth0; rm -rf"}, "interface")]
)
def test_bad_config(kw, match):
    with pytest.raises(InvalidInputError, match=match):
        DdsConfig(**kw)


def test_raw_write_round_trip_and_one_participant_per_domain():
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from hero.deploy.cdr import encode_signed
    from hero.deploy.messages import LowCmd_

    cfg = DdsConfig(domain=claim_loopback_domain(), interface="lo")
    dp = participant(cfg)
    assert participant(cfg) is dp
    with pytest.raises(InvalidInputError, match="another interface"):
        participant(DdsConfig(domain=cfg.domain, interface=None))
    topic = Topic(dp, "rt/lowcmd", LowCmd_)
    reader = DataReader(dp, topic, qos=qos_history(8))
    writer = DataWriter(dp, topic)
    sent = LowCmd_(mode_machine=5, reserve=[7, 0, 0, 0])
    got = []
    end = time.monotonic() + 10
    while not got and time.monotonic() < end:
        write_bytes(writer, encode_signed(sent))
        time.sleep(0.05)
        got = [s for s in reader.take(N=8) if isinstance(s, LowCmd_)]
    assert got and got[0] == sent and got[0].wire_crc_ok


def test_claimed_domains_are_not_handed_out_twice():
    a, b = claim_loopback_domain(), claim_loopback_domain()
    assert a != b
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        with pytest.raises(OSError):
            s.bind(("127.0.0.1", 7400 + 250 * a + 240))  # another process would skip it
    finally:
        s.close()


def _in_a_process(code: str) -> str:
    """Run ``code`` in a fresh interpreter (closing participants here would close the other tests' ones too)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    env = dict(os.environ, PYTHONPATH=str(Path(__file__).parents[1] / "src"))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_closing_the_participants_deletes_them_and_a_new_one_can_join():
    out = _in_a_process(
        "from hero.deploy.dds import DdsConfig, claim_loopback_domain, close_participants, participant\n"
        "from cyclonedds.sub import DataReader\n"
        "from cyclonedds.topic import Topic\n"
        "from hero.deploy.messages import LowState_\n"
        "cfg = DdsConfig(domain=claim_loopback_domain(), interface='lo')\n"
        "dp = participant(cfg)\n"
        "reader = DataReader(dp, Topic(dp, 'rt/lowstate', LowState_))\n"
        "print(close_participants(), participant(cfg) is not dp)\n"
    )
    assert out == "True True"


def test_a_teardown_that_does_not_finish_is_reported_not_waited_for():
    out = _in_a_process(
        "import threading, time\n"
        "import hero.deploy.dds as dds\n"
        "class Stuck:\n"
        "    _hero_domain = None\n"
        "    def __del__(self):\n"
        "        threading.Event().wait(30)\n"
        "stuck = Stuck()\n"
        "dds._participants[dds.DdsConfig(domain=5, interface='lo')] = stuck\n"
        "t = time.monotonic()\n"
        "ok = dds.close_participants(timeout=0.3)\n"
        "print(ok, time.monotonic() - t < 5, dds._participants == {})\n"
        "import os; os._exit(0)\n"
    )
    assert out == "False True True"
