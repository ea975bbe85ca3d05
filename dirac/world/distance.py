"""Shortest-path distance fields on the static map.

A field for goal g holds, for every cell, the 4-connected distance to g
(``unreachable`` on obstacles and cut-off cells). Fields are exact A*
heuristics, job costs, and the planner's potential. They are computed by
scipy's C breadth-first search; the BFS order is then cut into levels with
a binary search, so a 38,586-cell warehouse costs well under a millisecond
per goal (see ``_levels``).
"""

from __future__ import annotations

from array import array
from collections import OrderedDict
from typing import Iterable, Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order

from .grid import Cell, Grid

Field = array  # field[cell] -> distance; typecode 'H' or 'I'


class FieldCache:
    """Fields by goal, least recently used dropped first past ``max_bytes``.
    A field handed out stays valid after eviction (the caller holds it)."""

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = max_bytes
        self._fields: OrderedDict[Cell, Field] = OrderedDict()
        self._bytes = 0

    def __contains__(self, goal: Cell) -> bool:
        return goal in self._fields

    def get(self, goal: Cell) -> Field | None:
        f = self._fields.get(goal)
        if f is not None:
            self._fields.move_to_end(goal)
        return f

    def put(self, goal: Cell, f: Field) -> None:
        size = f.itemsize * len(f)
        if size > self.max_bytes:
            return
        self._fields[goal] = f
        self._bytes += size
        while self._bytes > self.max_bytes:
            _, old = self._fields.popitem(last=False)
            self._bytes -= old.itemsize * len(old)


class Distances:
    """Cached BFS distance fields of one grid, bounded by ``max_bytes``.

    Fields handed out stay valid after eviction (the caller keeps its
    reference); eviction only drops the cache's own copy.
    """

    def __init__(self, grid: Grid, max_bytes: int = 4 << 30) -> None:
        self.grid = grid
        self._free = grid.free_cells()
        self._index = np.full(grid.size, -1, dtype=np.int64)
        self._index[self._free] = np.arange(len(self._free))
        self._graph = _free_graph(grid, self._free, self._index)
        wide = len(self._free) >= 0xFFFF
        self.typecode = "I" if wide else "H"
        self.unreachable = 0xFFFFFFFF if wide else 0xFFFF
        self._dtype = np.uint32 if wide else np.uint16
        self._cache = FieldCache(max_bytes)
        self.computed = 0  # fields computed so far (for benchmarks)

    def field(self, goal: Cell) -> Field:
        """Distance of every cell to ``goal``; raises CellError on a bad goal."""
        cached = self._cache.get(goal)
        if cached is not None:
            return cached
        self.grid.check_free(goal, "goal")
        out = self._compute(goal)
        self._cache.put(goal, out)
        return out

    def dist(self, a: Cell, b: Cell) -> int:
        """Shortest-path length from a to b (``unreachable`` if none)."""
        self.grid.coord(a)  # CellError off the map
        return self.field(b)[a]

    def prefetch(self, goals: Iterable[Cell], batch: int = 0) -> None:
        for g in sorted(set(goals)):
            self.field(g)

    def _compute(self, goal: Cell) -> Field:
        src = int(self._index[goal])
        order, pred = breadth_first_order(
            self._graph, src, directed=True, return_predecessors=True
        )
        levels = _levels(order, pred, self._index_of(order))
        full = np.full(self.grid.size, self.unreachable, dtype=self._dtype)
        full[self._free[order]] = levels
        self.computed += 1
        out = array(self.typecode)
        out.frombytes(full.tobytes())
        return out

    def _index_of(self, order: np.ndarray) -> np.ndarray:
        pos = np.empty(len(self._free), dtype=np.int64)
        pos[order] = np.arange(len(order))
        return pos


def _levels(order: np.ndarray, pred: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """BFS depth of each node of ``order``, in order.

    In BFS order the parents' positions never decrease, so level L+1 starts
    at the first node whose parent lies at or after level L's start.
    """
    n = len(order)
    parent_pos = np.zeros(n, dtype=np.int64)
    if n > 1:
        parent_pos[1:] = pos[pred[order[1:]]]
    bounds = [0, 1]
    while bounds[-1] < n:
        bounds.append(int(np.searchsorted(parent_pos, bounds[-1], side="left")))
    return np.repeat(np.arange(len(bounds) - 1), np.diff(bounds))


def _free_graph(grid: Grid, free: np.ndarray, index: np.ndarray) -> csr_matrix:
    """Undirected 4-connected graph over the free cells, in free-cell indices."""
    width, flat = grid.width, grid.free.ravel()
    src, dst = [], []
    for step, same_row in ((1, True), (width, False)):
        a = free[free + step < grid.size]
        b = a + step
        ok = flat[b] & ((b % width != 0) if same_row else True)
        src.append(index[a[ok]])
        dst.append(index[b[ok]])
    s, d = np.concatenate(src), np.concatenate(dst)
    n = len(free)
    ones = np.ones(2 * len(s), dtype=np.int8)
    return csr_matrix((ones, (np.concatenate([s, d]), np.concatenate([d, s]))), shape=(n, n))


def lower_bound(
    distances: Distances, starts: Sequence[Cell], goals: Sequence[Cell]
) -> tuple[int, int]:
    """(sum of costs, makespan) lower bounds: each robot alone on its shortest path."""
    if len(starts) != len(goals):
        raise ValueError(f"{len(starts)} starts but {len(goals)} goals")
    costs = [distances.dist(s, g) for s, g in zip(starts, goals)]
    if any(c == distances.unreachable for c in costs):
        bad = next(i for i, c in enumerate(costs) if c == distances.unreachable)
        raise ValueError(f"robot {bad}: goal {goals[bad]} is unreachable from {starts[bad]}")
    return sum(costs), max(costs, default=0)
