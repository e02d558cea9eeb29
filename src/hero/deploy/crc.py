"""The CRC-32 that guards the G1's LowCmd and LowState messages.

Unitree's SDKs (``unitree_sdk2py/utils/crc.py``, ``unitree_sdk2 include/unitree/dds_wrapper/common/crc.h``) run
polynomial 0x04C11DB7 from 0xFFFFFFFF over the message's 32-bit words, most significant bit first, without
reflection or final XOR, over the C in-memory struct (little-endian, 4-byte aligned, padding zero) except its last
word, the crc field itself. That is CRC-32/MPEG-2 over the words serialised big-endian.

Python's ``binascii.crc32`` is the reflected relative (CRC-32/ISO-HDLC); reversing the bits of every input byte and
of the result turns it into the unreflected CRC-32/BZIP2, and MPEG-2 is BZIP2 without the final XOR. That keeps a
2 KB LowState at a few microseconds instead of the milliseconds a bitwise loop in Python takes.
"""

from __future__ import annotations

import binascii

import numpy as np

from hero.errors import InvalidInputError

POLY = 0x04C11DB7
_REVERSED_BYTE = bytes(int(f"{b:08b}"[::-1], 2) for b in range(256))


def _reflect32(v: int) -> int:
    return int(f"{v:032b}"[::-1], 2)


def crc32_mpeg2(data: bytes) -> int:
    """CRC-32/MPEG-2 of ``data`` (check value of b"123456789": 0x0376E6E7)."""
    return _reflect32(binascii.crc32(bytes(data).translate(_REVERSED_BYTE))) ^ 0xFFFFFFFF


def crc32_words_reference(words: list[int]) -> int:
    """The SDK's bit loop over 32-bit words, kept as the executable definition the fast path is tested against."""
    crc = 0xFFFFFFFF
    for w in words:
        bit = 1 << 31
        while bit:
            crc = ((crc << 1) ^ POLY) & 0xFFFFFFFF if crc & 0x80000000 else (crc << 1) & 0xFFFFFFFF
            if w & bit:
                crc ^= POLY
            bit >>= 1
    return crc


def struct_crc(c_layout: bytes) -> int:
    """The CRC of a C struct image whose last 4 bytes are its crc field (those are excluded)."""
    n = len(c_layout)
    if n < 8 or n % 4:
        raise InvalidInputError(f"a CRC-guarded struct is a whole number of 32-bit words (≥ 2), got {n} bytes")
    words_be = np.frombuffer(c_layout, dtype="<u4", count=n // 4 - 1).astype(">u4").tobytes()
    return crc32_mpeg2(words_be)
