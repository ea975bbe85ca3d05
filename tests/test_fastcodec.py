"""The fast codecs write and read exactly lcm-gen's bytes."""

from __future__ import annotations

import struct
from io import BytesIO

import dirac_msgs as m
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dirac.protocol import fastcodec, wire
from dirac.protocol.fastcodec import LCM

i16, i32, i64 = (st.integers(-(1 << (b - 1)), (1 << (b - 1)) - 1) for b in (16, 32, 64))


@st.composite
def states(draw) -> m.agent_state_t:
    s = m.agent_state_t()
    for name in ("robot_id", "cell", "intent", "goal", "job_priority", "waiting", "stuck", "rank",
                 "incarnation", "evict_cell", "evict_job_priority", "evict_waiting", "evict_rank", "evict_pusher"):
        setattr(s, name, draw(i32))
    s.zone = draw(i16)
    s.term, s.tick, s.job_id, s.committed_tick, s.reached_job = (draw(i64) for _ in range(5))
    s.status = draw(st.integers(-128, 127))
    s.zones = draw(st.lists(i16, max_size=4))
    s.route = draw(st.lists(i32, max_size=30))
    s.bid_jobs = draw(st.lists(i64, max_size=6))
    s.bid_costs = [draw(i32) for _ in s.bid_jobs]
    s.n_zones, s.n_route, s.n_bids = len(s.zones), len(s.route), len(s.bid_jobs)
    return s


@st.composite
def snapshots(draw) -> m.zone_snapshot_t:
    s = m.zone_snapshot_t()
    s.zone, s.leader_id, s.term, s.tick = draw(i16), draw(i32), draw(i64), draw(i64)
    s.states = draw(st.lists(states(), max_size=5))
    j = m.job_t()
    j.job_id, j.cell, j.priority = 7, 11, 2
    s.jobs = [j] * draw(st.integers(0, 2))
    a = m.job_assignment_t()
    a.job_id, a.robot_id = 7, 3
    s.assignments = [a] * draw(st.integers(0, 2))
    s.dead = draw(st.lists(i32, max_size=4))
    s.dead_cells = [draw(i32) for _ in s.dead]
    s.declared = draw(st.lists(i32, max_size=3))
    s.done_jobs = draw(st.lists(i64, max_size=3))
    s.done_robots, s.done_ticks = [draw(i32) for _ in s.done_jobs], [draw(i64) for _ in s.done_jobs]
    s.n_states, s.n_jobs, s.n_assignments = len(s.states), len(s.jobs), len(s.assignments)
    s.n_dead, s.n_declared, s.n_done = len(s.dead), len(s.declared), len(s.done_jobs)
    s.digest = draw(st.binary(min_size=32, max_size=32))
    return s


def lcm_bytes(encode_one, msg) -> bytes:
    buf = BytesIO()
    encode_one(msg, buf)
    return buf.getvalue()


def test_installed_by_the_wire() -> None:
    assert wire.fastcodec is fastcodec
    assert m.agent_state_t._encode_one is fastcodec.state_encode_one
    assert m.agent_state_t._decode_one is fastcodec.state_decode_one
    assert m.zone_snapshot_t._encode_one is fastcodec.snapshot_encode_one


def lcm_snapshot_bytes(s: m.zone_snapshot_t) -> bytes:
    """lcm-gen's snapshot encoding, its nested states by lcm-gen's code too."""
    fastcodec.uninstall()
    try:
        return lcm_bytes(LCM["snapshot_encode"], s)
    finally:
        fastcodec.install()


@given(states())
@settings(max_examples=200, deadline=None)
def test_a_state_is_lcm_gens_bytes_both_ways(s: m.agent_state_t) -> None:
    data = lcm_bytes(LCM["state_encode"], s)
    assert lcm_bytes(fastcodec.state_encode_one, s) == data
    buf = BytesIO(data)
    got = fastcodec.state_decode_one(buf)
    assert buf.tell() == len(data)
    want = LCM["state_decode"](BytesIO(data))
    assert {k: getattr(got, k) for k in got.__slots__} == {k: getattr(want, k) for k in want.__slots__}


