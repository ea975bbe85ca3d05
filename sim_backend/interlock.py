"""The following interlock of :class:`sim_backend.world.World`: the per-robot
and per-command state, the judgement of a pending move, swap/ring (cycle)
detection, and the event loop that starts, completes, fails and times out
moves.  See the :mod:`sim_backend.world` docstring for the rules.

:class:`_Interlock` is a mixin: :class:`~sim_backend.world.World` sets up the
state it works on (``__init__``) and provides ``_emit`` and ``_violation``.
Nothing here is shared with ``dirac.planning``.
"""

from __future__ import annotations

import heapq
import math
import operator
from array import array
from collections.abc import Mapping
from typing import TYPE_CHECKING

# robot.last_outcome: what the last accepted command did
_NONE, _WAITED, _MOVED, _FAILED = 0, 1, 2, 3
# command state
_PENDING, _MOVING = 0, 1
# event kinds (heap order within one time and robot)
_EV_DONE, _EV_TIMEOUT = 0, 1
# judgement of a pending move, ordered by precedence
_START, _WAIT, _BLOCKED, _STAYED = 0, 1, 2, 3


class _Cmd:
    __slots__ = ("cid", "due", "frm", "since", "state", "tick", "to")

    def __init__(
        self, tick: int, frm: int, to: int, since: float, due: float, cid: int
    ):
        self.state = _PENDING
        self.tick = tick
        self.frm = frm
        self.to = to
        self.since = since
        self.due = due  # timeout while pending, completion while moving
        self.cid = cid


class _Robot:
    __slots__ = ("cell", "cmd", "last_outcome", "last_tick", "rid")

    def __init__(self, rid: int, cell: int):
        self.rid = rid
        self.cell = cell  # the cell it stands on (the old one until a move completes)
        self.last_tick = -1  # last accepted tick
        self.last_outcome = _NONE
        self.cmd: _Cmd | None = None


def _as_int(x) -> int | None:
    if isinstance(x, bool):
        return None
    try:
        return operator.index(x)
    except TypeError:
        return None


