"""The default resolver: priority inheritance with backtracking, per zone.

Each zone decides only moves into cells it owns (its core). A robot, in
priority order, ranks its owned neighbours and its own cell by distance to
its goal (a seeded tie-break keyed by seed, tick and robot, so every zone
that lists the robot ranks alike). Taking a cell whose occupant has not
decided yet pushes the occupant first (priority inheritance); if the push
fails the robot backtracks to its next choice.

On top of plain PIBT:

* no rotation cycles: a robot never takes a cell whose chain of leaving
  occupants leads back to itself, because real robots enter a cell only
  after its occupant has left it (DESIGN §3, Following);
* corridor swaps: when two robots meet head-on where they cannot pass (a
  1-wide corridor, a dead end), the one in front backs out ahead of the
  other, which follows it, until they reach a branch where they can pass.
  Plain PIBT shuttles forever there; this is what resolves it.

The result already satisfies the grant rule; ``grant.grant`` still filters
it, so a bug here cannot become a collision.
"""

from __future__ import annotations

import sys
from typing import Sequence

from ..world.distance import Distances
from ..world.grid import Cell, Grid
from ..world.zones import ZoneId, ZoneLayout
from .guidance import FieldMemo
from .knots import escalate
from .state import Eviction, Key, RobotState, ZonePlan, inherited, priority, target, tie_hash

FREE = -1  # no robot in a cell / no decision yet


class PibtResolver:
    """Zone-restricted PIBT with swaps and no rotations."""

    name = "pibt"

    def __init__(
        self,
        grid: Grid,
        zones: ZoneLayout,
        distances: Distances,
        seed: int = 0,
        swap: bool = True,
        knot_after: int = 48,
        knot_grow: int = 1,
    ) -> None:
        self.nbr = grid.neighbor_table
        self.owner = zones.owner_table
        self.fields = FieldMemo(distances)
        self.seed = seed
        self.swap = swap
        self.knot_after = knot_after  # stuck ticks before a knot is untied (0: never)
        self.knot_grow = knot_grow  # how many times a resisting knot's window grows
        # scratch, cleaned after every decision: who stands / will stand where
        self._now = [FREE] * grid.size
        self._next = [FREE] * grid.size
        self._owned: dict[ZoneId, dict[Cell, tuple[tuple[int, Cell], ...]]] = {}

    def owned_neighbors(self, zone: ZoneId) -> dict[Cell, tuple[tuple[int, Cell], ...]]:
        """cell -> its neighbours the zone owns, each with its index in the
        full neighbour tuple (the tie-break uses it), filled lazily."""
        return self._owned.setdefault(zone, {})

    def decide(self, zone: ZoneId, members: Sequence[RobotState], tick: int) -> ZonePlan:
        """Next cell of every member (its own cell when it waits), and the
        evictions this zone asks of its neighbours."""
        members = list(members)
        plan = _Plan(self, zone, members, tick)
        try:
            return plan.run()
        finally:
            plan.cleanup()


def _attempt(stuck: int, after: int) -> int:
    """Which untying attempt is due now (1, 2, 3...), or 0: one every
    ``after`` stuck ticks, each searching a wider knot (knots.escalate)."""
    n, r = divmod(stuck, after)
    return n if stuck > 0 and r == 0 else 0


