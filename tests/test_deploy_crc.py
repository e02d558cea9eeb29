"""The LowCmd/LowState CRC: the SDK's bit loop, the fast CRC-32/MPEG-2 path, and vectors of the SDK's algorithm."""

import struct

import numpy as np
import pytest

from hero.deploy.crc import crc32_mpeg2, crc32_words_reference, struct_crc
from hero.deploy.messages import LowCmd_, LowState_
from hero.errors import InvalidInputError

LOWCMD_FMT = "<2B2x" + "B3x5fI" * 35 + "5I"  # the C struct unitree_sdk2's crc32_core hashes, 1004 bytes
LOWSTATE_FMT = "<2I2B2xI" + "13fh2x" + "B3x4f2hf7I" * 35 + "40B5I"  # 2092 bytes


def test_mpeg2_check_value():
    assert crc32_mpeg2(b"123456789") == 0x0376E6E7


def test_fast_path_equals_the_sdk_bit_loop():
    rng = np.random.default_rng(0)
    for n in (2, 7, 64, 251):
        words = rng.integers(0, 2**32, n, dtype=np.uint64).tolist()
        be = b"".join(struct.pack(">I", w) for w in words)
        assert crc32_mpeg2(be) == crc32_words_reference(words)
        le = struct.pack(f"<{n}I", *words) + b"\0\0\0\0"  # a struct image whose last word is its crc
        assert struct_crc(le) == crc32_words_reference(words)


def test_vectors_all_zero():
    assert len(LowCmd_().c_layout()) == struct.calcsize(LOWCMD_FMT) == 1004
    assert LowCmd_().compute_crc() == 4262932383
    zero_state = LowState_()
    zero_state.imu_state.quaternion = [0.0, 0.0, 0.0, 0.0]
    assert len(zero_state.c_layout()) == struct.calcsize(LOWSTATE_FMT) == 2092
    assert zero_state.compute_crc() == 3595284554


def test_vector_enabled_motors():
    m = LowCmd_(mode_pr=0, mode_machine=5)
    for i in range(29):
        c = m.motor_cmd[i]
        c.mode, c.q, c.kp, c.kd = 1, float(np.float32(0.1 * i)), 40.0, 1.0
    assert m.compute_crc() == 763542649


def test_vector_mode_pr():
    m = LowCmd_(mode_pr=1)
    for i in range(29):
        m.motor_cmd[i].q = 0.1 * i
    assert m.compute_crc() == 1479217965


def test_c_layout_matches_the_sdk_struct_format():
    rng = np.random.default_rng(1)
    m = LowCmd_(mode_pr=1, mode_machine=6, reserve=[1, 2, 3, 4], crc=99)
    flat = [1, 6]
    for c in m.motor_cmd:
        c.mode = int(rng.integers(0, 256))
        c.q, c.dq, c.tau, c.kp, c.kd = (float(np.float32(v)) for v in rng.normal(size=5))
        c.reserve = int(rng.integers(0, 2**32))
        flat += [c.mode, c.q, c.dq, c.tau, c.kp, c.kd, c.reserve]
    flat += [1, 2, 3, 4, 99]
    assert m.c_layout() == struct.pack(LOWCMD_FMT, *flat)


def test_sign_and_check():
    m = LowCmd_(mode_machine=5).sign()
    assert m.crc_ok()
    m.motor_cmd[3].q = 0.5
    assert not m.crc_ok()


def test_struct_crc_rejects_partial_words():
    with pytest.raises(InvalidInputError, match="32-bit words"):
        struct_crc(b"\0" * 10)
