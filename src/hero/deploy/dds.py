"""DDS setup: one participant per process on a chosen domain and network interface, the topic names, the QoS.

On the robot's network Cyclone uses standard SPDP multicast on the interface the operator names (Unitree's
``ChannelFactoryInitialize(0, "enp3s0")``). For the simulator server on loopback the configuration is unicast only:
multicast off, the peers at 127.0.0.1 — Cyclone 11 otherwise probes multicast on ``lo`` and picks random ports,
which a 0.10 peer cannot find (eclipse-cyclonedds/cyclonedds PR #1943; unitree_sdk2_python PR #161). Nothing
in that configuration leaves 127.0.0.1.
"""

from __future__ import annotations

import re
import threading
from dataclasses import dataclass
from typing import Any

from hero.errors import InvalidInputError

ROBOT_DOMAIN = 0  # the real G1 (unitree_sdk2 examples: ChannelFactoryInitialize(0, nic))
SIM_DOMAIN = 1  # the simulator convention (unitree_mujoco simulate/config.yaml: domain 1, interface "lo")
LOOPBACK = "lo"
MAX_DOMAIN = 230  # Cyclone's default port mapping (7400 + 250·domain + …) stays below 65535 up to here

# Unitree's topics (unitree_sdk2: `include/unitree/dds_wrapper/robots/g1/g1_pub.h`,
# `example/g1/dex3/g1_dex3_example.cpp`, `example/g1/low_level/g1_ankle_swing_example.cpp`)
TOPIC_LOWCMD = "rt/lowcmd"
TOPIC_LOWSTATE = "rt/lowstate"
TOPIC_HAND_CMD = {"left": "rt/dex3/left/cmd", "right": "rt/dex3/right/cmd"}
TOPIC_HAND_STATE = {"left": "rt/lf/dex3/left/state", "right": "rt/lf/dex3/right/state"}
TOPIC_SECONDARY_IMU = "rt/secondary_imu"
MOTION_SWITCHER_SERVICE = "motion_switcher"
# the simulator server's own topics: no robot publishes or reads these
TOPIC_SIM_CAMERA = "hero/sim/head_camera"
TOPIC_SIM_CONTROL = "hero/sim/control"
TOPIC_SIM_EVENT = "hero/sim/event"

_INTERFACE_NAME = re.compile(r"^[A-Za-z0-9_.:\-]{1,64}$")


def rpc_topics(service: str) -> tuple[str, str]:
    """Request and response topics of a Unitree RPC service (unitree_sdk2py core/channel_name.py)."""
    return f"rt/api/{service}/request", f"rt/api/{service}/response"


@dataclass(frozen=True)
class DdsConfig:
    """Where to talk: the DDS domain and the network interface (``lo`` selects the unicast loopback setup)."""

    domain: int = SIM_DOMAIN
    interface: str | None = LOOPBACK  # None: Cyclone's own choice

    def __post_init__(self) -> None:
        if not (isinstance(self.domain, int) and 0 <= self.domain <= MAX_DOMAIN):
            raise InvalidInputError(f"DDS domain must be an integer in [0, {MAX_DOMAIN}], got {self.domain!r}")
        if self.interface is not None and not _INTERFACE_NAME.match(self.interface):
            raise InvalidInputError(f"network interface must be a name like 'lo' or 'enp3s0', got {self.interface!r}")

    @property
    def loopback(self) -> bool:
        return self.interface == LOOPBACK

    def xml(self) -> str:
        """The Cyclone configuration for this domain (on loopback: multicast off, a unicast peer at 127.0.0.1)."""
        if self.interface is None:
            general = ""
        elif self.loopback:
            general = (
                '<General><Interfaces><NetworkInterface name="lo"/></Interfaces>'
                "<AllowMulticast>false</AllowMulticast></General>"
            )
        else:
            general = f'<General><Interfaces><NetworkInterface name="{self.interface}"/></Interfaces></General>'
        discovery = (
            "<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>30"
            '</MaxAutoParticipantIndex><Peers><Peer Address="127.0.0.1"/></Peers></Discovery>'
            if self.loopback
            else ""
        )
        return f'<CycloneDDS><Domain id="{self.domain}">{general}{discovery}</Domain></CycloneDDS>'


