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
import math
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from dirac.world.grid import Grid
from sim_backend.interlock import _MOVING, _WAITED, _as_int, _Interlock, _Robot
from sim_backend.tick_check import TickConflict, _tick_conflicts, tick_conflicts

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


class World(_Interlock):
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
        self._init_interlock(on)  # holders, claims, events, move log, clock
        self._feedback: list[Feedback] = []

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

    def digest(self, upto_tick: int | None = None) -> str:
        """SHA-256 hex of the sorted executed-move log and the positions:
        little-endian int64 ``(tick, robot, from, to)`` rows, then ``(robot,
        cell)`` rows.  No float times in it: equal runs give equal digests.
        ``upto_tick``: only the moves of ticks <= it, and the positions they
        leave, so that a run's digest does not depend on how long the robots
        went on moving after its outcome was settled (nor on wall time)."""
        h = hashlib.sha256(b"dirac-world-v1\n")
        m = self._log_array()
        if upto_tick is None:
            pos = np.array(list(self.positions.items()), dtype="<i8").reshape(-1, 2)
        else:
            m = m[m[:, 0] <= upto_tick]
            at = dict(self._starts)
            for _, rid, _, to in m.tolist():  # sorted by tick: the last move wins
                at[rid] = to
            pos = np.array(sorted(at.items()), dtype="<i8").reshape(-1, 2)
        h.update(len(m).to_bytes(8, "little"))
        h.update(m.astype("<i8").tobytes())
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

        self._begin_move(r, k, x, now)  # start, wait (maybe closing a cycle), or fail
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
