"""Channels and strict decoding (dirac/protocol/wire.py)."""
import dirac_msgs as m
import pytest
from hypothesis import given, settings, strategies as st

from dirac.protocol import wire


def tick(members=(1, 2, 3)) -> bytes:
    t = m.tick_t()
    t.zone, t.leader_id, t.term, t.tick = 4, 7, 3, 10
    t.members, t.n_members = list(members), len(members)
    return t.encode()


def test_zone_channels_follow_the_papers_topics():
    assert wire.zone_channel(4, "DB_UPDATE") == "DIRAC_Z4_DB_UPDATE"
    assert wire.parse_channel("DIRAC_Z12_GLOBAL_TICK") == (12, "GLOBAL_TICK")
    assert wire.parse_channel("DIRAC_JOBS") == (None, "DIRAC_JOBS")
    assert wire.type_of("DIRAC_Z0_SNAPSHOT") is m.zone_snapshot_t
    with pytest.raises(ValueError):
        wire.zone_channel(1, "NOPE")
    for bad in ("DIRAC_Z_TICK", "DIRAC_ZX_DB_UPDATE", "OTHER", "DIRAC_Z4_NOPE"):
        with pytest.raises(KeyError):
            wire.parse_channel(bad)


def test_round_trip():
    msg = wire.decode("DIRAC_Z4_GLOBAL_TICK", tick())
    assert (msg.zone, msg.leader_id, msg.term, msg.tick, msg.members) == (4, 7, 3, 10, (1, 2, 3))


@pytest.mark.parametrize("mangle", [
    lambda d: d[:-1],  # truncated
    lambda d: d[:-5],
    lambda d: d + b"\0",  # padded
    lambda d: b"\xff" * 8 + d[8:],  # wrong fingerprint
    lambda d: b"",
])
def test_bad_payloads_are_refused(mangle):
    with pytest.raises(wire.DecodeError):
        wire.decode("DIRAC_Z4_GLOBAL_TICK", mangle(tick()))


def test_payload_of_another_type_is_refused():
    ack = m.state_ack_t().encode()
    with pytest.raises(wire.DecodeError, match="tick_t"):
        wire.decode("DIRAC_Z4_GLOBAL_TICK", ack)


def test_decode_counted_counts_by_reason():
    stats = wire.WireStats()
    assert wire.decode_counted("DIRAC_Z4_GLOBAL_TICK", tick(), stats).tick == 10
    assert wire.decode_counted("DIRAC_Z4_GLOBAL_TICK", tick()[:-2], stats) is None
    assert wire.decode_counted("NOT_OURS", tick(), stats) is None
    assert (stats.decoded, stats.dropped, stats.dropped_total) == (1, {"payload": 1, "channel": 1}, 2)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200), st.sampled_from(sorted(wire.ZONE_TOPICS)))
def test_garbage_never_crashes(data, topic):
    stats = wire.WireStats()
    msg = wire.decode_counted(wire.zone_channel(2, topic), data, stats)
    assert (msg is None) == (stats.dropped_total == 1)
