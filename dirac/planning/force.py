"""The paper's force-based resolver, faithfully (dirac-paper.tex, Path Planning).

Each robot q_i has a current cell C(q_i) and an intent I(q_i), the next
cell of its A* route. Against the other members of the zone its state is

* vertex collision   I(q_i) = I(q_j)
* edge collision     I(q_i) = C(q_j) and I(q_j) = C(q_i)
* static collision   I(q_i) = C(q_j) and I(q_j) = C(q_j)
* wait state         I(q_i) = C(q_i)
* deadlock           a collision that has kept it stuck ``deadlock_after`` ticks
* otherwise no collision,

and the force on it is

    collision: F = f·P(q_i)·I(q_j)     + f·P(q_j)·R(q_i)
    deadlock:  F = f·P(q_i)^s·I(q_j)   + f·P(q_j)·R(q_i)
    otherwise: F = f·(I(q_i) − C(q_i))

How the vectors are read: positions enter as displacements from the robot's
own cell, so I(q_j) stands for I(q_j) − C(q_i) (that is what makes the
no-collision case a step toward the intent). q_j is the highest-priority
robot q_i conflicts with. P(q) = 1 + (n − rank)/n ∈ (1, 2] is the priority
multiplier (rank 0 = highest of the n members), so P^s grows with the stuck
counter s: force ramping. R(q_i) is a random safe unit vector: a step to a
free cell that no member stands on and no higher-priority member intends,
drawn from the generator keyed by (seed, tick, robot); zero if none.

From force to move: the robot takes the unit step (up, left, right, down)
with the largest positive dot product with F, onto a free cell; with no
positive dot product it waits. The grant rule then filters the moves, so
two robots pushed into one cell cannot both get it.

This is the paper's model and it is kept selectable (``--resolver force``).
It has no backtracking, so robots meeting head-on in a 1-wide corridor have
no safe side step and wait for ever: the benchmarks show it.
"""

from __future__ import annotations

from typing import Sequence

from ..world.distance import Distances
from ..world.grid import Cell, Grid
from ..world.zones import ZoneId, ZoneLayout
from .guidance import FieldMemo
from .state import RobotState, ZonePlan, by_priority, mix, target, tie_hash

Vec = tuple[float, float]

VERTEX, EDGE, STATIC, WAIT, DEADLOCK, NONE = "vertex", "edge", "static", "wait", "deadlock", "none"


def classify(i: int, cells: Sequence[Cell], intents: Sequence[Cell]) -> list[tuple[str, int]]:
    """Every (collision kind, j) for robot i against the others; [('wait', i)]
    when it means to stay, [] when it has no collision."""
    return _Index(cells, intents).classify(i)


class _Index:
    """Who stands on and who intends each cell, so classifying is O(1) a robot."""

    def __init__(self, cells: Sequence[Cell], intents: Sequence[Cell]) -> None:
        self.cells, self.intents = cells, intents
        self.at = {c: k for k, c in enumerate(cells)}
        self.wanting: dict[Cell, list[int]] = {}
        for k, c in enumerate(intents):
            self.wanting.setdefault(c, []).append(k)

    def classify(self, i: int) -> list[tuple[str, int]]:
        ci, ii = self.cells[i], self.intents[i]
        if ii == ci:
            return [(WAIT, i)]
        out = [(VERTEX, j) for j in self.wanting[ii] if j != i]
        j = self.at.get(ii)
        if j is not None and j != i:
            ij = self.intents[j]
            if ij == ci:
                out.append((EDGE, j))
            elif ij == self.cells[j]:
                out.append((STATIC, j))
        return out

    def ring_partner(self, i: int) -> int | None:
        """The robot whose cell i wants, if i waits in a ring of them."""
        return self.at.get(self.intents[i]) if self.waits_in_ring(i) else None

    def waits_in_ring(self, i: int) -> bool:
        """Deadlock from intents and cells alone: i wants the cell of a robot
        that wants the cell of ... a robot that wants i's cell."""
        seen, k = {i}, i
        while True:
            j = self.at.get(self.intents[k])
            if j is None or j == k:
                return False
            if j == i:
                return True
            if j in seen:
                return False
            seen.add(j)
            k = j


