"""The LCM messages as DDS IDL structs with ROS 2 naming, and the channel <-> topic map.

The IDL classes are generated at import time from the LCM classes of
``dirac_msgs`` (their ``__slots__``, ``__typenames__``, ``__dimensions__``), so
they cannot go stale: a field added to a ``.lcm`` file is on the DDS wire at
the next build. ``agent_state_t`` becomes ``dirac_msgs::msg::dds_::AgentState_``
and every field keeps its LCM name, in order, with these types:

    LCM                     IDL (cyclonedds.idl.types)
    int8/16/32/64_t         int8 / int16 / int32 / int64
    byte                    byte (octet)
    boolean, float, double  bool, float32, float64
    string                  str (unbounded)
    T x[N] (N a number)     array[T, N] (read and written as bytes for byte)
    T x[n_x] (n_x a field)  sequence[T]; the count field n_x is *dropped*, as a
                            ROS 2 message would have it: it is len(x) again on the
                            way back (a count shared by several arrays requires
                            them to be of equal length, else the sample is invalid)
    dirac_msgs.other_t      the IDL struct of other_t

Channels (``dirac.protocol.wire``) map one to one onto ROS 2 topics:

    DIRAC_Z4_DB_UPDATE  <->  rt/dirac/zone_4/db_update   (typed: AgentState_)
    DIRAC_ELECTION      <->  rt/dirac/election           (typed: ElectionReport_)
    DIRAC_HAL_CMD       <->  rt/dirac/raw/DIRAC_HAL_CMD  (RawMessage_: the LCM bytes)

Any other channel (not the protocol's, or not in its canonical spelling, such
as ``DIRAC_Z04_DB_UPDATE``) is carried opaque on ``rt/dirac/raw/<channel>``
so that nothing published is lost; its name must be ``[A-Za-z0-9_]+``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Callable

import dirac_msgs
from cyclonedds.idl import IdlStruct, make_idl_struct
from cyclonedds.idl import types as t

from ..protocol import wire

PACKAGE = "dirac_msgs"
RAW_PREFIX = "rt/dirac/raw/"
_RAW_NAME = re.compile(r"[A-Za-z0-9_]+")

_SCALARS: dict[str, Any] = {
    "int8_t": t.int8, "int16_t": t.int16, "int32_t": t.int32, "int64_t": t.int64,
    "byte": t.byte, "boolean": bool, "float": t.float32, "double": t.float64, "string": str,
}


class MappingError(ValueError):
    """A sample that does not map back to a valid LCM message."""


def ros_name(lcm_name: str) -> str:
    """'agent_state_t' -> 'AgentState' (CamelCase, without the _t)."""
    base = lcm_name[:-2] if lcm_name.endswith("_t") else lcm_name
    return "".join(part.capitalize() for part in base.split("_"))


def dds_typename(ros: str) -> str:
    return f"{PACKAGE}::msg::dds_::{ros}_"


@dataclass(frozen=True)
class Field:
    name: str
    lcm_type: str  # 'int32_t', 'dirac_msgs.job_t'...
    dims: tuple[int | str, ...]  # () for a scalar


@dataclass(frozen=True)
class IdlType:
    """One LCM type and its IDL twin, with the two conversions."""

    lcm: type
    idl: type[IdlStruct]
    fields: tuple[Field, ...]  # the IDL's fields: the LCM's minus the count fields
    counts: dict[str, tuple[str, ...]]  # count field -> the arrays it sizes
    to_idl: Callable[[Any], IdlStruct]
    to_lcm: Callable[[IdlStruct], Any]


def lcm_fields(cls: type) -> tuple[tuple[Field, ...], dict[str, tuple[str, ...]]]:
    fields = [Field(n, ty, tuple(d) if d else ())
              for n, ty, d in zip(cls.__slots__, cls.__typenames__, cls.__dimensions__)]
    counts: dict[str, list[str]] = {}
    for f in fields:
        for d in f.dims:
            if isinstance(d, str):
                counts.setdefault(d, []).append(f.name)
    kept = tuple(f for f in fields if f.name not in counts)
    return kept, {k: tuple(v) for k, v in counts.items()}


_TYPES: dict[str, IdlType] = {}  # LCM type name -> its IDL twin


def idl_type(lcm_name: str) -> IdlType:
    """The IDL twin of ``dirac_msgs.<lcm_name>`` (made once)."""
    hit = _TYPES.get(lcm_name)
    if hit is None:
        hit = _TYPES[lcm_name] = _make(getattr(dirac_msgs, lcm_name))
    return hit


def _element(lcm_type: str) -> Any:
    if lcm_type.startswith(PACKAGE + "."):
        return idl_type(lcm_type.split(".", 1)[1]).idl
    return _SCALARS[lcm_type]


def _annotation(f: Field) -> Any:
    ann = _element(f.lcm_type)
    if not f.dims:
        return ann
    (d,) = f.dims  # (_converter refuses more dimensions)
    if isinstance(d, int):
        return t.array[ann, d]
    return t.sequence[ann]


def _make(cls: type) -> IdlType:
    fields, counts = lcm_fields(cls)
    for f in fields:
        if len(f.dims) > 1:  # none yet; the count of an inner dimension would not survive len()
            raise NotImplementedError(f"{cls.__name__}.{f.name}: multi-dimensional arrays have no DDS mapping yet")
    ros = ros_name(cls.__name__)
    idl = make_idl_struct(f"{ros}_", dds_typename(ros), {f.name: _annotation(f) for f in fields})
    to = [(f.name, _converter(f, False)) for f in fields]
    back = [(f.name, _converter(f, True)) for f in fields]
    sized = tuple(counts.items())

    def to_idl(msg: Any) -> IdlStruct:
        return idl(**{name: conv(getattr(msg, name)) for name, conv in to})

    def to_lcm(sample: IdlStruct) -> Any:
        msg = cls()
        for name, conv in back:
            setattr(msg, name, conv(getattr(sample, name)))
        for count, names in sized:
            lengths = {len(getattr(msg, n)) for n in names}
            if len(lengths) != 1:
                raise MappingError(f"{cls.__name__}: {', '.join(names)} differ in length ({count})")
            setattr(msg, count, lengths.pop())
        return msg

    return IdlType(cls, idl, fields, counts, to_idl, to_lcm)


def _converter(f: Field, back: bool) -> Callable[[Any], Any]:
    """Value conversion for field ``f``, LCM -> IDL (or IDL -> LCM when ``back``)."""
    fixed = f.dims[0] if f.dims and isinstance(f.dims[0], int) else None
    if f.lcm_type.startswith(PACKAGE + "."):
        sub = idl_type(f.lcm_type.split(".", 1)[1])
        one = sub.to_lcm if back else sub.to_idl
        if not f.dims:
            return one
        return lambda v: _sized([one(x) for x in v], fixed)
    if not f.dims:
        return _identity
    if f.lcm_type == "byte":
        return lambda v: _sized(bytes(v), fixed)
    return lambda v: _sized(list(v), fixed)


def _identity(v: Any) -> Any:
    return v


def _sized(v: Any, fixed: int | None) -> Any:
    if fixed is not None and len(v) != fixed:
        raise MappingError(f"array of {len(v)} elements, {fixed} expected")
    return v


RawMessage = make_idl_struct("RawMessage_", dds_typename("RawMessage"), {"data": t.sequence[t.byte]})


@dataclass(frozen=True)
class Route:
    """Where a channel goes on DDS: its topic, and its IDL type (None: raw)."""

    channel: str
    topic: str
    kind: str  # the wire topic ('DB_UPDATE', 'DIRAC_ELECTION') or 'RAW': picks the QoS
    type: IdlType | None

    @property
    def idl(self) -> type[IdlStruct]:
        return RawMessage if self.type is None else self.type.idl

    def to_sample(self, data: bytes) -> IdlStruct:
        """The IDL sample of LCM ``data``; wire.DecodeError if it is not a valid message."""
        if self.type is None:
            return RawMessage(data=bytes(data))
        return self.type.to_idl(wire.decode(self.channel, data))

    def to_bytes(self, sample: IdlStruct) -> bytes:
        """The LCM bytes of ``sample``; MappingError if there are none."""
        if self.type is None:
            return bytes(sample.data)
        try:
            return self.type.to_lcm(sample).encode()
        except MappingError:
            raise
        except Exception as e:  # struct.error, a None where LCM wants a value...
            raise MappingError(f"{self.topic}: {e}") from None


_ZONE_LOWER = {topic.lower(): topic for topic in wire.ZONE_TOPICS}
_GLOBAL_LOWER = {name[len("DIRAC_"):].lower(): name for name in wire.GLOBAL_TOPICS}
_ROUTES: dict[str, Route] = {}
_MEMO_MAX = 1 << 16


def typed(channel: str) -> tuple[int | None, str] | None:
    """(zone, wire topic) for a protocol channel in its canonical spelling, else None."""
    try:
        zone, topic = wire.parse_channel(channel)
    except KeyError:
        return None
    if zone is not None and wire.zone_channel(zone, topic) != channel:
        return None  # 'DIRAC_Z04_...': not the name zone_channel gives; raw, so it maps back
    return zone, topic


def route(channel: str) -> Route:
    """The route of ``channel``; MappingError for a name no DDS topic can carry."""
    hit = _ROUTES.get(channel)
    if hit is not None:
        return hit
    parsed = typed(channel)
    if parsed is None:
        if not _RAW_NAME.fullmatch(channel):
            raise MappingError(f"channel {channel!r}: only [A-Za-z0-9_] names are carried on DDS")
        hit = Route(channel, RAW_PREFIX + channel, "RAW", None)
    else:
        zone, topic = parsed
        ty = idl_type(wire.type_of(channel).__name__)
        if zone is None:
            hit = Route(channel, f"rt/dirac/{topic[len('DIRAC_'):].lower()}", topic, ty)
        else:
            hit = Route(channel, f"rt/dirac/zone_{zone}/{topic.lower()}", topic, ty)
    if len(_ROUTES) < _MEMO_MAX:
        _ROUTES[channel] = hit
    return hit


def channel_of(topic: str) -> str:
    """The inverse of ``route(channel).topic``; MappingError for a topic not DiRAC's."""
    channel = _channel_of(topic)
    if channel is None or route(channel).topic != topic:
        raise MappingError(f"not a DiRAC topic: {topic!r}")
    return channel


def _channel_of(topic: str) -> str | None:
    if topic.startswith(RAW_PREFIX):
        return topic[len(RAW_PREFIX):]
    if not topic.startswith("rt/dirac/"):
        return None
    rest = topic[len("rt/dirac/"):]
    if rest in _GLOBAL_LOWER:
        return _GLOBAL_LOWER[rest]
    head, _, name = rest.partition("/")
    if head.startswith("zone_") and head[5:].isdigit() and name in _ZONE_LOWER:
        return wire.zone_channel(int(head[5:]), _ZONE_LOWER[name])
    return None
