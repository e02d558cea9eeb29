"""The unitree_hg / unitree_api IDL: wire identity with Unitree's C++ SDK (XTypes type hashes) and the compiled
serialisation, byte for byte against cyclonedds' own machine."""

import numpy as np
import pytest

from hero.deploy import messages as m

# the C++ SDK's TypeIdentifiers (minimal EK_MINIMAL, complete EK_COMPLETE), from the type_info_blob() of its
# generated headers (unitree_sdk2 include/unitree/idl/)
SDK_HASHES = {
    "LowCmd_": ("6569fc15f0d47aa8600b9e91fbbc", "42b0283aa7e1bb592ec898a0dbed"),
    "LowState_": ("2f38296b52aa0230b92d378b1e39", "2be9706c9587e8d8afd8bfc6de7b"),
    "HandCmd_": ("a63e17e228e67d276dfe71d6f156", "5c45f9f8b1e1c279a659521332b0"),
    "HandState_": ("699eb3270c7d7788ed03bebe16b9", "b9f2806966060fc0f913a47b8ab9"),
    "IMUState_": ("fc687176651206558473df442280", "7d4166754177d86fa27cd25b0403"),
    "MotorState_": ("7cc584ed940b8f3018f18de0ed24", "a86cbab3ae0aa98a1e746643a099"),
    "PressSensorState_": ("03931d83676008266e466a66b255", "cd531f52247f1d07b3820ff42b21"),
    "Request_": ("cba4dc965d393ada76b4de081925", None),
}


def _hashes(cls):
    info = cls.__idl__.get_type_info()
    return (info.minimal.typeid_with_size.type_id.value.hex(), info.complete.typeid_with_size.type_id.value.hex())


@pytest.mark.parametrize("name", sorted(SDK_HASHES))
def test_type_identifiers_equal_the_sdk(name):
    minimal, complete = _hashes(getattr(m, name))
    want_min, want_complete = SDK_HASHES[name]
    assert minimal == want_min
    if want_complete is not None:
        assert complete == want_complete


def test_wire_type_names():
    assert m.LowCmd_.__idl_typename__ == "unitree_hg.msg.dds_.LowCmd_"
    assert m.Request_.__idl_typename__ == "unitree_api.msg.dds_.Request_"


def _random_low_state(rng) -> m.LowState_:
    s = m.LowState_(
        version=[1, 2],
        mode_pr=1,
        mode_machine=5,
        tick=int(rng.integers(0, 2**32)),
        wireless_remote=bytes(rng.integers(0, 256, 40, dtype=np.uint8)),
        reserve=[5, 6, 7, 8],
    )
    s.imu_state.quaternion = [float(np.float32(v)) for v in rng.normal(size=4)]
    s.imu_state.temperature = -3
    for x in s.motor_state:
        x.mode = int(rng.integers(0, 256))
        x.q, x.dq, x.ddq, x.tau_est, x.vol = (float(np.float32(v)) for v in rng.normal(size=5))
        x.temperature = [int(v) for v in rng.integers(-100, 100, 2)]
        x.sensor = [int(v) for v in rng.integers(0, 2**32, 2)]
        x.motorstate = int(rng.integers(0, 2**32))
    return s.sign()


def _random_hand_state(rng, n_press: int = 7) -> m.HandState_:
    h = m.HandState_(press_sensor_state=[m.PressSensorState_() for _ in range(n_press)], power_v=24.0, error=[1, 2])
    for x in h.motor_state:
        x.q, x.dq = (float(np.float32(v)) for v in rng.normal(size=2))
    for p in h.press_sensor_state:
        p.pressure = [float(np.float32(v)) for v in rng.normal(size=12)]
        p.lost = 3
    return h


def test_compiled_serialisation_is_byte_identical():
    rng = np.random.default_rng(0)
    cmd = m.LowCmd_(mode_machine=5)
    for c in cmd.motor_cmd:
        c.mode, c.q, c.kp = 1, float(np.float32(rng.normal())), 40.0
    cmd.sign()
    samples = [
        cmd,
        _random_low_state(rng),
        _random_hand_state(rng),
        _random_hand_state(rng, 9),
        m.HandCmd_(),
        m.IMUState_(temperature=12),
    ]
    for s in samples:
        generic = type(s).__idl__.serialize(s)
        assert s.serialize() == generic, type(s).__name__
        back = type(s).deserialize(generic)
        assert back == s, type(s).__name__


def test_received_crc_flag():
    s = _random_low_state(np.random.default_rng(2))
    data = bytearray(s.serialize())
    assert m.LowState_.deserialize(bytes(data)).wire_crc_ok
    data[200] ^= 0x01
    assert not m.LowState_.deserialize(bytes(data)).wire_crc_ok


def test_octets_are_bytes_on_the_wire():
    """The octet fields carry TK_BYTE: a LowState_ declared with types.uint8 would have another identifier."""
    from dataclasses import dataclass

    from cyclonedds.idl import IdlStruct, types
    from cyclonedds.idl import annotations as annotate

    @dataclass
    @annotate.final
    @annotate.autoid("sequential")
    class MotorCmd_(IdlStruct, typename="unitree_hg.msg.dds_.MotorCmd_"):
        mode: types.uint8
        q: types.float32
        dq: types.float32
        tau: types.float32
        kp: types.float32
        kd: types.float32
        reserve: types.uint32

    assert _hashes(MotorCmd_)[0] != _hashes(m.MotorCmd_)[0]