def state_of(i: int, index: _Index, stuck: int, deadlock_after: int) -> tuple[str, int]:
    """The paper's interaction state of robot i and the robot it is against."""
    conflicts = index.classify(i)
    if not conflicts:
        ring = index.ring_partner(i)
        return (DEADLOCK, ring) if ring is not None else (NONE, i)
    kind, j = conflicts[0]
    if kind != WAIT and (stuck >= deadlock_after or index.waits_in_ring(i)):
        return (DEADLOCK, j)
    return (kind, j)


class ForceResolver:
    """The paper's force model, per zone."""

    name = "force"

    def __init__(
        self,
        grid: Grid,
        zones: ZoneLayout,
        distances: Distances,
        seed: int = 0,
        f: float = 1.0,
        deadlock_after: int = 2,
    ) -> None:
        self.grid, self.zones, self.fields = grid, zones, FieldMemo(distances)
        self.nbr = grid.neighbor_table
        self.width = grid.width
        self.seed, self.f, self.deadlock_after = seed, f, deadlock_after

    def intent(self, s: RobotState, tick: int) -> Cell:
        """Next cell of the robot's shortest route (seeded tie-break)."""
        d = self.fields(target(s))
        if d[s.cell] == 0:
            return s.cell
        h = tie_hash(self.seed, tick, s.robot)
        options = [(d[u], (h >> (4 * k)) & 15, u) for k, u in enumerate(self.nbr[s.cell])]
        best = min(options, default=(d[s.cell], 0, s.cell))
        return best[2] if best[0] < d[s.cell] else s.cell

    def decide(self, zone: ZoneId, members: Sequence[RobotState], tick: int) -> ZonePlan:
        members = list(members)
        n = len(members)
        cells = [m.cell for m in members]
        intents = [self.intent(m, tick) for m in members]
        index = _Index(cells, intents)
        order = by_priority(members)
        rank = {k: r for r, k in enumerate(order)}
        power = [1.0 + (n - rank[k]) / n for k in range(n)]
        taken = set(cells)  # no safe side step onto a robot, or into a higher one's intent
        out = list(cells)
        for k in order:
            out[k] = self.step_along(cells[k], self.force(k, members[k], index, power, rank, taken, tick))
            taken.add(intents[k])
        return ZonePlan(out, {}, {}, order)

    def force(
        self,
        i: int,
        s: RobotState,
        index: _Index,
        power: Sequence[float],
        rank: dict[int, int],
        taken: set[Cell],
        tick: int,
    ) -> Vec:
        here, intents = index.cells[i], index.intents
        conflicts = index.classify(i)
        if not conflicts:
            ring = index.ring_partner(i)  # no pairwise collision, but a ring: deadlock
            if ring is None:
                return self.scaled(self.disp(here, intents[i]), self.f)
            conflicts = [(DEADLOCK, ring)]
        kind, j = min(conflicts, key=lambda kj: rank[kj[1]])
        if kind == WAIT:
            return (0.0, 0.0)
        deadlock = kind == DEADLOCK or s.stuck >= self.deadlock_after or index.waits_in_ring(i)
        toward = self.disp(here, intents[j])
        side = self.safe_vector(here, s.robot, taken, tick)
        push = power[i] ** max(s.stuck, 1) if deadlock else power[i]
        return (
            self.f * push * toward[0] + self.f * power[j] * side[0],
            self.f * push * toward[1] + self.f * power[j] * side[1],
        )

    def safe_vector(self, here: Cell, robot: int, taken: set[Cell], tick: int) -> Vec:
        safe = [u for u in self.nbr[here] if u not in taken]
        if not safe:
            return (0.0, 0.0)
        pick = safe[mix(self.seed, tick, robot, 1) % len(safe)]
        return self.disp(here, pick)

    def step_along(self, here: Cell, force: Vec) -> Cell:
        best, best_dot = here, 1e-9
        for u in self.nbr[here]:
            dr, dc = self.disp(here, u)
            dot = force[0] * dr + force[1] * dc
            if dot > best_dot:
                best, best_dot = u, dot
        return best

    def disp(self, a: Cell, b: Cell) -> Vec:
        ar, ac = divmod(a, self.width)
        br, bc = divmod(b, self.width)
        return (float(br - ar), float(bc - ac))

    @staticmethod
    def scaled(v: Vec, k: float) -> Vec:
        return (v[0] * k, v[1] * k)
