"""Faster codecs for the message a round carries for every member, byte for
byte lcm-gen's.

lcm-gen's Python writes an ``agent_state_t`` with eight ``struct.pack``
calls into a ``BytesIO`` and reads it back with eight reads and unpacks,
and a snapshot asserts each state's fingerprint with two calls more. A
robot encodes its state once a round per zone, its leader every member's
in the snapshot, and the snapshot is decoded by every receiver (once per
publication in the simulator): about a tenth of a fleet's Python calls.
These pack a state with one precompiled ``Struct`` for its array lengths
and read it with four, and a member's two acks a round with one each.
``install()`` puts them on the generated classes (``wire`` calls it);
``tests/test_fastcodec.py`` checks them against lcm-gen's own, kept here
as ``LCM``.
"""

from __future__ import annotations

from struct import Struct, pack
from typing import Callable

import dirac_msgs as m

State = m.agent_state_t
Snapshot = m.zone_snapshot_t
TickAck = m.tick_ack_t
StateAck = m.state_ack_t

_HEAD = Struct(">ihqqiiiqiiiiqbih")  # robot_id .. n_zones: 73 bytes
_FIELDS_MAX = 4096  # structs kept per shape (counts are int16: bounded, but do not grow without end)

LCM: dict[str, Callable] = {  # lcm-gen's, kept for the tests and for uninstall()
    "state_encode": State._encode_one, "state_decode": State._decode_one,
    "snapshot_encode": Snapshot._encode_one,
    "tick_ack_encode": TickAck._encode_one, "tick_ack_decode": TickAck._decode_one,
    "state_ack_encode": StateAck._encode_one, "state_ack_decode": StateAck._decode_one,
}


def _struct(cache: dict[tuple[int, ...], Struct], key: tuple[int, ...], fmt: str) -> Struct:
    st = cache.get(key)
    if st is None:
        if len(cache) >= _FIELDS_MAX:
            cache.clear()
        st = cache[key] = Struct(fmt)  # struct.error for a negative count, as lcm-gen's
    return st


_whole: dict[tuple[int, ...], Struct] = {}


def _state_bytes(s: State) -> bytes:
    nz, nr, nb = s.n_zones, s.n_route, s.n_bids
    st = _whole.get((nz, nr, nb))
    if st is None:
        st = _struct(_whole, (nz, nr, nb), f">ihqqiiiqiiiiqbih{nz}hh{nr}iiiiiih{nb}q{nb}iq")
    return st.pack(s.robot_id, s.zone, s.term, s.tick, s.cell, s.intent, s.goal, s.job_id, s.job_priority,
                   s.waiting, s.stuck, s.rank, s.committed_tick, s.status, s.incarnation, nz, *s.zones[:nz],
                   nr, *s.route[:nr], s.evict_cell, s.evict_job_priority, s.evict_waiting, s.evict_rank,
                   s.evict_pusher, nb, *s.bid_jobs[:nb], *s.bid_costs[:nb], s.reached_job)


def state_encode_one(self: State, buf) -> None:
    buf.write(_state_bytes(self))


_zones: dict[tuple[int, ...], Struct] = {}
_route: dict[tuple[int, ...], Struct] = {}
_bids: dict[tuple[int, ...], Struct] = {}


def state_decode_one(buf) -> State:
    s = State()
    (s.robot_id, s.zone, s.term, s.tick, s.cell, s.intent, s.goal, s.job_id, s.job_priority, s.waiting,
     s.stuck, s.rank, s.committed_tick, s.status, s.incarnation, nz) = _HEAD.unpack(buf.read(73))
    s.n_zones = nz
    st = _zones.get((nz,)) or _struct(_zones, (nz,), f">{nz}hh")
    v = st.unpack(buf.read(st.size))
    s.zones, s.n_route = v[:nz], v[nz]
    nr = s.n_route
    st = _route.get((nr,)) or _struct(_route, (nr,), f">{nr}iiiiiih")
    v = st.unpack(buf.read(st.size))
    s.route = v[:nr]
    s.evict_cell, s.evict_job_priority, s.evict_waiting, s.evict_rank, s.evict_pusher, nb = v[nr:]
    s.n_bids = nb
    st = _bids.get((nb,)) or _struct(_bids, (nb,), f">{nb}q{nb}iq")
    v = st.unpack(buf.read(st.size))
    s.bid_jobs, s.bid_costs, s.reached_job = v[:nb], v[nb:2 * nb], v[2 * nb]
    return s


