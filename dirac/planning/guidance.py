"""Guidance: the potentials robots descend, shaped by traffic rules.

Plain BFS distance makes robots meet head-on in 1-wide aisles, where one of
them must back out. Warehouses fix that with one-way aisles; here the rule is
soft and derived from the map alone, so every robot computes the same
potential without a message:

* a *corridor cell* has exactly two free neighbours, opposite each other;
* horizontal corridors alternate east / west by the rank of their row among
  the rows that hold corridor cells, vertical ones south / north by column
  rank (so parallel aisles alternate whatever their spacing);
* a step against the preferred direction of the cell it leaves or enters
  costs ``1 + one_way``; every other step costs 1.

Optionally, entering a cell in ``goal_cells`` costs ``goal_penalty`` more, so
routes avoid cells where other robots will park (the instance's goals are
shared like the map in one-shot MAPF).

Potentials are integers in units of 1/SCALE step, computed by Dijkstra over
the reversed graph from the goal (scipy, in C).
"""

from __future__ import annotations

from array import array
from typing import Iterable

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ..world.distance import Distances, Field, FieldCache
from ..world.grid import Cell, Grid
from .lazy_field import Adjacency, LazyField, adjacency

SCALE = 4
UNREACHABLE = 0xFFFFFFFF


def preferred_directions(grid: Grid) -> dict[Cell, Cell]:
    """Corridor cell -> preferred step (as a cell offset: ±1 or ±width)."""
    w, nbr = grid.width, grid.neighbor_table
    horizontal, vertical = [], []
    for c in grid.free_cells().tolist():
        ns = set(nbr[c])
        if ns == {c - 1, c + 1}:
            horizontal.append(c)
        elif ns == {c - w, c + w}:
            vertical.append(c)
    row_rank = {r: k for k, r in enumerate(sorted({c // w for c in horizontal}))}
    col_rank = {q: k for k, q in enumerate(sorted({c % w for c in vertical}))}
    out = {c: (1 if row_rank[c // w] % 2 == 0 else -1) for c in horizontal}
    out.update({c: (w if col_rank[c % w] % 2 == 0 else -w) for c in vertical})
    return out


class Guidance:
    """Guided potential fields, one per goal, cached; ``field`` like Distances."""

    def __init__(
        self,
        grid: Grid,
        one_way: float = 2.0,
        goal_cells: Iterable[Cell] = (),
        goal_penalty: float = 0.0,
        max_bytes: int = 4 << 30,
    ) -> None:
        if one_way < 0 or goal_penalty < 0:
            raise ValueError("guidance penalties must be >= 0")
        self.grid = grid
        self.one_way, self.goal_penalty = one_way, goal_penalty
        self._free = grid.free_cells()
        self._index = np.full(grid.size, -1, dtype=np.int64)
        self._index[self._free] = np.arange(len(self._free))
        self._reversed = self._graph(set(goal_cells))
        self._cache = FieldCache(max_bytes)
        self._adj: Adjacency | None = None  # for lazy fields, built with the first one
        self._open = bytes(grid.free.ravel().astype(np.uint8))
        self.unreachable = UNREACHABLE
        self.computed = 0  # fields made (lazy or whole)
        self.full_computed = 0  # lazy fields that went whole

    def _graph(self, goals: set[Cell]) -> csr_matrix:
        """Edge v -> u weighted with the cost of the step u -> v (reversed, so
        Dijkstra from a goal gives the cost *to* it)."""
        pref = preferred_directions(self.grid)
        against = round(self.one_way * SCALE)
        parked = round(self.goal_penalty * SCALE)
        rows, cols, costs = [], [], []
        nbr, idx = self.grid.neighbor_table, self._index
        for u in self._free.tolist():
            for v in nbr[u]:
                step = v - u
                cost = SCALE
                if pref.get(u) == -step or pref.get(v) == -step:
                    cost += against
                if v in goals:
                    cost += parked
                rows.append(idx[v])
                cols.append(idx[u])
                costs.append(cost)
        n = len(self._free)
        return csr_matrix((np.array(costs, dtype=np.float64), (rows, cols)), shape=(n, n))

    def field(self, goal: Cell) -> Field | LazyField:
        """The goal's field, settled lazily: most are read only near the goal."""
        cached = self._cache.get(goal)
        if cached is not None:
            return cached
        self.grid.check_free(goal, "goal")
        if self._adj is None:
            self._adj = adjacency(self.grid, self._free, self._reversed)
        f = LazyField(goal, self._adj, self._open, self.grid.width, self._full)
        self.computed += 1
        self._cache.put(goal, f)
        return f

    def prefetch(self, goals: Iterable[Cell], batch: int = 256) -> None:
        """Compute many fields in few scipy calls (the per-call overhead
        dominates on small maps)."""
        todo = sorted({g for g in goals if g not in self._cache})
        for g in todo:
            self.grid.check_free(g, "goal")
        for i in range(0, len(todo), batch):
            self._compute(todo[i : i + batch])

    def _compute(self, goals: list[Cell]) -> list[Field]:
        fields = self._rows(goals)
        for goal, out in zip(goals, fields):
            self.computed += 1
            self._cache.put(goal, out)
        return fields

    def _full(self, goal: Cell) -> Field:
        """A lazy field's whole field (it holds it; the cache holds the lazy field)."""
        self.full_computed += 1
        return self._rows([goal])[0]

    def _rows(self, goals: list[Cell]) -> list[Field]:
        rows = dijkstra(self._reversed, directed=True, indices=self._index[goals])
        rows = np.atleast_2d(rows)
        fields = []
        for d in rows:
            full = np.full(self.grid.size, UNREACHABLE, dtype=np.uint32)
            ok = np.isfinite(d)
            full[self._free[ok]] = d[ok].astype(np.uint32)
            out = array("I")
            out.frombytes(full.tobytes())
            fields.append(out)
        return fields


class FieldMemo:
    """goal -> field through a plain dict in front of a cached provider: the
    planner asks once per robot per tick, and an LRU's bookkeeping there
    costs more than the planning. Bounded: cleared when it grows past
    ``limit`` goals (the provider keeps its own cache)."""

    def __init__(self, provider: Distances | Guidance, limit: int = 4096) -> None:
        self.provider, self.limit = provider, limit
        self.memo: dict[Cell, Field] = {}  # read-only for callers: memo.get(goal) before a call

    def __call__(self, goal: Cell) -> Field:
        f = self.memo.get(goal)
        if f is None:
            if len(self.memo) >= self.limit:
                self.memo.clear()
            f = self.memo[goal] = self.provider.field(goal)
        return f


def potentials(
    grid: Grid,
    distances: Distances,
    one_way: float = 0.0,
    goal_cells: Iterable[Cell] = (),
    goal_penalty: float = 0.0,
) -> Distances | Guidance:
    """The fields the planner descends: plain BFS distances when no rule applies."""
    if one_way == 0 and goal_penalty == 0:
        return distances
    return Guidance(grid, one_way, goal_cells, goal_penalty)
