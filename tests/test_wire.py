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
    assert wire.parse_channel("DIRAC_ELECTION") == (None, "DIRAC_ELECTION")
    assert wire.parse_channel("DIRAC_Z4_JOBS") == (4, "JOBS")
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


def _strict_by_reencoding(channel: str, data: bytes):
    """The reference: decode, then accept only what re-encodes to ``data``."""
    cls = wire.type_of(channel)
    try:
        msg = cls.decode(data)
    except Exception:  # noqa: BLE001 - as decode() does
        return None
    return msg if msg.encode() == data else None


def test_decode_without_reencoding_accepts_exactly_what_reencodes() -> None:
    """decode() skips the re-encoding for integers-only types (it checks the
    decoder read every byte instead): on real payloads of every topic a short
    fleet run sends, truncated, padded and with bytes changed, it accepts and
    rejects exactly what the re-encoding check does, with the same fields."""
    import dataclasses

    import numpy as np

    from dirac.jobs_stream import random_jobs
    from dirac.sim.fleet import FleetSim, Scenario, random_starts
    from dirac.world.maps import load_paper_map
    from dirac.world.zones import ZoneLayout

    grid = load_paper_map()
    layout = ZoneLayout(grid.height, grid.width, 3, 3, 1)
    rng = np.random.default_rng(3)
    sc = Scenario(grid, layout, random_starts(grid, 12, rng), [], seed=3, max_ticks=25)
    sc = dataclasses.replace(sc, jobs=random_jobs(grid, layout, 8, rng))
    sim = FleetSim(sc)
    seen: dict[str, list[tuple[str, bytes]]] = {}
    send = sim.net.send_arrays

    def keep(now, src, channel, data):
        got = seen.setdefault(wire.type_of(channel).__name__, [])
        if len(got) < 30:
            got.append((channel, data))
        return send(now, src, channel, data)

    sim.net.send_arrays = keep
    sim.run()
    assert len(seen) >= 12
    for name, payloads in seen.items():
        for channel, data in payloads:
            variants = [data, data[:-1], data[:-5], data[:9], data + b"\x00", data + b"xyz"]
            for i in rng.integers(0, len(data), size=6).tolist():
                variants.append(data[:i] + bytes([(data[i] + int(rng.integers(1, 256))) % 256]) + data[i + 1:])
            for v in variants:
                want = _strict_by_reencoding(channel, v)
                try:
                    got = wire.decode(channel, v)
                except wire.DecodeError:
                    got = None
                assert (got is None) == (want is None), (name, len(data), len(v))
                if got is not None:
                    assert got.encode() == want.encode() == v
