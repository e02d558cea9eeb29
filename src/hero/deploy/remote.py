"""The wireless remote's 40 bytes in LowState_.wireless_remote.

Layout (Unitree, "G1 developer: remote control data", ``xRockerBtnDataStruct``): ``head`` 2 bytes, a 16-bit button
field (bit 0 R1, 1 L1, 2 start, 3 select, 4 R2, 5 L2, 6 F1, 7 F2, 8 A, 9 B, 10 X, 11 Y, 12 up, 13 right, 14 down,
15 left), then float32 lx, rx, ry, L2, ly and 16 idle bytes, little-endian.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from hero.errors import InvalidInputError

BUTTONS = ("R1", "L1", "start", "select", "R2", "L2", "F1", "F2", "A", "B", "X", "Y", "up", "right", "down", "left")
_LAYOUT = struct.Struct("<2sH5f16s")  # 40 bytes


@dataclass(frozen=True)
class RemoteState:
    buttons: frozenset[str]
    lx: float = 0.0
    ly: float = 0.0
    rx: float = 0.0
    ry: float = 0.0

    def pressed(self, button: str) -> bool:
        return button in self.buttons


def check_button(name: str) -> str:
    if name not in BUTTONS:
        raise InvalidInputError(f"unknown remote button {name!r}; valid: {', '.join(BUTTONS)}")
    return name


def decode_remote(raw: bytes) -> RemoteState:
    if len(raw) != _LAYOUT.size:
        raise InvalidInputError(f"the wireless remote field has {_LAYOUT.size} bytes, got {len(raw)}")
    _, bits, lx, rx, ry, _l2, ly, _ = _LAYOUT.unpack(bytes(raw))
    return RemoteState(frozenset(b for i, b in enumerate(BUTTONS) if bits >> i & 1), lx=lx, ly=ly, rx=rx, ry=ry)


def encode_remote(
    buttons: frozenset[str] | set[str] = frozenset(), lx: float = 0.0, ly: float = 0.0, rx: float = 0.0, ry: float = 0.0
) -> bytes:
    """The 40 bytes for a remote state (the simulator server publishes these)."""
    bits = 0
    for b in buttons:
        bits |= 1 << BUTTONS.index(check_button(b))
    return _LAYOUT.pack(b"\x00\x00", bits, lx, rx, ry, 0.0, ly, bytes(16))
