"""The kinematic grid world: ground truth of every robot's cell, and the
independent safety monitor.

Sans-I/O: no clock, no thread.  The caller passes ``now`` (simulated
milliseconds) to :meth:`World.command` and :meth:`World.poll` and reads the
feedback it polls.  Nothing here is shared with ``dirac.planning``; the only
import of ours is the map (:class:`dirac.world.grid.Grid`), and only for its
size and free cells -- neighbourhood and conflicts are recomputed here.

Model
-----
Robots stand on the cells of a 4-connected grid (cell = ``row * W + col``).  A
command ``(tick, cell)`` says "be at ``cell`` at the end of logical tick
``tick``": a wait when ``cell`` is the robot's cell, else a move to one of its
four neighbours.  A robot's ticks strictly increase (skipped ticks are ticks it
waited through); different robots run their ticks asynchronously.

* A wait completes at once.  A move into an empty cell starts at once and
  completes ``step_ms`` later.  During a move the robot holds both cells; its
  old cell counts as *being left* from the start, so a follower may start into
  it at that moment (a conga line moves together).
* **Following interlock** (DESIGN section 3).  A move at tick ``k`` into a cell
  ``X`` held by another robot ``O`` waits.  It starts when ``O`` starts its move
  out of ``X`` for tick ``k`` (or an earlier tick), at that very moment.  It
  fails at once

  - ``"occupant stayed"`` -- a *safety violation*, counted -- when ``O``'s
    command for tick ``k`` keeps ``O`` in ``X`` (a wait, or ``O`` moving into
    ``X`` at tick ``k`` too: two robots granted one cell);
  - ``"blocked"`` (no violation) when ``O`` has moved on to a later tick while
    still in ``X`` (it skipped tick ``k``, i.e. it stands in ``X`` at tick
    ``k``), when ``O``'s own move out of ``X`` for tick ``k`` failed, or when
    ``X`` is held at a later tick in any way: a robot moving in at a later
    tick, or one that already left ``X`` at a later tick (a fast robot that ran
    ahead: physically gone, but in tick terms still in ``X`` at tick ``k``);
  - ``"timeout"`` (no violation) when nothing of the above happened within
    ``follow_timeout_ms`` (``O`` may have crashed).
* Two robots each waiting to enter the other's cell at one tick is a
  ``"swap"`` violation; a cycle of three or more such followers is a
  ``"ring"`` violation (under the interlock both would wait forever).  They are
  detected when the closing command arrives; every robot of the cycle fails,
  and the violation is counted once.
* Refused commands (``reason`` starting ``"refused:"``, counted in
  :attr:`World.refused`) never change anything: unknown robot, a tick that is
  not an integer, negative, or not after the robot's last accepted tick (a
  repeated or stale command can never move a robot twice), a robot with a
  command in progress, a cell off the map or on an obstacle, a cell that is
  neither the robot's own nor a 4-neighbour (no wrap across rows).

The monitor's second, independent opinion is :func:`tick_conflicts`: it
rebuilds every robot's cell at every tick from the executed-move log alone and
looks for vertex and swap conflicts (a lean numpy pass; the tests check it
against :func:`sim_backend.validator.validate`, which takes about twice as
long at 1,000 robots x 2,000 ticks).  Under the interlock it is always
empty: the interlock also refuses to let a robot into a cell at a tick
earlier than one at which the cell was left or entered, so asynchrony can
never write a conflict into the tick-indexed log.  :meth:`World.collisions`
sums both opinions.

Determinism: every iteration is in sorted order and there is no randomness, so
identical command sequences give identical feedback, log and digest.
"""

from __future__ import annotations

import hashlib
import heapq
import math
import operator
from array import array
from collections.abc import Iterable, Mapping, Sequence
from typing import NamedTuple

import numpy as np

from dirac.world.grid import Grid

