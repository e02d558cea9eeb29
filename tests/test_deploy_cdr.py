"""The compiled XCDR1 / C layouts (hero.deploy.cdr) on structs of their own: alignment, sequences, fallbacks."""

from dataclasses import dataclass, field

import pytest
from cyclonedds.idl import IdlStruct, types
from cyclonedds.idl import annotations as annotate

from hero.deploy import cdr


@cdr.compiled()
@dataclass
@annotate.final
class Inner_(IdlStruct, typename="test.Inner_"):
    a: types.byte = 0
    b: types.float64 = 0.0
    c: types.array[types.int16, 3] = field(default_factory=lambda: [0, 0, 0])


@cdr.compiled(default_shape=(2,))
@dataclass
@annotate.final
class Outer_(IdlStruct, typename="test.Outer_"):
    flag: types.byte = 0
    items: types.sequence[Inner_] = field(default_factory=lambda: [Inner_(), Inner_()])
    tail: types.uint32 = 0


def test_alignment_matches_cyclonedds():
    o = Outer_(flag=3, items=[Inner_(1, 2.5, [1, -2, 3]), Inner_(4, -1.0, [7, 8, 9]), Inner_()], tail=77)
    generic = Outer_.__idl__.serialize(o)
    assert o.serialize() == generic
    assert Outer_.deserialize(generic) == o  # a shape (3 items) it had not seen: the generic path, then remembered
    assert Outer_.deserialize(generic) == o


def test_c_image_pads_like_a_compiler():
    # struct { uint8 a; double b; int16 c[3]; } -> a at 0, b at 8, c at 16..22, size 24 (align 8)
    img = cdr.c_image(Inner_(1, 2.0, [1, 2, 3]))
    assert len(img) == 24 and img[0] == 1 and img[1:8] == bytes(7)


def test_big_endian_data_uses_the_generic_machine():
    from cyclonedds.idl._support import Endianness

    o = Inner_(5, 1.5, [1, 2, 3])
    big = Inner_.__idl__.serialize(o, endianness=Endianness.Big)
    assert big[:2] == b"\x00\x00"
    assert Inner_.deserialize(big) == o


def test_sequences_have_no_c_image():
    with pytest.raises(TypeError, match="sequences"):
        cdr.c_image(Outer_())