_SNAP_HEAD = Struct(">hiqqi")
_I = Struct(">i")


def snapshot_encode_one(self: Snapshot, buf) -> None:
    """lcm-gen's, with the states packed in one write (each checked to be a
    state, as lcm-gen's fingerprint assertion does)."""
    n = self.n_states
    states = self.states[:n]
    if len(states) < n:
        raise IndexError("list index out of range")  # as lcm-gen's loop
    for s in states:
        if type(s) is not State:
            assert s._get_packed_fingerprint() == State._get_packed_fingerprint()
    w = buf.write
    w(_SNAP_HEAD.pack(self.zone, self.leader_id, self.term, self.tick, n))
    w(b"".join(map(_state_bytes, states)))
    # the rest as lcm-gen writes it
    w(_I.pack(self.n_jobs))
    for i in range(self.n_jobs):
        assert self.jobs[i]._get_packed_fingerprint() == m.job_t._get_packed_fingerprint()
        self.jobs[i]._encode_one(buf)
    w(_I.pack(self.n_assignments))
    for i in range(self.n_assignments):
        assert self.assignments[i]._get_packed_fingerprint() == m.job_assignment_t._get_packed_fingerprint()
        self.assignments[i]._encode_one(buf)
    nd, nc, nn = self.n_dead, self.n_declared, self.n_done
    w(pack(f">i{nd}i{nd}ii{nc}ii{nn}q{nn}i{nn}q", nd, *self.dead[:nd], *self.dead_cells[:nd], nc,
           *self.declared[:nc], nn, *self.done_jobs[:nn], *self.done_robots[:nn], *self.done_ticks[:nn]))
    w(bytearray(self.digest[:32]))


# Every member acks each round twice: a snapshot's receipt and its tick's end.
_TICK_ACK = Struct(">ihqq32sibi")
_STATE_ACK = Struct(">ihqq32s")


def tick_ack_encode_one(self: TickAck, buf) -> None:
    d = self.digest
    if type(d) is not bytes or len(d) != 32:  # lcm-gen writes a short digest short: its code then
        return LCM["tick_ack_encode"](self, buf)
    buf.write(_TICK_ACK.pack(self.robot_id, self.zone, self.term, self.tick, d, self.cell, self.result,
                             self.blocked_cell))


def tick_ack_decode_one(buf) -> TickAck:
    a = TickAck()
    a.robot_id, a.zone, a.term, a.tick, a.digest, a.cell, a.result, a.blocked_cell = \
        _TICK_ACK.unpack(buf.read(_TICK_ACK.size))
    return a


def state_ack_encode_one(self: StateAck, buf) -> None:
    d = self.digest
    if type(d) is not bytes or len(d) != 32:
        return LCM["state_ack_encode"](self, buf)
    buf.write(_STATE_ACK.pack(self.robot_id, self.zone, self.term, self.tick, d))


def state_ack_decode_one(buf) -> StateAck:
    a = StateAck()
    a.robot_id, a.zone, a.term, a.tick, a.digest = _STATE_ACK.unpack(buf.read(_STATE_ACK.size))
    return a


def install() -> None:
    State._encode_one, State._decode_one = state_encode_one, staticmethod(state_decode_one)
    Snapshot._encode_one = snapshot_encode_one
    TickAck._encode_one, TickAck._decode_one = tick_ack_encode_one, staticmethod(tick_ack_decode_one)
    StateAck._encode_one, StateAck._decode_one = state_ack_encode_one, staticmethod(state_ack_decode_one)


def uninstall() -> None:
    State._encode_one, State._decode_one = LCM["state_encode"], staticmethod(LCM["state_decode"])
    Snapshot._encode_one = LCM["snapshot_encode"]
    TickAck._encode_one, TickAck._decode_one = LCM["tick_ack_encode"], staticmethod(LCM["tick_ack_decode"])
    StateAck._encode_one, StateAck._decode_one = LCM["state_ack_encode"], staticmethod(LCM["state_ack_decode"])