__all__ = [
    "FAILURE_REASONS",
    "VIOLATION_KINDS",
    "Feedback",
    "TickConflict",
    "ViolationRecord",
    "World",
    "tick_conflicts",
]

#: ``Feedback.reason`` of a failed (accepted) command; refusals start with "refused:".
FAILURE_REASONS: tuple[str, ...] = (
    "blocked",
    "timeout",
    "occupant stayed",
    "swap",
    "ring",
)
#: ``ViolationRecord.kind`` values.
VIOLATION_KINDS: tuple[str, ...] = ("occupant stayed", "swap", "ring")


class Feedback(NamedTuple):
    """The outcome of one command."""

    robot: int
    tick: int
    cell: int  # the cell the robot stands on after the command
    ok: bool
    reason: str  # "" | "refused: ..." | "blocked" | "timeout" | "occupant stayed" | "swap" | "ring"
    time: float


class ViolationRecord(NamedTuple):
    """One interlock/safety violation: ``robot`` is the robot whose command
    revealed it (the follower, or the command that closed a swap/ring)."""

    time: float
    robot: int
    tick: int
    kind: str
    detail: str


class TickConflict(NamedTuple):
    """A conflict found by the tick-indexed check.

    ``vertex``: ``robots`` (ascending) all stand on ``cells[0]`` at ``tick``.
    ``swap``: ``robots == (i, j)``, ``i < j``, exchanged ``cells`` (their cells
    before the step) between tick ``tick - 1`` and ``tick``.
    """

    tick: int
    kind: str
    robots: tuple[int, ...]
    cells: tuple[int, ...]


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


