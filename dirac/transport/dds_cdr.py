"""A fast path between LCM messages and the CDR bytes of their IDL twins.

cyclonedds' own (de)serializer walks a generic machine per field in Python;
for a 30-member zone snapshot that is ~1 ms each way, more than the rest of
a robot's handling of it. This codec packs and unpacks the same bytes from
and to the LCM objects directly, with one ``struct`` call per scalar or
array: plain little-endian CDR (XCDR1, encapsulation ``00 01``), every
primitive aligned to its size from the end of the 4-byte header, sequences as
a uint32 count then the elements, strings with their NUL, the whole padded to
a multiple of 4 as cyclonedds' writer pads it. Tests compare its bytes with
cyclonedds' for every message; a sample in any other encoding (big-endian,
XCDR2 from another implementation) goes through cyclonedds instead.
"""

from __future__ import annotations

import struct
from typing import Any, Callable

import dirac_msgs

from ..protocol import wire
from .dds_types import PACKAGE, Field, MappingError, Route, lcm_fields

HEADER = b"\x00\x01\x00\x00"
_PRIM = {"int8_t": "b", "int16_t": "h", "int32_t": "i", "int64_t": "q", "byte": "B",
         "boolean": "?", "float": "f", "double": "d"}
_U32 = struct.Struct("<I")

Enc = Callable[[Any, bytearray], None]
Dec = Callable[[bytes, int], tuple[Any, int]]  # (value, new offset); offsets count from the header's end


def _pad(out: bytearray, size: int) -> None:
    k = (4 - len(out)) % size  # len(out) - 4 is the offset past the header
    if k:
        out += b"\0" * k


def _at(off: int, size: int) -> int:
    return off + (-off) % size


class Codec:
    """CDR <-> LCM object for one LCM type."""

    def __init__(self, cls: type) -> None:
        self.cls = cls
        fields, counts = lcm_fields(cls)
        self._enc = [(f.name, _field_enc(f)) for f in fields]
        self._dec = [(f.name, _field_dec(f)) for f in fields]
        self._counts = tuple(counts.items())

    def encode(self, msg: Any) -> bytes:
        """The CDR sample (header included, padded) of LCM message ``msg``."""
        out = bytearray(HEADER)
        self.enc_into(msg, out)
        _pad(out, 4)
        return bytes(out)

    def enc_into(self, msg: Any, out: bytearray) -> None:
        for name, enc in self._enc:
            enc(getattr(msg, name), out)

    def decode(self, data: bytes) -> Any:
        """The LCM message of CDR ``data``; MappingError if it is not one."""
        if data[:2] != HEADER[:2]:
            raise MappingError("not plain little-endian CDR")
        try:
            msg, _ = self.dec_from(memoryview(data)[4:], 0)
        except (struct.error, UnicodeDecodeError, IndexError, ValueError) as e:
            raise MappingError(f"{self.cls.__name__}: {e}") from None
        return msg

    def dec_from(self, buf: memoryview, off: int) -> tuple[Any, int]:
        msg = self.cls()
        for name, dec in self._dec:
            value, off = dec(buf, off)
            setattr(msg, name, value)
        for count, names in self._counts:
            lengths = {len(getattr(msg, n)) for n in names}
            if len(lengths) != 1:
                raise MappingError(f"{self.cls.__name__}: {', '.join(names)} differ in length ({count})")
            setattr(msg, count, lengths.pop())
        return msg, off


_CODECS: dict[str, Codec] = {}


def codec(lcm_name: str) -> Codec:
    hit = _CODECS.get(lcm_name)
    if hit is None:
        hit = _CODECS[lcm_name] = Codec(getattr(dirac_msgs, lcm_name))
    return hit


def _sub(f: Field) -> Codec | None:
    return codec(f.lcm_type.split(".", 1)[1]) if f.lcm_type.startswith(PACKAGE + ".") else None