class _Interlock:
    """The interlock / judging / cycle-detection half of ``World``."""

    if TYPE_CHECKING:  # set up or provided by World
        step_ms: float
        follow_timeout_ms: float
        _robots: dict[int, _Robot]

        def _emit(
            self, rid: int, tick: int, cell: int, ok: bool, reason: str, t: float
        ) -> None: ...

        def _violation(
            self, t: float, rid: int, tick: int, kind: str, detail: str
        ) -> None: ...

    def _init_interlock(self, on: Mapping[int, int]) -> None:
        """The interlock's state; ``on`` maps each start cell to its robot."""
        # cell -> robots that stand on it or are moving into it
        self._holders: dict[int, set[int]] = {c: {rid} for c, rid in on.items()}
        # cell -> robots with a pending (not yet started) move into it
        self._claims: dict[int, set[int]] = {}
        # cell -> the latest tick at which a robot started to leave it: that
        # robot stood in the cell up to the tick before, so nobody may enter it
        # at an earlier tick even after it has physically gone
        self._left: dict[int, int] = {}
        self._events: list[tuple[float, int, int, int]] = []  # (time, robot, kind, cid)
        self._dirty: list[
            tuple[int, int]
        ] = []  # (tick, robot) pending moves to re-judge
        self._dirty_set: set[int] = set()
        # the executed-move log, columnar (tick, robot, from, to): 32 bytes a move
        self._moves = tuple(array("q") for _ in range(4))
        self._clock = -math.inf
        self._cid = 0
        self.follow_timeouts = 0  # moves failed on the clock: a follower whose cell's occupant never left

    def _begin_move(self, r: _Robot, k: int, x: int, now: float) -> None:
        """The accepted move of ``r`` at tick ``k`` into ``x``: start it, let it
        wait on the occupant (failing a swap/ring it closes), or reject it."""
        rid = r.rid
        self._cid += 1
        c = _Cmd(k, r.cell, x, now, now + self.follow_timeout_ms, self._cid)
        r.cmd = c
        verdict, culprit = self._judge(r)
        if verdict == _START:
            self._start(r, now)
        elif verdict == _WAIT:
            self._claims.setdefault(x, set()).add(rid)
            heapq.heappush(self._events, (c.due, rid, _EV_TIMEOUT, c.cid))
            self._touch(r.cell)  # it now waits to leave its cell at tick k
            cycle = self._cycle(r)
            if cycle:
                kind = "swap" if len(cycle) == 2 else "ring"
                cells = [self._robots[i].cell for i in cycle]
                self._violation(
                    now,
                    rid,
                    k,
                    kind,
                    f"robots {cycle} at tick {k} each wait to enter the next one's cell"
                    f" (cells {cells})",
                )
                for i in sorted(cycle):
                    self._fail(self._robots[i], now, kind)
        else:
            self._reject(r, now, verdict, culprit)

    def _judge(self, f: _Robot) -> tuple[int, int | None]:
        """Can the pending move of ``f`` (tick k into X) start now?"""
        c = f.cmd
        k, x = c.tick, c.to
        verdict, culprit = _START, None
        if self._left.get(x, -1) > k:
            # a robot that was (physically earlier) in X left it at a later
            # tick: in tick terms it still stands there at tick k
            verdict = _BLOCKED
        for oid in sorted(self._holders.get(x, ())):
            if oid == f.rid:
                continue
            o = self._robots[oid]
            oc = o.cmd
            if o.cell == x:  # stands in X
                if oc is None:
                    if o.last_tick < k:
                        v = _WAIT  # its command for tick k has not come yet
                    elif o.last_tick > k or o.last_outcome == _FAILED:
                        v = _BLOCKED  # skipped tick k in X, or failed to leave
                    else:
                        v = _STAYED  # waited in X, or entered X, at tick k
                elif oc.tick > k:
                    v = _BLOCKED  # moves on at a later tick: in X at tick k
                elif oc.state == _MOVING:
                    v = _START  # X is being left
                else:
                    v = _WAIT  # will leave X at tick <= k: follow it
            else:  # moving into X
                if oc.tick == k:
                    v = _STAYED
                elif oc.tick > k:
                    v = _BLOCKED
                else:
                    v = _WAIT
            if v > verdict:
                verdict, culprit = v, oid
        for oid in sorted(self._claims.get(x, ())):
            if oid == f.rid:
                continue
            ot = self._robots[oid].cmd.tick
            if ot == k:
                v = _STAYED  # another robot is granted X at the same tick
            elif ot < k:
                v = _WAIT  # it goes first
            else:
                continue
            if v > verdict:
                verdict, culprit = v, oid
        return verdict, culprit

    def _cycle(self, f: _Robot) -> list[int] | None:
        """The cycle of same-tick followers through ``f``, if its (pending)
        command closed one: [f, the occupant it waits on, ...]."""
        k = f.cmd.tick
        path, seen = [f.rid], {f.rid}
        cur = f
        while True:
            x = cur.cmd.to
            nxt = None
            for oid in sorted(self._holders.get(x, ())):
                o = self._robots[oid]
                if (
                    o.cell == x
                    and o.cmd is not None
                    and o.cmd.state == _PENDING
                    and o.cmd.tick == k
                ):
                    nxt = o
                    break
            if nxt is None:
                return None
            if nxt is f:
                return path
            if nxt.rid in seen:  # a cycle without f cannot exist; be safe
                return None
            path.append(nxt.rid)
            seen.add(nxt.rid)
            cur = nxt

    def _reject(self, r: _Robot, t: float, verdict: int, culprit: int | None) -> None:
        c = r.cmd
        if verdict == _STAYED:
            o = self._robots[culprit]
            if o.cell == c.to:
                how = "waited in" if o.last_outcome == _WAITED else "entered"
                detail = f"robot {culprit} {how} cell {c.to} at tick {c.tick}"
            else:
                detail = f"robot {culprit} also enters cell {c.to} at tick {c.tick}"
            self._violation(t, r.rid, c.tick, "occupant stayed", detail)
            self._fail(r, t, "occupant stayed")
        else:
            self._fail(r, t, "blocked")

    def _touch(self, cell: int) -> None:
        for rid in self._claims.get(cell, ()):
            if rid not in self._dirty_set:
                self._dirty_set.add(rid)
                heapq.heappush(self._dirty, (self._robots[rid].cmd.tick, rid))

    def _settle(self, t: float) -> None:
        """Re-judge the pending moves whose cell changed, in (tick, robot) order,
        until nothing more starts or fails at time ``t``."""
        while self._dirty:
            _, rid = heapq.heappop(self._dirty)
            self._dirty_set.discard(rid)
            r = self._robots[rid]
            if r.cmd is None or r.cmd.state != _PENDING:
                continue
            verdict, culprit = self._judge(r)
            if verdict == _START:
                self._start(r, t)
            elif verdict != _WAIT:
                self._reject(r, t, verdict, culprit)

    def _unclaim(self, rid: int, cell: int) -> None:
        claims = self._claims.get(cell)
        if claims is not None:
            claims.discard(rid)
            if not claims:
                del self._claims[cell]

    def _start(self, r: _Robot, t: float) -> None:
        c = r.cmd
        self._unclaim(r.rid, c.to)
        c.state = _MOVING
        c.due = t + self.step_ms
        if c.tick > self._left.get(c.frm, -1):
            self._left[c.frm] = c.tick
        self._holders.setdefault(c.to, set()).add(r.rid)
        heapq.heappush(self._events, (c.due, r.rid, _EV_DONE, c.cid))
        self._touch(c.frm)
        self._touch(c.to)

    def _complete(self, r: _Robot, t: float) -> None:
        c = r.cmd
        held = self._holders[c.frm]
        held.discard(r.rid)
        if not held:
            del self._holders[c.frm]
        r.cell = c.to
        r.cmd = None
        r.last_outcome = _MOVED
        for col, v in zip(self._moves, (c.tick, r.rid, c.frm, c.to)):
            col.append(v)
        self._emit(r.rid, c.tick, c.to, True, "", t)
        self._touch(c.frm)
        self._touch(c.to)

    def _fail(self, r: _Robot, t: float, reason: str) -> None:
        c = r.cmd
        self._unclaim(r.rid, c.to)
        r.cmd = None
        r.last_outcome = _FAILED
        self._emit(r.rid, c.tick, r.cell, False, reason, t)
        self._touch(r.cell)
        self._touch(c.to)

    def _event_valid(self, ev: tuple[float, int, int, int]) -> bool:
        _, rid, kind, cid = ev
        c = self._robots[rid].cmd
        if c is None or c.cid != cid:
            return False
        return (kind == _EV_DONE) == (c.state == _MOVING)

    def _drop_stale_events(self) -> None:
        while self._events and not self._event_valid(self._events[0]):
            heapq.heappop(self._events)

    def _advance(self, now: float) -> None:
        while True:
            self._drop_stale_events()
            if not self._events or self._events[0][0] > now:
                break
            t, rid, kind, _ = heapq.heappop(self._events)
            self._clock = max(self._clock, t)
            r = self._robots[rid]
            if kind == _EV_DONE:
                self._complete(r, t)
            else:
                self.follow_timeouts += 1
                self._fail(r, t, "timeout")
            self._settle(t)
        self._clock = max(self._clock, now)