class World:
    """Ground truth of every robot's cell, executing ``(tick, cell)`` commands
    under the following interlock, and counting every safety violation.

    ``starts`` maps robot id -> start cell.  Times are simulated milliseconds.
    """

    def __init__(
        self,
        grid: Grid,
        starts: Mapping[int, int],
        step_ms: float = 100.0,
        follow_timeout_ms: float = 1000.0,
    ) -> None:
        step_ms = float(step_ms)
        follow_timeout_ms = float(follow_timeout_ms)
        if not (math.isfinite(step_ms) and step_ms > 0):
            raise ValueError(f"step_ms must be a positive finite number, got {step_ms}")
        if not (math.isfinite(follow_timeout_ms) and follow_timeout_ms > 0):
            raise ValueError(
                f"follow_timeout_ms must be a positive finite number, got {follow_timeout_ms}"
            )
        self.grid = grid
        self.step_ms = step_ms
        self.follow_timeout_ms = follow_timeout_ms
        self._h, self._w = grid.height, grid.width
        self._free = np.asarray(grid.free, dtype=bool).ravel()

        given: dict[int, int] = {}
        for rid_raw, cell_raw in starts.items():
            rid, cell = _as_int(rid_raw), _as_int(cell_raw)
            if rid is None:
                raise ValueError(f"robot id {rid_raw!r} is not an integer")
            if cell is None:
                raise ValueError(
                    f"start of robot {rid}: {cell_raw!r} is not an integer cell"
                )
            if rid in given:
                raise ValueError(f"robot {rid} given twice")
            given[rid] = cell
        robots: dict[int, _Robot] = {}
        on: dict[int, int] = {}
        for rid in sorted(given):
            cell = given[rid]
            problem = self._cell_problem(cell)
            if problem:
                raise ValueError(f"start of robot {rid}: {problem}")
            if cell in on:
                raise ValueError(
                    f"robots {on[cell]} and {rid} both start on cell {cell}"
                    f" (row {cell // self._w}, col {cell % self._w})"
                )
            on[cell] = rid
            robots[rid] = _Robot(rid, cell)
        self._robots = robots
        self._starts = {rid: r.cell for rid, r in robots.items()}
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
        self._feedback: list[Feedback] = []
        # the executed-move log, columnar (tick, robot, from, to): 32 bytes a move
        self._moves = tuple(array("q") for _ in range(4))
        self._clock = -math.inf
        self._cid = 0

        self.violations = 0
        self.violation_log: list[ViolationRecord] = []
        self.refused = 0

    # ------------------------------------------------------------------ #
    # Queries
    # ------------------------------------------------------------------ #

    @property
    def robots(self) -> list[int]:
        """Robot ids, ascending."""
        return list(self._robots)

    @property
    def clock(self) -> float:
        """The latest time the world has been advanced to (``-inf`` at first)."""
        return self._clock

    def cell_of(self, robot: int) -> int:
        """The cell ``robot`` stands on (during a move: the cell it is leaving)."""
        return self._robot(robot).cell

    @property
    def positions(self) -> dict[int, int]:
        """robot -> the cell it stands on, sorted by robot."""
        return {rid: r.cell for rid, r in self._robots.items()}

    def busy(self, robot: int) -> bool:
        """A command in progress: a move under way or waiting on its cell's occupant."""
        return self._robot(robot).cmd is not None

    def moving(self, robot: int) -> bool:
        """A move under way (it has started; the robot holds both cells)."""
        c = self._robot(robot).cmd
        return c is not None and c.state == _MOVING

    def last_tick(self, robot: int) -> int:
        """The robot's last accepted tick (-1 before its first command)."""
        return self._robot(robot).last_tick

    def next_event_time(self) -> float | None:
        """The earliest time at which :meth:`poll` has something to report:
        unpolled feedback, a move's completion or a follower's timeout; ``None``
        when the world is idle."""
        self._drop_stale_events()
        times = []
        if self._feedback:
            times.append(min(f.time for f in self._feedback))
        if self._events:
            times.append(self._events[0][0])
        return min(times) if times else None

    def _log_array(self) -> np.ndarray:
        """The executed moves as a sorted ``(M, 4)`` int64 array."""
        cols = [
            np.frombuffer(c, dtype=np.int64) if len(c) else np.zeros(0, np.int64)
            for c in self._moves
        ]
        m = np.stack(cols, axis=1)
        return m[np.lexsort(m.T[::-1])]

    def log(self) -> list[tuple[int, int, int, int]]:
        """Executed (completed) moves ``(tick, robot, from, to)``, sorted.
        (Waits are not moves and are not logged.)"""
        return [tuple(row) for row in self._log_array().tolist()]

    def digest(self) -> str:
        """SHA-256 hex of the sorted executed-move log and the final positions:
        little-endian int64 ``(tick, robot, from, to)`` rows, then ``(robot,
        cell)`` rows.  No float times in it: equal runs give equal digests."""
        h = hashlib.sha256(b"dirac-world-v1\n")
        m = self._log_array()
        h.update(len(m).to_bytes(8, "little"))
        h.update(m.astype("<i8").tobytes())
        pos = np.array(list(self.positions.items()), dtype="<i8").reshape(-1, 2)
        h.update(pos.tobytes())
        return h.hexdigest()

    def tick_conflicts(self) -> list[TickConflict]:
        """Vertex and swap conflicts of the executed log, judged tick by tick
        (see :func:`tick_conflicts`)."""
        return _tick_conflicts(self._starts, self._log_array())

    def collisions(self) -> int:
        """Interlock violations plus tick-indexed conflicts."""
        return self.violations + len(self.tick_conflicts())

    # ------------------------------------------------------------------ #
    # Inputs
    # ------------------------------------------------------------------ #

    def command(self, now: float, robot: int, tick: int, cell: int) -> None:
        """Ask ``robot`` to be at ``cell`` at the end of ``tick``.  Events due
        at or before ``now`` are processed first.  The outcome is reported by
        :meth:`poll`.  ``ValueError`` if ``now`` is before an earlier call's."""
        now = self._check_now(now)
        self._advance(now)
        rid, k, x = _as_int(robot), _as_int(tick), _as_int(cell)
        r = self._robots.get(rid) if rid is not None else None
        if r is None:
            self._refuse(
                now, rid if rid is not None else -1, k, -1, f"unknown robot {robot!r}"
            )
            return
        if k is None:
            self._refuse(now, rid, -1, r.cell, f"tick {tick!r} is not an integer")
            return
        if k < 0:
            self._refuse(now, rid, k, r.cell, f"negative tick {k}")
            return
        if k <= r.last_tick:
            self._refuse(
                now,
                rid,
                k,
                r.cell,
                f"tick {k} is not after robot {rid}'s last accepted tick {r.last_tick}",
            )
            return
        if r.cmd is not None:
            self._refuse(
                now, rid, k, r.cell, f"robot {rid} is busy with tick {r.cmd.tick}"
            )
            return
        if x is None:
            self._refuse(now, rid, k, r.cell, f"cell {cell!r} is not an integer")
            return
        problem = self._cell_problem(x)
        if problem:
            self._refuse(now, rid, k, r.cell, problem)
            return
        if x != r.cell and not self._adjacent(r.cell, x):
            self._refuse(
                now, rid, k, r.cell, f"cell {x} is not a 4-neighbour of cell {r.cell}"
            )
            return

        r.last_tick = k
        if x == r.cell:  # a wait: done at once
            r.last_outcome = _WAITED
            self._emit(rid, k, x, True, "", now)
            self._touch(x)
            self._settle(now)
            return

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
        self._settle(now)

    def poll(self, now: float) -> list[Feedback]:
        """Everything that completed or failed at a time ``<= now``, sorted by
        ``(time, robot)``."""
        now = float(now)
        if math.isnan(now):
            raise ValueError("now is NaN")
        if now > self._clock:
            self._advance(now)
        self._feedback.sort(key=lambda f: (f.time, f.robot))
        cut = 0
        while cut < len(self._feedback) and self._feedback[cut].time <= now:
            cut += 1
        out, self._feedback = self._feedback[:cut], self._feedback[cut:]
        return out

    # ------------------------------------------------------------------ #
    # Internals
    # ------------------------------------------------------------------ #

    def _robot(self, robot: int) -> _Robot:
        try:
            return self._robots[robot]
        except (KeyError, TypeError):
            raise KeyError(f"unknown robot {robot!r}") from None

    def _check_now(self, now: float) -> float:
        now = float(now)
        if not math.isfinite(now):
            raise ValueError(f"now must be finite, got {now}")
        if now < self._clock:
            raise ValueError(f"time went backwards: {now} < {self._clock}")
        return now

    def _cell_problem(self, cell: int) -> str:
        if not 0 <= cell < self._h * self._w:
            return f"cell {cell} is off the {self._h}x{self._w} map"
        if not self._free[cell]:
            return f"cell {cell} (row {cell // self._w}, col {cell % self._w}) is an obstacle"
        return ""

    def _adjacent(self, a: int, b: int) -> bool:
        ar, ac = divmod(a, self._w)
        br, bc = divmod(b, self._w)
        return abs(ar - br) + abs(ac - bc) == 1

    def _emit(
        self, rid: int, tick: int, cell: int, ok: bool, reason: str, t: float
    ) -> None:
        self._feedback.append(Feedback(rid, tick, cell, ok, reason, t))

    def _refuse(
        self, now: float, rid: int, tick: int | None, cell: int, why: str
    ) -> None:
        self.refused += 1
        self._emit(
            rid, tick if tick is not None else -1, cell, False, "refused: " + why, now
        )

    def _violation(self, t: float, rid: int, tick: int, kind: str, detail: str) -> None:
        self.violations += 1
        self.violation_log.append(ViolationRecord(t, rid, tick, kind, detail))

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

    def _start(self, r: _Robot, t: float) -> None:
        c = r.cmd
        claims = self._claims.get(c.to)
        if claims is not None:
            claims.discard(r.rid)
            if not claims:
                del self._claims[c.to]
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
        claims = self._claims.get(c.to)
        if claims is not None:
            claims.discard(r.rid)
            if not claims:
                del self._claims[c.to]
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
                self._fail(r, t, "timeout")
            self._settle(t)
        self._clock = max(self._clock, now)