@given(snapshots())
@settings(max_examples=100, deadline=None)
def test_a_snapshot_is_lcm_gens_bytes_both_ways(s: m.zone_snapshot_t) -> None:
    data = lcm_snapshot_bytes(s)
    assert s.encode()[8:] == data
    back = m.zone_snapshot_t.decode(s.encode())
    assert back.encode() == s.encode()
    assert [x.robot_id for x in back.states] == [x.robot_id for x in s.states]


def test_a_count_past_its_list_fails_as_lcm_gens_does() -> None:
    s = m.agent_state_t()
    s.n_route, s.route = 3, [1, 2]
    with pytest.raises(struct.error):
        lcm_bytes(LCM["state_encode"], s)
    with pytest.raises(struct.error):
        fastcodec.state_encode_one(s, BytesIO())
    snap = m.zone_snapshot_t()
    snap.n_states, snap.states = 2, [m.agent_state_t()]
    with pytest.raises(IndexError):
        lcm_snapshot_bytes(snap)
    with pytest.raises(IndexError):
        fastcodec.snapshot_encode_one(snap, BytesIO())


def test_a_truncated_or_negative_count_state_does_not_decode() -> None:
    s = m.agent_state_t()
    s.n_route, s.route = 2, [5, 6]
    data = lcm_bytes(fastcodec.state_encode_one, s)
    with pytest.raises(struct.error):
        fastcodec.state_decode_one(BytesIO(data[:-1]))
    bad = bytearray(data)
    bad[71:73] = (-1).to_bytes(2, "big", signed=True)  # n_zones
    with pytest.raises(struct.error):
        fastcodec.state_decode_one(BytesIO(bytes(bad)))
    with pytest.raises(wire.DecodeError):
        wire.decode(wire.zone_channel(0, "DB_UPDATE"), m.agent_state_t._get_packed_fingerprint() + bytes(bad))


def test_a_snapshot_of_something_else_than_states_fails_its_assertion() -> None:
    snap = m.zone_snapshot_t()
    snap.n_states, snap.states = 1, [m.job_t()]
    with pytest.raises(AssertionError):
        fastcodec.snapshot_encode_one(snap, BytesIO())


@st.composite
def tick_acks(draw) -> m.tick_ack_t:
    a = m.tick_ack_t()
    a.robot_id, a.zone, a.term, a.tick = draw(i32), draw(i16), draw(i64), draw(i64)
    a.digest = draw(st.binary(min_size=0, max_size=32) | st.binary(min_size=32, max_size=32))
    a.cell, a.result, a.blocked_cell = draw(i32), draw(st.integers(-128, 127)), draw(i32)
    return a


@st.composite
def state_acks(draw) -> m.state_ack_t:
    a = m.state_ack_t()
    a.robot_id, a.zone, a.term, a.tick = draw(i32), draw(i16), draw(i64), draw(i64)
    a.digest = draw(st.binary(min_size=0, max_size=32) | st.binary(min_size=32, max_size=32))
    return a


def fields(msg) -> dict:
    return {k: getattr(msg, k) for k in msg.__slots__}


@pytest.mark.parametrize("kind, strategy", [("tick_ack", tick_acks()), ("state_ack", state_acks())])
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_an_ack_is_lcm_gens_bytes_both_ways(kind: str, strategy, data) -> None:
    a = data.draw(strategy)
    want = lcm_bytes(LCM[f"{kind}_encode"], a)  # a short digest: lcm-gen writes it short, and so do we
    assert lcm_bytes(getattr(fastcodec, f"{kind}_encode_one"), a) == want
    if len(a.digest) == 32:
        buf = BytesIO(want)
        got = getattr(fastcodec, f"{kind}_decode_one")(buf)
        assert buf.tell() == len(want) and fields(got) == fields(LCM[f"{kind}_decode"](BytesIO(want)))
    else:  # a short digest does not decode: lcm-gen reads a state ack's (its last field) short, silently
        with pytest.raises(struct.error):
            getattr(fastcodec, f"{kind}_decode_one")(BytesIO(want))
        if kind == "tick_ack":
            with pytest.raises(struct.error):  # its fields after the digest are short
                LCM["tick_ack_decode"](BytesIO(want))
        else:
            assert LCM["state_ack_decode"](BytesIO(want)).digest == a.digest
