"""Compiled wire images of IDL structs: XCDR1 bytes and the C in-memory struct, through one ``struct`` format.

cyclonedds-python serialises field by field in Python (about 0.7 ms for a LowCmd_, more for a LowState_), too slow
for 500 Hz on both ends of a link. A struct made of primitives, fixed arrays, nested structs and sequences of
structs flattens to one list of primitive values; XCDR1 (little-endian, every primitive aligned to its size from the
payload start, sequences prefixed by a 32-bit length) and the C layout (natural alignment, each struct padded to
its widest member) are then a ``struct.Struct`` each, built once per shape (the lengths of the sequences).
Anything else (big-endian data, XCDR2, a shape not seen before) falls back to cyclonedds' own machine.
"""

from __future__ import annotations

import struct
from typing import Annotated, Any, get_args, get_origin, get_type_hints

from cyclonedds.idl import IdlStruct, types

from hero.deploy.crc import struct_crc

XCDR1_LE_HEADER = b"\x00\x01\x00\x00"
_PRIMITIVES = {  # annotation tag -> struct code, size
    "byte": ("B", 1),
    "uint8": ("B", 1),
    "int8": ("b", 1),
    "int16": ("h", 2),
    "uint16": ("H", 2),
    "int32": ("i", 4),
    "uint32": ("I", 4),
    "int64": ("q", 8),
    "uint64": ("Q", 8),
    "float32": ("f", 4),
    "float64": ("d", 8),
}
_SIZE = {code: size for code, size in _PRIMITIVES.values()}


class _ShapeMismatch(Exception):
    pass


class Layout:
    """The flattened form of one IDL struct class (see the module docstring)."""

    def __init__(self, cls: type):
        self.cls = cls
        self.fields: list[tuple[str, str, Any, int]] = []  # name, kind, struct code or sub-layout, count
        for name, hint in get_type_hints(cls, include_extras=True).items():
            self.fields.append((name, *_kind(hint)))
        self.fixed = all(
            k not in ("seq", "octseq") and (not isinstance(s, Layout) or s.fixed) for _, k, s, _ in self.fields
        )
        self.c_align = max(
            s.c_align if isinstance(s, Layout) else (4 if k in ("seq", "octseq") else _SIZE[s])
            for _, k, s, _ in self.fields
        )

    def format(self, pos: int, c: bool, shape: list[int]) -> tuple[str, int]:
        """The struct format from byte ``pos`` on; ``shape`` is consumed (sequence lengths, in flatten order)."""
        out = []
        if c:
            out.append("x" * (-pos % self.c_align))
            pos += -pos % self.c_align
        for _, kind, sub, n in self.fields:
            if kind == "octseq":
                n = shape.pop(0)
                out.append("x" * (-pos % 4) + f"I{n}s")
                pos += -pos % 4 + 4 + n
                continue
            if kind == "seq":
                n = shape.pop(0)
                out.append("x" * (-pos % 4) + "I")
                pos += -pos % 4 + 4
            if kind in ("struct", "structs", "seq"):
                for _ in range(n):
                    f, pos = sub.format(pos, c, shape)
                    out.append(f)
                continue
            size = _SIZE[sub]
            out.append("x" * (-pos % size))
            pos += -pos % size
            out.append(f"{n}s" if kind == "octets" else (f"{n}{sub}" if n > 1 else sub))
            pos += size * n
        if c:
            out.append("x" * (-pos % self.c_align))
            pos += -pos % self.c_align
        return "".join(out), pos

    @property
    def leaf(self) -> bool:
        """Only primitives and primitive arrays: flattened and built by one expression each."""
        return all(k in ("prim", "prims", "octets") for _, k, _, _ in self.fields)  # (no octseq: it has a shape)

    @property
    def width(self) -> int:
        """Number of flat values of a leaf struct."""
        return sum(n if k == "prims" else 1 for _, k, _, n in self.fields)

    def leaf_values(self, var: str) -> str:
        """A tuple-display body listing a leaf struct's values, the struct being ``var``."""
        return ", ".join(f"*{var}.{name}" if k == "prims" else f"{var}.{name}" for name, k, _, _ in self.fields)

    def leaf_build(self, base: str, ns: dict) -> str:
        """An expression constructing a leaf struct from ``v[base + k]``."""
        ns[f"C_{id(self)}"] = self.cls
        args, k = [], 0
        for _, kind, _, n in self.fields:
            if kind == "prims":
                args.append(f"list(v[{base}+{k}:{base}+{k + n}])")
                k += n
            else:
                args.append(f"v[{base}+{k}]")
                k += 1
        return f"C_{id(self)}({', '.join(args)})"

    def compile(self) -> None:
        """Generate ``flatten(obj, out, shape)`` and ``build(values, i, shape) -> (obj, i)`` for this class."""
        ns: dict = {"_ShapeMismatch": _ShapeMismatch, f"C_{id(self)}": self.cls}
        fl = ["def flatten(o, out, shape):"]
        bd = ["def build(v, i, shape):"]
        args = []
        for j, (name, kind, sub, n) in enumerate(self.fields):
            a = f"a{j}"
            args.append(a)
            if kind in ("prim", "octets"):
                fl.append(f"    out.append(o.{name})")
                bd.append(f"    {a} = v[i]; i += 1")
            elif kind == "prims":
                fl.append(f"    out.extend(o.{name})")
                bd.append(f"    {a} = list(v[i:i+{n}]); i += {n}")
            elif kind == "octseq":
                fl.append(f"    shape.append(len(o.{name})); out.append(len(o.{name})); out.append(bytes(o.{name}))")
                bd.append("    n = shape.pop(0)")
                bd.append("    if v[i] != n: raise _ShapeMismatch")
                bd.append(f"    {a} = v[i + 1]; i += 2")
            elif kind == "struct":
                ns[f"F{j}"], ns[f"B{j}"] = sub.flatten, sub.build
                fl.append(f"    F{j}(o.{name}, out, shape)")
                bd.append(f"    {a}, i = B{j}(v, i, shape)")
            else:
                if kind == "seq":
                    fl.append(f"    shape.append(len(o.{name})); out.append(len(o.{name}))")
                    bd.append("    n = shape.pop(0)")
                    bd.append("    if v[i] != n: raise _ShapeMismatch")
                    bd.append("    i += 1")
                    count = "n"
                else:
                    count = str(n)
                if sub.leaf:
                    fl.append(f"    for e in o.{name}: out.extend(({sub.leaf_values('e')},))")
                    w = sub.width
                    bd.append(f"    {a} = [{sub.leaf_build('j', ns)} for j in range(i, i + {count} * {w}, {w})]")
                    bd.append(f"    i += {count} * {w}")
                else:
                    ns[f"F{j}"], ns[f"B{j}"] = sub.flatten, sub.build
                    fl.append(f"    for e in o.{name}: F{j}(e, out, shape)")
                    bd.append(f"    {a} = []")
                    bd.append(f"    for _ in range({count}):")
                    bd.append(f"        e, i = B{j}(v, i, shape); {a}.append(e)")
        bd.append(f"    return C_{id(self)}({', '.join(args)}), i")
        exec("\n".join(fl) + "\n\n" + "\n".join(bd), ns)  # noqa: S102 - source built from IDL annotations only
        self.flatten, self.build = ns["flatten"], ns["build"]