def tick_conflicts(
    grid: Grid | None,
    starts: Mapping[int, int],
    moves: Iterable[Sequence[int]] | np.ndarray,
) -> list[TickConflict]:
    """Vertex and swap conflicts of an executed-move log, tick by tick.

    ``moves`` are ``(tick, robot, from, to)`` (any order; an ``(M, 4)`` integer
    array is taken as is).  A robot's cell at tick ``t`` is where its last move
    with tick ``<= t`` left it, else its start (the ``from`` column is not
    trusted: the previous cell is reconstructed).  ``grid`` is not needed for
    these two checks (kept for a uniform signature; may be ``None``).

    Only the ticks at which some robot moved are materialised -- the
    configuration cannot change in between, so nothing is lost and huge tick
    numbers cost nothing.  A vertex conflict (two or more robots on one cell)
    is reported once, at the tick it begins (and again if the set of robots on
    the cell changes); a swap (two robots exchanging cells between tick
    ``t - 1`` and ``t``) at tick ``t``.  Conflicts among the starts are
    reported at tick ``-1``.  Sorted by (tick, kind, robots).  ``ValueError``
    for a move of a robot not in ``starts`` or two moves of one robot at one
    tick.
    """
    del grid
    if isinstance(moves, np.ndarray):
        m = moves
    else:
        m = np.array(list(moves), dtype=np.int64)
    if m.size == 0:
        m = np.zeros((0, 4), np.int64)
    if m.ndim != 2 or m.shape[1] != 4:
        raise ValueError(
            f"moves must be (tick, robot, from, to) rows, got shape {m.shape}"
        )
    return _tick_conflicts(
        {int(r): int(c) for r, c in starts.items()}, m.astype(np.int64, copy=False)
    )


