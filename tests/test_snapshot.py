"""Snapshots: one encode seals and sends; a received one is checked on its bytes."""

from __future__ import annotations

import dirac_msgs as m
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dirac.protocol import snapshot as snap
from dirac.protocol.wire import DecodeError, decode, zone_channel

CHANNEL = zone_channel(3, "SNAPSHOT")


def state(robot: int, cell: int) -> m.agent_state_t:
    s = m.agent_state_t()
    s.robot_id, s.zone, s.term, s.tick, s.cell, s.intent, s.goal = robot, 3, 7, 11, cell, cell, -1
    s.job_id = s.reached_job = s.evict_cell = -1
    return s


def sealed(cells: list[int], done: list[tuple[int, int, int]] = ()) -> snap.Sealed:
    states = [state(r, c) for r, c in enumerate(cells)]
    blocked = [snap.Blocked(r, c + 1) for r, c in enumerate(cells[:2])]
    return snap.build_sealed(3, 0, 7, 11, states, [], [], blocked, [1], done)


@given(st.lists(st.integers(0, 10_000), max_size=12),
       st.lists(st.tuples(st.integers(0, 99), st.integers(0, 9), st.integers(0, 50)), max_size=4))
@settings(max_examples=60, deadline=None)
def test_the_one_encoding_is_the_sealed_snapshots_own(cells: list[int], done: list[tuple[int, int, int]]) -> None:
    s, data = sealed(cells, done)
    assert data == s.encode()
    assert s.digest == snap.digest_of(s) == snap.wire_digest(data) and len(s.digest) == snap.DIGEST_BYTES
    assert snap.intact(decode(CHANNEL, data))


def test_a_changed_field_changes_the_digest() -> None:
    a, b = sealed([5, 9]).snapshot, sealed([5, 10]).snapshot
    assert a.digest != b.digest


def test_a_received_snapshot_with_a_wrong_digest_is_not_intact() -> None:
    s, data = sealed([5, 9, 40])
    bad = bytearray(data)
    bad[-1] ^= 1  # the digest's last byte
    got = decode(CHANNEL, bytes(bad))
    assert not snap.intact(got)
    body = bytearray(data)
    body[-snap.DIGEST_BYTES - 1] ^= 1  # the last field before the digest (a done tick)
    other = decode(CHANNEL, bytes(body)) if s.n_done else None
    assert other is None or not snap.intact(other)


def test_a_received_snapshot_changed_in_its_states_is_not_intact() -> None:
    s, data = sealed([5, 9, 40])
    at = data.index((9).to_bytes(4, "big"), 8 + 2 + 4 + 8 + 8 + 4)  # robot 1's cell, in its state
    bad = bytearray(data)
    bad[at + 3] = 8
    got = decode(CHANNEL, bytes(bad))
    assert [x.cell for x in got.states] == [5, 8, 40]
    assert not snap.intact(got)


def test_a_snapshot_changed_after_it_was_sealed_is_not_intact() -> None:
    s = sealed([5, 9]).snapshot
    s.states[0].cell = 6
    assert not snap.intact(s)


def test_a_truncated_snapshot_is_refused_or_not_intact() -> None:
    data = sealed([5, 9]).data
    short = decode(CHANNEL, data[:-1])  # lcm reads a short byte array silently: 31 digest bytes
    assert len(short.digest) == snap.DIGEST_BYTES - 1 and not snap.intact(short)
    with pytest.raises(DecodeError):
        decode(CHANNEL, data[:-snap.DIGEST_BYTES - 1])
