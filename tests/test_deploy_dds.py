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
