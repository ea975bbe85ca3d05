"""Channels, message types and strict decoding: the protocol's wire.

Channel names follow the paper's topics, one set per zone
(``DIRAC_Z4_DB_UPDATE`` ...) plus a few fleet-wide ones, so ``lcm-spy``
shows the protocol as the paper describes it. A robot subscribes only to
the zone channels of the zones it belongs to (and those it leads).

Decoding is strict: lcm-python checks the fingerprint but reads a
truncated string or byte array silently (tests/test_lcmtypes.py shows it),
so a payload is accepted only if it re-encodes to exactly its own bytes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from io import BytesIO
from typing import Any

import dirac_msgs as m

from . import fastcodec, snapshot

fastcodec.install()  # lcm-gen's bytes, fewer calls

# Per-zone topics and the type each carries.
ZONE_TOPICS: dict[str, type] = {
    "GLOBAL_TICK": m.tick_t,
    "DB_UPDATE": m.agent_state_t,
    "SNAPSHOT": m.zone_snapshot_t,
    "STATE_ACK": m.state_ack_t,
    "TICK_ACK": m.tick_ack_t,
    "ROUND_DONE": m.round_done_t,
    "JOIN": m.join_request_t,
    "RESYNC": m.resync_response_t,  # leader -> a joiner: the zone's latest snapshot
    # a member's freshest snapshot, or the previous leader's hand-over, to a
    # recovering leader (its own topic: the members, who hear RESYNC, need not hear it)
    "RECOVER_STATE": m.resync_response_t,
    "HEARTBEAT": m.heartbeat_t,  # members' busy heartbeats
    "MANDATE": m.migration_mandate_t,
    "JOBS": m.job_t,  # controller -> the leader of the zone holding the job's cell (and the super-leader)
    "LEASE": m.lease_t,  # super-leader -> the zone's leader
    # super-leader -> the robots of the zone and of its neighbours (a naming,
    # and re-announced): who may be a member by the time it matters, not the fleet
    "LEADER": m.leader_assignment_t,
}

# Fleet-wide topics.
GLOBAL_TOPICS: dict[str, type] = {
    "DIRAC_JOB_ACK": m.job_ack_t,  # leaders -> controller
    "DIRAC_JOB_DONE": m.job_done_t,  # leaders -> controller (confirmed)
    "DIRAC_ASSIGNMENTS": m.job_assignment_t,  # leaders -> controller (who took a job)
    "DIRAC_SUPER_HEARTBEAT": m.heartbeat_t,  # super-leader -> all (and per-zone lease acks)
    "DIRAC_ZONE_SUMMARY": m.zone_summary_t,  # leaders -> super-leader
    "DIRAC_MANDATE_ACK": m.mandate_ack_t,  # a zone's leader -> super-leader: it holds the mandate
    "DIRAC_ELECTION": m.election_report_t,  # robots -> super-leader
    "DIRAC_SUPER_VOTE_REQUEST": m.super_vote_request_t,
    "DIRAC_SUPER_VOTE": m.super_vote_t,
}


_MEMO_MAX = 1 << 16  # channel memos stop growing here (a fleet has zones x topics channels)
_names: dict[tuple[int, str], str] = {}  # (zone, topic) -> channel
_parsed: dict[str, tuple[int | None, str]] = {}  # channel -> (zone, topic), the protocol's channels only


def zone_channel(zone: int, topic: str) -> str:
    name = _names.get((zone, topic))
    if name is not None:
        return name
    if topic not in ZONE_TOPICS:
        raise ValueError(f"unknown zone topic {topic!r}")
    name = f"DIRAC_Z{zone}_{topic}"
    if len(_names) < _MEMO_MAX:
        _names[(zone, topic)] = name
    return name


def zone_channels(zone: int) -> list[str]:
    return [zone_channel(zone, t) for t in ZONE_TOPICS]


def parse_channel(channel: str) -> tuple[int | None, str]:
    """'DIRAC_Z4_DB_UPDATE' -> (4, 'DB_UPDATE'); 'DIRAC_ELECTION' -> (None, 'DIRAC_ELECTION').
    Raises KeyError for a channel that is not the protocol's. (Memoised:
    called for every message received.)"""
    hit = _parsed.get(channel)
    if hit is not None:
        return hit
    if channel in GLOBAL_TOPICS:
        hit = None, channel
    elif channel.startswith("DIRAC_Z"):
        head, _, topic = channel[7:].partition("_")
        if head.isdigit() and topic in ZONE_TOPICS:
            hit = int(head), topic
    if hit is None:
        raise KeyError(channel)
    if len(_parsed) < _MEMO_MAX:
        _parsed[channel] = hit
    return hit


def type_of(channel: str) -> type:
    zone, topic = parse_channel(channel)
    return GLOBAL_TOPICS[topic] if zone is None else ZONE_TOPICS[topic]


class DecodeError(ValueError):
    """A payload that is not a well-formed message of its channel's type."""


