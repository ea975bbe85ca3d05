"""The agreed state of a zone round: building, digesting and reading a snapshot."""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from typing import Iterable, NamedTuple

import dirac_msgs as m

from ..world.grid import Cell


DIGEST_BYTES = 32  # the digest is the encoding's last field: its last 32 bytes
_ZERO = bytes(DIGEST_BYTES)


def digest_of(snap: m.zone_snapshot_t) -> bytes:
    """SHA-256 over the canonical encoding with the digest zeroed (the
    fingerprint and every field before it, then 32 zero bytes)."""
    saved = snap.digest
    snap.digest = _ZERO
    d = hashlib.sha256(snap.encode()).digest()
    snap.digest = saved
    return d


def wire_digest(data: bytes) -> bytes:
    """``digest_of`` the snapshot ``data`` encodes, from the bytes alone."""
    h = hashlib.sha256(memoryview(data)[:-DIGEST_BYTES])
    h.update(_ZERO)
    return h.digest()


def seal(snap: m.zone_snapshot_t) -> bytes:
    """Set the digest; the sealed snapshot's encoding (one encode for both)."""
    snap.digest = _ZERO
    data = snap.encode()
    snap.digest = d = hashlib.sha256(data).digest()
    return data[:-DIGEST_BYTES] + d


_verified: "OrderedDict[int, m.zone_snapshot_t]" = OrderedDict()


def _vouch(snap: m.zone_snapshot_t) -> None:
    _verified[id(snap)] = snap
    while len(_verified) > 4096:
        _verified.popitem(last=False)


def decoded(snap: m.zone_snapshot_t, data: bytes) -> None:
    """``snap`` was decoded from exactly ``data``: if the digest matches, it
    is intact, known from the bytes without encoding it again."""
    if len(data) >= DIGEST_BYTES and snap.digest == wire_digest(data):
        _vouch(snap)


def intact(snap: m.zone_snapshot_t) -> bool:
    """Does the digest match the content? A decoded object is checked once
    (the simulator hands one decoded payload to every receiver); the object
    is kept alive while remembered so its id cannot be reused."""
    key = id(snap)
    if _verified.get(key) is snap:
        return True
    if snap.digest != digest_of(snap):
        return False
    _vouch(snap)
    return True


_listed: "OrderedDict[int, tuple[m.zone_snapshot_t, dict[int, m.agent_state_t]]]" = OrderedDict()


def listed(snap: m.zone_snapshot_t) -> dict[int, m.agent_state_t]:
    """The snapshot's states by robot (the first for a robot listed twice),
    made once per snapshot object (every member of a zone looks itself up
    in the same one; the object is kept alive while remembered)."""
    key = id(snap)
    hit = _listed.get(key)
    if hit is not None and hit[0] is snap:
        return hit[1]
    by_robot: dict[int, m.agent_state_t] = {}
    for st in snap.states:
        by_robot.setdefault(st.robot_id, st)
    _listed[key] = (snap, by_robot)
    while len(_listed) > 1024:
        _listed.popitem(last=False)
    return by_robot


class Sealed(NamedTuple):
    snapshot: m.zone_snapshot_t
    data: bytes  # its encoding


class Blocked(NamedTuple):
    robot: int
    cell: Cell


def build(
    zone: int, leader: int, term: int, tick: int,
    states: Iterable[m.agent_state_t], jobs: Iterable[m.job_t],
    assignments: Iterable[m.job_assignment_t], blocked: Iterable[Blocked],
    declared: Iterable[int], done: Iterable[tuple[int, int, int]],
) -> m.zone_snapshot_t:
    """The sealed snapshot of ``build_sealed``, without its encoding."""
    return build_sealed(zone, leader, term, tick, states, jobs, assignments, blocked, declared, done).snapshot


def build_sealed(
    zone: int, leader: int, term: int, tick: int,
    states: Iterable[m.agent_state_t], jobs: Iterable[m.job_t],
    assignments: Iterable[m.job_assignment_t], blocked: Iterable[Blocked],
    declared: Iterable[int], done: Iterable[tuple[int, int, int]],
) -> Sealed:
    """A sealed snapshot, every list in canonical (sorted) order, and its encoding."""
    s = m.zone_snapshot_t()
    s.zone, s.leader_id, s.term, s.tick = zone, leader, term, tick
    s.states = sorted(states, key=lambda a: a.robot_id)
    s.jobs = sorted(jobs, key=lambda j: j.job_id)
    s.assignments = sorted(assignments, key=lambda a: a.job_id)
    b = sorted(set(blocked))
    s.dead, s.dead_cells = [x.robot for x in b], [x.cell for x in b]
    s.declared = sorted(set(declared))
    d = sorted(done)
    s.done_jobs, s.done_robots, s.done_ticks = [x[0] for x in d], [x[1] for x in d], [x[2] for x in d]
    s.n_states, s.n_jobs, s.n_assignments = len(s.states), len(s.jobs), len(s.assignments)
    s.n_dead, s.n_declared, s.n_done = len(s.dead), len(s.declared), len(s.done_jobs)
    return Sealed(s, seal(s))


def blocked_cells(snap: m.zone_snapshot_t) -> frozenset[Cell]:
    return frozenset(snap.dead_cells)


def offered(robot: int, zone: int, leader: int, term: int, snap: m.zone_snapshot_t,
            handover: int = 0) -> m.resync_response_t:
    """``snap`` in a resync: a leader's answer to a joiner (``robot``: the
    joiner), or a member's or previous leader's offer to a recovering one
    (``robot``: the sender; ``handover`` 1 for the previous leader's)."""
    r = m.resync_response_t()
    r.robot_id, r.zone, r.leader_id, r.term, r.tick = robot, zone, leader, term, snap.tick
    r.accepted, r.snapshot, r.handover = True, snap, handover
    return r


def newer(a: m.zone_snapshot_t | None, b: m.zone_snapshot_t | None) -> bool:
    """Is ``a`` a later agreed state than ``b``?"""
    if a is None:
        return False
    return b is None or (a.tick, a.term) > (b.tick, b.term)
