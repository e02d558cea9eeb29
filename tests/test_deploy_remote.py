"""The wireless remote's 40 bytes."""

import struct

import pytest

from hero.deploy.remote import BUTTONS, decode_remote, encode_remote
from hero.errors import InvalidInputError


def test_select_is_bit_3_of_the_button_field():
    raw = encode_remote({"select"})
    assert len(raw) == 40
    assert struct.unpack_from("<H", raw, 2)[0] == 1 << 3


def test_round_trip():
    raw = encode_remote({"L2", "R2", "A"}, lx=0.5, ly=-0.25, rx=0.125, ry=1.0)
    s = decode_remote(raw)
    assert s.buttons == {"L2", "R2", "A"}
    assert (s.lx, s.ly, s.rx, s.ry) == (0.5, -0.25, 0.125, 1.0)
    assert struct.unpack_from("<f", raw, 4)[0] == 0.5 and struct.unpack_from("<f", raw, 20)[0] == -0.25


def test_every_button_has_its_own_bit():
    assert {decode_remote(encode_remote({b})).buttons for b in BUTTONS} == {frozenset({b}) for b in BUTTONS}


def test_bad_input():
    with pytest.raises(InvalidInputError, match="40 bytes"):
        decode_remote(b"\0" * 39)
    with pytest.raises(InvalidInputError, match="unknown remote button"):
        encode_remote({"turbo"})