_INTEGERS = frozenset(("int8_t", "int16_t", "int32_t", "int64_t", "byte"))


def integers_only(cls: type) -> bool:
    """Is every field of ``cls`` (and of the types it nests) an integer or a
    byte, alone or in an array? Such a message re-encodes to exactly the
    bytes it was decoded from whenever the decoder read all of them: an
    integer unpacked packs back the same, a count read is the count written,
    and a short read raises (a fixed field) or is written back as short (a
    byte array at the end). Booleans, floats and strings do not round-trip
    so (2 reads as True, a float NaN may change, a string is decoded)."""
    for name in cls.__typenames__:
        if name.startswith("dirac_msgs."):
            if not integers_only(getattr(m, name.split(".", 1)[1])):
                return False
        elif name not in _INTEGERS:
            return False
    return True


_types: dict[str, type] = {}  # channel -> its type, the protocol's channels only (decode: called for every payload)
_EXACT_IF_READ = {cls: integers_only(cls) for cls in (*ZONE_TOPICS.values(), *GLOBAL_TOPICS.values())}


def decode(channel: str, data: bytes) -> Any:
    """The message on ``channel``; DecodeError for an unknown channel, a wrong
    fingerprint, a truncated or padded body: one that does not re-encode to
    exactly ``data`` (for an integers-only type, one the decoder did not read
    to its last byte, which is the same and spares the re-encoding)."""
    cls = _types.get(channel)
    if cls is None:
        try:
            cls = type_of(channel)
        except KeyError:
            raise DecodeError(f"not a DiRAC channel: {channel!r}") from None
        if len(_types) < _MEMO_MAX:
            _types[channel] = cls
    try:
        if _EXACT_IF_READ[cls]:
            buf = BytesIO(data)
            if buf.read(8) != cls._get_packed_fingerprint():
                raise ValueError("Decode error")
            msg = cls._decode_one(buf)
            exact = buf.tell() == len(data)
        else:
            msg = cls.decode(data)
            exact = msg.encode() == data
    except Exception as e:  # lcm raises ValueError or struct.error, and worse on garbage
        raise DecodeError(f"{channel}: {cls.__name__}: {e}") from None
    if not exact:
        raise DecodeError(f"{channel}: {cls.__name__}: {len(data)} bytes do not re-encode exactly")
    if cls is m.zone_snapshot_t:
        snapshot.decoded(msg, data)  # its digest checked on the bytes, once
    return msg


@dataclass
class WireStats:
    """What a receiver dropped, by reason: visible in a robot's status."""

    decoded: int = 0
    dropped: dict[str, int] = field(default_factory=dict)

    def drop(self, reason: str) -> None:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())


def decode_counted(channel: str, data: bytes, stats: WireStats) -> Any | None:
    """decode(), with a bad payload dropped and counted instead of raised."""
    try:
        msg = decode(channel, data)
    except DecodeError as e:
        reason = "channel" if "not a DiRAC channel" in str(e) else "payload"
        stats.drop(reason)
        return None
    stats.decoded += 1
    return msg