def _tick_conflicts(starts: Mapping[int, int], m: np.ndarray) -> list[TickConflict]:
    ids = np.array(sorted(starts), dtype=np.int64)
    n = len(ids)
    if n == 0 or len(m) == 0:
        return _start_conflicts(starts) if n > 1 else []
    if len(m) > 1 and not (m[1:, 0] >= m[:-1, 0]).all():
        # near-sorted in practice (the world logs in completion order): timsort is cheap
        m = m[np.argsort(m[:, 0], kind="stable")]
    ticks, rob, to = m[:, 0], m[:, 1], m[:, 3]
    if ids[0] == 0 and ids[-1] == n - 1:
        cols = rob  # ids are 0 .. n-1
        known = (cols >= 0) & (cols < n)
    else:
        cols = np.minimum(np.searchsorted(ids, rob), n - 1)
        known = ids[cols] == rob
    if not known.all():
        raise ValueError(f"move of robot {int(rob[~known][0])}, which has no start")
    new = np.empty(len(ticks), bool)
    new[0] = True
    np.not_equal(ticks[1:], ticks[:-1], out=new[1:])
    uniq = ticks[new]
    rows = np.cumsum(new)  # 1-based: row 0 holds the starts (tick -1)
    n_rows = len(uniq) + 1
    row_tick = [-1] + uniq.tolist()

    cells = np.zeros((n_rows, n), np.int64)
    cells[0] = [starts[int(r)] for r in ids]
    has = np.zeros((n_rows, n), bool)
    has[0] = True
    cells[rows, cols] = to
    has[rows, cols] = True
    if int(np.count_nonzero(has)) != n + len(m):
        raise ValueError("two moves of one robot at one tick")
    # forward fill: a robot keeps its cell through the rows it did not move in
    src = np.where(has, np.arange(n_rows)[:, None], 0)
    np.maximum.accumulate(src, axis=0, out=src)
    configs = cells[src, np.arange(n)[None, :]]
    prev = configs[rows - 1, cols]

    lo = int(configs.min())
    if lo < 0:  # off-map cells in a hand-made log: rank them
        vals, dense = np.unique(configs, return_inverse=True)
        dconf = dense.reshape(configs.shape)
        u = len(vals)
    else:
        dconf = configs
        u = int(configs.max()) + 1
    out: list[TickConflict] = []

    # vertex: one sort of all (row, cell) keys; equal neighbours are
    # conflicts (details are gathered only for the rows that have one)
    if n_rows * u >= 2**62:  # pragma: no cover - absurd sizes
        raise ValueError("log too large to check")
    keys = np.sort((np.arange(n_rows, dtype=np.int64)[:, None] * u + dconf).ravel())
    dup = keys[1:] == keys[:-1]
    bad_rows = np.unique(keys[1:][dup] // u).tolist() if dup.any() else []
    groups: dict[int, set[tuple[tuple[int, ...], int]]] = {}
    for r in bad_rows:
        by_cell: dict[int, list[int]] = {}
        for i, c in enumerate(configs[r].tolist()):
            by_cell.setdefault(c, []).append(int(ids[i]))
        found = {(tuple(rs), c) for c, rs in by_cell.items() if len(rs) > 1}
        groups[r] = found
        for robots, cell in sorted(found - groups.get(r - 1, set())):
            out.append(TickConflict(row_tick[r], "vertex", robots, (cell,)))

    # swap: two moves of one row along one edge in opposite directions.  Key
    # every move by (row, unordered edge); equal neighbours in the sorted keys
    # are candidates (more than two only with a vertex conflict).
    moving = prev != to
    if moving.any():
        r_m, c_m, a_m, b_m = rows[moving], cols[moving], prev[moving], to[moving]
        a_d = dconf[r_m - 1, c_m]
        b_d = dconf[r_m, c_m]
        if n_rows * u * u < 2**62:
            edge = (r_m * u + np.minimum(a_d, b_d)) * u + np.maximum(a_d, b_d)
        else:  # pragma: no cover - absurd sizes: rank the edges first
            _, edge = np.unique(
                np.stack([r_m, np.minimum(a_d, b_d), np.maximum(a_d, b_d)], 1),
                axis=0,
                return_inverse=True,
            )
            edge = edge.reshape(-1)
        order = np.argsort(edge, kind="stable")
        es = edge[order]
        same = np.flatnonzero(es[1:] == es[:-1])
        pairs: set[tuple[int, int]] = set()
        k = 0
        while k < len(same):  # runs of equal keys: try every pair in the run
            start = same[k]
            end = start + 1
            while k + 1 < len(same) and same[k + 1] == end:
                k += 1
                end += 1
            run = order[start : end + 1].tolist()
            for x in run:
                for y in run:
                    if (
                        a_m[x] == b_m[y]
                        and b_m[x] == a_m[y]
                        and ids[c_m[x]] < ids[c_m[y]]
                    ):
                        pairs.add((x, y))
            k += 1
        for x, y in sorted(pairs):
            r = int(r_m[x])
            out.append(
                TickConflict(
                    row_tick[r],
                    "swap",
                    (int(ids[c_m[x]]), int(ids[c_m[y]])),
                    (int(a_m[x]), int(a_m[y])),
                )
            )
    out.sort(key=lambda c: (c.tick, c.kind, c.robots))
    return out


def _start_conflicts(starts: Mapping[int, int]) -> list[TickConflict]:
    by_cell: dict[int, list[int]] = {}
    for r in sorted(starts):
        by_cell.setdefault(int(starts[r]), []).append(int(r))
    return sorted(
        TickConflict(-1, "vertex", tuple(rs), (c,))
        for c, rs in by_cell.items()
        if len(rs) > 1
    )
