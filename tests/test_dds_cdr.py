"""dds_cdr, the fast CDR path: the very bytes cyclonedds' serializer writes, for
every message type, back to the exact LCM bytes; other encodings through
cyclonedds; malformed samples refused as MappingError only."""

from __future__ import annotations

import random

import pytest

import dirac_msgs
from dirac.protocol import wire

try:
    from cyclonedds.idl._support import Endianness

    from dirac.transport import dds_cdr, dds_types
except Exception as e:  # the wheel's C library cannot load here
    pytest.skip(f"cyclonedds cannot load: {e}", allow_module_level=True)

from dirac_traffic import all_types, channel_for, every_type_traffic, synthetic


def cases():
    out = list(every_type_traffic())
    out += [(channel_for(n), synthetic(n, k).encode()) for n in all_types() for k in (0, 5)]
    empty = dirac_msgs.zone_snapshot_t()  # every sequence empty, strings empty
    empty.digest = bytes(32)
    out.append((wire.zone_channel(0, "SNAPSHOT"), empty.encode()))
    return out


def cyclone_bytes(r, data, **kw):
    ser = r.to_sample(data).serialize(**kw)
    return ser.ljust((len(ser) + 3) & ~3, b"\0")  # as cyclonedds' DataWriter.write pads it


def test_same_bytes_as_cyclonedds_and_back():
    for channel, data in cases():
        r = dds_types.route(channel)
        cdr = dds_cdr.to_cdr(r, data)
        assert cdr == cyclone_bytes(r, data), channel
        assert dds_cdr.from_cdr(r, cdr) == data, channel


def test_other_encodings_go_through_cyclonedds():
    for channel, data in cases():
        r = dds_types.route(channel)
        big = cyclone_bytes(r, data, endianness=Endianness.Big)
        assert big[:2] != dds_cdr.HEADER[:2]
        assert dds_cdr.from_cdr(r, big) == data, channel


def test_mutated_samples_are_refused_or_valid():
    """A flipped, cut or lengthened sample maps to MappingError or to a message
    the node's strict decoder accepts: never to another exception."""
    rng = random.Random(4)
    refused = 0
    for channel, data in cases():
        r = dds_types.route(channel)
        cdr = bytearray(dds_cdr.to_cdr(r, data))
        for _ in range(60):
            bad = bytearray(cdr)
            how = rng.random()
            if how < 0.4:
                bad[rng.randrange(2, len(bad))] = rng.randrange(256)  # the header kept: the fast path
            elif how < 0.7:
                bad = bad[:rng.randrange(4, len(bad))]
            else:
                pos = rng.randrange(4, len(bad) - 3) & ~3
                bad[pos:pos + 4] = rng.choice([b"\xff\xff\xff\x7f", b"\x00\x80\x00\x00", b"\x01\x00\x00\x00"])
            try:
                out = dds_cdr.from_cdr(r, bytes(bad))
            except dds_types.MappingError:
                refused += 1
                continue
            if r.type is not None:
                wire.decode(channel, out)
    assert refused > 0