def _kind(hint) -> tuple[str, Any, int]:
    meta = get_args(hint)[1] if get_origin(hint) is Annotated else hint
    if isinstance(meta, str) and meta in _PRIMITIVES:
        return "prim", _PRIMITIVES[meta][0], 1
    if isinstance(meta, (types.array, types.sequence)):
        k, sub, _ = _kind(meta.subtype)
        if isinstance(meta, types.sequence):
            if k == "struct" and meta.max_length is None:
                return "seq", sub, 0
            if k == "prim" and get_origin(meta.subtype) is Annotated and get_args(meta.subtype)[1] in ("byte", "uint8"):
                return "octseq", "B", 0
        elif k == "prim":
            octet = get_origin(meta.subtype) is Annotated and get_args(meta.subtype)[1] in ("byte", "uint8")
            return ("octets" if octet else "prims"), sub, meta.length
        elif k == "struct":
            return "structs", sub, meta.length
    if isinstance(meta, type) and issubclass(meta, IdlStruct):
        return "struct", layout_of(meta), 1
    raise TypeError(f"{hint!r} has no compiled layout")


_LAYOUTS: dict[type, Layout] = {}
_STRUCTS: dict[tuple[type, tuple[int, ...], bool], struct.Struct] = {}


def layout_of(cls: type) -> Layout:
    if cls not in _LAYOUTS:
        layout = Layout(cls)
        layout.compile()
        _LAYOUTS[cls] = layout
    return _LAYOUTS[cls]


def _struct_for(cls: type, shape: tuple[int, ...], c: bool) -> struct.Struct:
    key = (cls, shape, c)
    s = _STRUCTS.get(key)
    if s is None:
        fmt, _ = layout_of(cls).format(0, c, list(shape))
        s = _STRUCTS[key] = struct.Struct("<" + fmt)
    return s