class _Plan:
    """One zone decision; a class so the recursion reads its state cheaply."""

    def __init__(self, r: PibtResolver, zone: ZoneId, members: list[RobotState], tick: int):
        self.nbr, self.owner, self.zone, self.swap = r.nbr, r.owner, zone, r.swap
        self.owned = r.owned_neighbors(zone)
        self.now, self.next = r._now, r._next
        self.members = members
        self.cells = [m.cell for m in members]
        self.goals = [target(m) for m in members]
        memo, field = r.fields.memo, r.fields
        self.dist = [memo.get(g) or field(g) for g in self.goals]
        seed = r.seed
        self.hash = [tie_hash(seed, tick, m.robot) for m in members]
        self.key = [priority(m) for m in members]
        self.to: list[Cell] = [FREE] * len(members)
        self.evictions: dict[int, Eviction] = {}
        self.knot_after, self.knot_grow = r.knot_after, r.knot_grow
        self.routes = [m.route for m in members]  # committed: carried, or untied now
        self.new_routes: dict[int, tuple[Cell, ...]] = {}

    def run(self) -> ZonePlan:
        for k, c in enumerate(self.cells):
            self.now[c] = k
        limit = sys.getrecursionlimit()
        if limit < 4 * len(self.members) + 200:  # pushes chain through a whole corridor
            sys.setrecursionlimit(4 * len(self.members) + 200)
        order = sorted(range(len(self.members)), key=self.key.__getitem__, reverse=True)
        if self.knot_after:
            self.untie(order)
            order.sort(key=lambda k: (bool(self.routes[k]), self.key[k]), reverse=True)
        cells, goals, to, nxt, routes = self.cells, self.goals, self.to, self.next, self.routes
        members = self.members
        for k in order:
            if to[k] == FREE:
                here = cells[k]
                if here == goals[k] and nxt[here] == FREE and not routes[k] and members[k].evict is None:
                    nxt[here], to[k] = k, here  # nobody pushed it and it is home: it stays
                else:
                    self.push(k, None, FREE)
        return ZonePlan(self.to, self.evictions, self.new_routes, order)

    def untie(self, order: list[int]) -> None:
        """Commit routes around the highest stuck robot of the zone, if any."""
        zone, owner, m = self.zone, self.owner, self.members
        after, routes = self.knot_after, self.routes
        for k in order:
            s = m[k]
            if s.stuck < after or s.stuck % after or routes[k]:
                continue  # the common case, read without a call
            attempt = _attempt(s.stuck, after)
            if attempt and owner[s.cell] == zone and s.cell != self.goals[k]:
                allowed = lambda c: owner[c] == zone  # noqa: E731
                routes = escalate(k, self.cells, self.dist, self.nbr, allowed, attempt, self.knot_grow)
                for j, route in routes.items():
                    self.routes[j] = route
                    self.new_routes[m[j].robot] = route
                return

    def cleanup(self) -> None:
        for c in self.cells:
            self.now[c] = FREE
        for c in self.to:
            if c != FREE:
                self.next[c] = FREE

    def ranked(self, k: int, pusher: int = FREE) -> list[Cell]:
        """Owned neighbours and the own cell, nearest to the goal first; an
        eviction into an owned cell goes first and staying last; a robot on a
        committed route has its next route cell (or, away from its home
        zone, only its own cell)."""
        here, d, h, zone, owner = self.cells[k], self.dist[k], self.hash[k], self.zone, self.owner
        route = self.routes[k]
        if route:
            step = route[0]
            if owner[here] == zone and (step == here or (step in self.nbr[here] and owner[step] == zone)):
                return [step]
            return [here]
        now = self.now
        owned = self.owned.get(here)
        if owned is None:
            owned = self.owned[here] = tuple(
                (i, u) for i, u in enumerate(self.nbr[here]) if owner[u] == zone
            )
        # nearest first; among equals a free cell before one whose robot must be
        # pushed; a pushed robot, among equals, out of its pusher's way first
        if pusher == FREE:
            keyed = [(d[u] << 5 | (now[u] != FREE) << 4 | (h >> (4 * i)) & 15, u) for i, u in owned]
            keyed.append((d[here] << 5 | (h >> 16) & 15, here))
        else:
            dp = self.dist[pusher]
            keyed = [((d[u], -dp[u], now[u] != FREE, (h >> (4 * i)) & 15), u) for i, u in owned]
            keyed.append(((d[here], -dp[here], False, (h >> 16) & 15), here))
        keyed.sort()
        out = [u for _, u in keyed]
        ev = self.members[k].evict
        if ev is not None and ev.cell in out and ev.cell != here:
            out.remove(ev.cell)
            out.remove(here)
            out = [ev.cell, *out, here]
        return out

    def escape(self, k: int, pusher_cell: Cell) -> Cell:
        """k's best way out of its cell into a cell another zone owns."""
        here, d, h = self.cells[k], self.dist[k], self.hash[k]
        outside = [
            (d[u] << 4 | (h >> (4 * i)) & 15, u)
            for i, u in enumerate(self.nbr[here])
            if self.owner[u] != self.zone and u != pusher_cell
        ]
        return min(outside)[1] if outside else FREE

    def push(self, k: int, root: Key | None, pusher_cell: Cell, pusher: int = FREE) -> bool:
        """Decide robot k's next cell; False if it had to stay. ``root`` is
        the rank of the robot whose push reached k (None if k decides on its
        own); ``pusher`` comes from ``pusher_cell``."""
        here, to, now, nxt = self.cells[k], self.to, self.now, self.next
        choices = self.ranked(k, pusher)
        # a swap backs k out; with no owned cell to back into it would only
        # stall, and a robot on a committed route follows only its route
        can_back_out = self.swap and choices[-1] != here and not self.routes[k]
        partner = self.swap_partner(k, choices[0]) if can_back_out else FREE
        if partner != FREE:
            choices.reverse()  # back out ahead of the partner
        for rank, u in enumerate(choices):
            if nxt[u] != FREE:
                continue
            j = now[u]
            if j != FREE and j != k:
                tj = to[j]
                if tj == here:
                    continue  # swap
                if tj != FREE and self.closes_cycle(k, u):
                    continue
            nxt[u], to[k] = k, u
            if j != FREE and j != k and to[j] == FREE and not self.push(j, root or self.key[k], here, k):
                continue
            if partner != FREE and rank == 0:
                self.pull(k, partner)
            return True
        nxt[here], to[k] = k, here
        if root is not None:
            self.ask_eviction(k, root, pusher_cell)
        return False

    def ask_eviction(self, k: int, root: Key, pusher_cell: Cell) -> None:
        cell = self.escape(k, pusher_cell)
        if cell != FREE:
            robot = self.members[k].robot
            key = inherited(root, robot)
            old = self.evictions.get(robot)
            if old is None or key > old.key:
                self.evictions[robot] = Eviction(cell, key)

    def closes_cycle(self, k: int, cell: Cell) -> bool:
        """Would k entering ``cell`` close a ring of robots each entering the
        cell the next one leaves?"""
        now, to = self.now, self.to
        while True:
            j = now[cell]
            if j == FREE:
                return False
            if j == k:
                return True
            nxt = to[j]
            if nxt == FREE or nxt == cell:
                return False
            cell = nxt

    def pull(self, k: int, partner: int) -> None:
        """The swap partner follows k into the cell k leaves."""
        here = self.cells[k]
        if (
            self.to[partner] == FREE
            and not self.routes[partner]
            and self.next[here] == FREE
            and self.owner[here] == self.zone
            and not self.closes_cycle(partner, here)
        ):
            self.next[here], self.to[partner] = partner, here

    # -- corridor swaps -------------------------------------------------------

    def swap_partner(self, k: int, best: Cell) -> int:
        """The robot k must swap with to make progress, or FREE."""
        here, now, to = self.cells[k], self.now, self.to
        j = now[best]
        if (
            j != FREE
            and j != k
            and to[j] == FREE
            and self.swap_required(k, j, here, best)
            and self.swap_possible(best, here)
        ):
            return j
        if best != here:  # clear the way for a robot behind k (push-and-swap's clear)
            for u in self.nbr[here]:
                j = now[u]
                if (
                    j != FREE
                    and u != best
                    and self.swap_required(j, k, here, best)
                    and self.swap_possible(best, here)
                ):
                    return j
        return FREE

    def exits(self, v: Cell, came: Cell) -> tuple[int, Cell]:
        """Ways on from v other than back to ``came`` (a dead end held by a
        robot parked on its goal is no way on), and the last one seen."""
        n, last = 0, FREE
        for u in self.nbr[v]:
            if u == came:
                continue
            j = self.now[u]
            if j != FREE and self.goals[j] == u and len(self.nbr[u]) == 1:
                continue
            n, last = n + 1, u
        return n, last

    def swap_required(self, pusher: int, puller: int, v_pusher: Cell, v_puller: Cell) -> bool:
        """Walking on from the puller toward the pusher's goal, is there no
        branch where the two could pass, while the puller wants to go back
        the way the pusher came?"""
        dp = self.dist[pusher]
        while dp[v_puller] < dp[v_pusher]:
            n, on = self.exits(v_puller, v_pusher)
            if n >= 2:
                return False
            if n == 0:
                break
            v_pusher, v_puller = v_puller, on
        dq = self.dist[puller]
        return dq[v_pusher] < dq[v_puller] and (
            dp[v_pusher] == 0 or dp[v_puller] < dp[v_pusher]
        )

    def swap_possible(self, v_pusher: Cell, v_puller: Cell) -> bool:
        """Backing out from v_puller away from v_pusher, is there a branch?"""
        start = v_pusher
        while v_puller != start:
            n, on = self.exits(v_puller, v_pusher)
            if n >= 2:
                return True
            if n == 0:
                return False
            v_pusher, v_puller = v_puller, on
        return False