_lock = threading.Lock()
_participants: dict[DdsConfig, Any] = {}
_reserved: list = []  # sockets that hold the loopback domains this process claimed


def claim_loopback_domain(first: int = 10, last: int = MAX_DOMAIN) -> int:
    """A domain for a loopback run that no other process on this machine has claimed: a claim is a UDP socket on
    127.0.0.1 at 7400 + 250·domain + 240, above the ports Cyclone uses for up to 100 participants of that domain,
    held until this process exits. The search starts at a place derived from the process id."""
    import os
    import socket

    span = last - first + 1
    for k in range(span):
        domain = first + (os.getpid() * 7 + k) % span
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(("127.0.0.1", 7400 + 250 * domain + 240))
        except OSError:
            sock.close()
            continue
        _reserved.append(sock)
        return domain
    raise InvalidInputError(f"no free loopback DDS domain in [{first}, {last}]")


def participant(cfg: DdsConfig):
    """This process's participant for ``cfg`` (created once; a second configuration of the same domain is refused)."""
    from cyclonedds.domain import Domain, DomainParticipant

    with _lock:
        if cfg in _participants:
            return _participants[cfg]
        if any(c.domain == cfg.domain for c in _participants):
            raise InvalidInputError(f"this process already joined DDS domain {cfg.domain} on another interface")
        try:
            domain = Domain(cfg.domain, cfg.xml())
            dp = DomainParticipant(cfg.domain)
        except Exception as exc:  # cyclonedds raises DDSException with a return code
            where = f"interface {cfg.interface!r}" if cfg.interface else "the default interface"
            raise InvalidInputError(f"cannot join DDS domain {cfg.domain} on {where}: {exc}") from exc
        dp._hero_domain = domain  # keep the configured domain alive as long as the participant
        _participants[cfg] = dp
        return dp


def close_participants(timeout: float = 5.0) -> bool:
    """Delete this process's participants (and with them their readers and writers) in a helper thread; True when
    cyclonedds finished within ``timeout`` s. Its shutdown can wait for a receive thread that no packet wakes (seen
    with another DDS process on the host; cyclonedds issue #1916), so a finished command calls this rather than leave
    the deletion to the interpreter's exit, where nothing could stop the wait."""
    with _lock:
        entities = [e for dp in _participants.values() for e in (dp, getattr(dp, "_hero_domain", None)) if e]
        _participants.clear()
    if not entities:
        return True
    # Entity.__del__ deletes the C entity once (it unregisters it, so the collector's later call does nothing)
    worker = threading.Thread(target=lambda: [e.__del__() for e in entities], name="dds-close", daemon=True)
    worker.start()
    worker.join(timeout)
    return not worker.is_alive()


def qos_reliable(depth: int = 1):
    """Reliable, keep-last ``depth``: the camera's megabyte frames, the RPC and the simulator's control topics."""
    from cyclonedds.core import Policy
    from cyclonedds.qos import Qos
    from cyclonedds.util import duration

    return Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(depth))


def qos_latest_frame():
    """Reliable, transient-local, keep-last 1: a reader that joins late still gets the latest camera frame."""
    from cyclonedds.core import Policy
    from cyclonedds.qos import Qos
    from cyclonedds.util import duration

    return Qos(
        Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1), Policy.Durability.TransientLocal
    )


def qos_history(depth: int):
    """Best-effort with ``depth`` samples of history: a reader that must see every sample between two takes."""
    from cyclonedds.core import Policy
    from cyclonedds.qos import Qos

    return Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(depth))


def write_bytes(writer, data: bytes) -> None:
    """Write an already serialised sample (XCDR bytes with header, e.g. ``cdr.encode_signed``): what
    ``DataWriter.write`` does after serialising, without serialising a second time."""
    from cyclonedds._clayer import ddspy_write
    from cyclonedds.core import DDSException

    ret = ddspy_write(writer._ref, data.ljust((len(data) + 3) & ~3, b"\0"))
    if ret < 0:
        raise DDSException(ret, f"Occurred while writing sample in {writer!r}")