def flatten(obj: Any) -> tuple[list, tuple[int, ...]]:
    values: list = []
    shape: list[int] = []
    layout_of(type(obj)).flatten(obj, values, shape)
    return values, tuple(shape)


def encode(obj: Any) -> bytes:
    """XCDR1 little-endian bytes with the encapsulation header, as cyclonedds writes them."""
    values, shape = flatten(obj)
    return XCDR1_LE_HEADER + _struct_for(type(obj), shape, False).pack(*values)


def decode(cls: type, data: bytes, shape: tuple[int, ...]) -> Any | None:
    """The sample in ``data`` (with header), or None when it is not little-endian XCDR1 of this ``shape``.

    A CRC-guarded sample also gets ``wire_crc_ok``: whether its CRC matched its contents as received."""
    s = _struct_for(cls, shape, False)
    if bytes(data[:2]) != XCDR1_LE_HEADER[:2] or len(data) < 4 + s.size:
        return None
    values = s.unpack_from(data, 4)
    try:
        obj = layout_of(cls).build(values, 0, list(shape))[0]
    except _ShapeMismatch:
        return None
    if getattr(cls, "_crc_guarded", False):
        obj.wire_crc_ok = struct_crc(_struct_for(cls, shape, True).pack(*values)) == values[-1]
    return obj


def received_crc_ok(obj: Any) -> bool:
    """Whether a received CRC-guarded sample's CRC matched (as decoded, or recomputed when the generic path ran)."""
    ok = getattr(obj, "wire_crc_ok", None)
    return obj.crc_ok() if ok is None else ok


def encode_signed(obj: Any) -> bytes:
    """Set a CRC-guarded sample's ``crc`` for its contents and return its XCDR1 bytes (one flatten for both)."""
    values, shape = flatten(obj)
    cls = type(obj)
    crc = struct_crc(_struct_for(cls, shape, True).pack(*values))
    values[-1] = obj.crc = crc
    return XCDR1_LE_HEADER + _struct_for(cls, shape, False).pack(*values)


def c_image(obj: Any) -> bytes:
    """The struct as a C program holds it in memory: little-endian, natural alignment, zero padding."""
    values, shape = flatten(obj)
    if not layout_of(type(obj)).fixed:
        raise TypeError(f"{type(obj).__name__} has sequences; it has no fixed C image")
    return _struct_for(type(obj), shape, True).pack(*values)


def compiled(default_shape: tuple[int, ...] = ()):
    """Class decorator: serialise/deserialise an IDL struct through its compiled layout.

    ``default_shape`` gives the sequence lengths a received sample is first tried with (the last shape seen is
    tried first after that); methods are attached rather than inherited because cyclonedds' XTypes builder treats
    every base class as IDL."""

    def wrap(cls: type) -> type:
        generic_serialize, generic_deserialize = cls.serialize, cls.deserialize.__func__
        last = {"shape": tuple(default_shape)}

        def serialize(self, buffer=None, endianness=None, use_version_2=None) -> bytes:
            if buffer is not None or endianness is not None or use_version_2:
                return generic_serialize(self, buffer=buffer, endianness=endianness, use_version_2=use_version_2)
            return encode(self)

        def deserialize(klass, data: bytes, has_header: bool = True, use_version_2=None):
            obj = decode(klass, data, last["shape"]) if has_header and not use_version_2 else None
            if obj is None:
                obj = generic_deserialize(klass, data, has_header=has_header, use_version_2=use_version_2)
                last["shape"] = flatten(obj)[1]
            return obj

        cls.serialize, cls.deserialize = serialize, classmethod(deserialize)
        return cls

    return wrap


def crc_guarded(cls: type) -> type:
    """Class decorator for a fixed struct whose last field ``crc`` is the CRC-32 of the rest of its C image."""
    layout = layout_of(cls)
    if not layout.fixed or layout.fields[-1][:2] != ("crc", "prim"):
        raise TypeError(f"{cls.__name__} is not a fixed struct ending in a crc field")

    def compute_crc(self) -> int:
        return struct_crc(c_image(self))

    def sign(self):
        """Set ``crc`` for the current contents; returns self."""
        self.crc = compute_crc(self)
        return self

    def crc_ok(self) -> bool:
        return self.crc == compute_crc(self)

    cls.c_layout, cls.compute_crc, cls.sign, cls.crc_ok = c_image, compute_crc, sign, crc_ok
    cls._crc_guarded = True
    return cls