def _field_enc(f: Field) -> Enc:
    sub, fixed = _sub(f), f.dims[0] if f.dims and isinstance(f.dims[0], int) else None
    if f.lcm_type == "string":
        return _enc_string
    if sub is not None:
        if not f.dims:
            return sub.enc_into

        def enc_structs(v: Any, out: bytearray) -> None:
            _check(v, fixed)
            if fixed is None:
                _pad(out, 4)
                out += _U32.pack(len(v))
            for x in v:
                sub.enc_into(x, out)
        return enc_structs
    code = _PRIM[f.lcm_type]
    size = struct.calcsize(code)
    one = struct.Struct("<" + code)
    if not f.dims:
        def enc_scalar(v: Any, out: bytearray) -> None:
            _pad(out, size)
            out += one.pack(v)
        return enc_scalar

    def enc_array(v: Any, out: bytearray) -> None:
        _check(v, fixed)
        if fixed is None:
            _pad(out, 4)
            out += _U32.pack(len(v))
            if not v:
                return
        _pad(out, size)
        out += bytes(v) if code == "B" else struct.pack(f"<{len(v)}{code}", *v)
    return enc_array


def _enc_string(v: str, out: bytearray) -> None:
    b = v.encode("utf-8")
    _pad(out, 4)
    out += _U32.pack(len(b) + 1)
    out += b
    out += b"\0"


def _check(v: Any, fixed: int | None) -> None:
    if fixed is not None and len(v) != fixed:
        raise MappingError(f"array of {len(v)} elements, {fixed} expected")


def _field_dec(f: Field) -> Dec:
    sub, fixed = _sub(f), f.dims[0] if f.dims and isinstance(f.dims[0], int) else None
    if f.lcm_type == "string":
        return _dec_string
    if sub is not None:
        if not f.dims:
            return sub.dec_from

        def dec_structs(buf: memoryview, off: int) -> tuple[Any, int]:
            n, off = _count(buf, off, fixed)
            items = []
            for _ in range(n):
                x, off = sub.dec_from(buf, off)
                items.append(x)
            return items, off
        return dec_structs
    code = _PRIM[f.lcm_type]
    size = struct.calcsize(code)
    one = struct.Struct("<" + code)
    if not f.dims:
        def dec_scalar(buf: memoryview, off: int) -> tuple[Any, int]:
            off = _at(off, size)
            return one.unpack_from(buf, off)[0], off + size
        return dec_scalar

    def dec_array(buf: memoryview, off: int) -> tuple[Any, int]:
        n, off = _count(buf, off, fixed)
        if n == 0:
            return (b"" if code == "B" else []), off
        off = _at(off, size)
        end = off + n * size
        if end > len(buf):
            raise MappingError(f"array of {n} runs past the end")
        if code == "B":
            return bytes(buf[off:end]), end
        return list(struct.unpack_from(f"<{n}{code}", buf, off)), end
    return dec_array


def _count(buf: memoryview, off: int, fixed: int | None) -> tuple[int, int]:
    if fixed is not None:
        return fixed, off
    off = _at(off, 4)
    n = _U32.unpack_from(buf, off)[0]
    if n > len(buf):  # every element takes at least a byte
        raise MappingError(f"sequence of {n} in {len(buf)} bytes")
    return n, off + 4


def _dec_string(buf: memoryview, off: int) -> tuple[str, int]:
    off = _at(off, 4)
    n = _U32.unpack_from(buf, off)[0]
    off += 4
    if n < 1 or off + n > len(buf) or buf[off + n - 1] != 0:
        raise MappingError("bad string")
    return bytes(buf[off:off + n - 1]).decode("utf-8"), off + n


def to_cdr(r: Route, data: bytes) -> bytes:
    """The CDR sample of LCM ``data`` on route ``r``; wire.DecodeError if it is not a valid message."""
    if r.type is None:  # RawMessage_: sequence<octet>
        out = bytearray(HEADER)
        out += _U32.pack(len(data))
        out += data
        _pad(out, 4)
        return bytes(out)
    return codec(r.type.lcm.__name__).encode(wire.decode(r.channel, data))


def from_cdr(r: Route, cdr: bytes) -> bytes:
    """The LCM bytes of CDR sample ``cdr`` on route ``r``; MappingError if there are none."""
    if cdr[:2] != HEADER[:2]:
        return r.to_bytes(r.idl.deserialize(cdr))  # another encoding: cyclonedds reads them all
    if r.type is None:
        try:
            n, off = _count(memoryview(cdr)[4:], 0, None)
        except struct.error:
            raise MappingError("raw sample without its count") from None
        if off + n > len(cdr) - 4:
            raise MappingError("raw sample shorter than its count")
        return bytes(cdr[4 + off:4 + off + n])
    msg = codec(r.type.lcm.__name__).decode(cdr)
    try:
        return msg.encode()
    except (struct.error, ValueError) as e:  # e.g. a sequence longer than its int16 count can say
        raise MappingError(f"{r.topic}: {e}") from None
