"""Lazily settled guidance fields: exact Dijkstra, only as far as it is read.

Most fields a fleet asks for belong to idle robots, whose goal is the cell
they stand on; the planner reads a few cells round it (when the robot is
pushed), yet a whole-map Dijkstra costs ~5 ms on a 70k-cell warehouse. A
:class:`LazyField` runs the same Dijkstra (same graph, integer costs, so the
same values) in Python, settling cells from the goal outward until the cell
read is settled; past ``budget`` settled cells, or for a first read far from
the goal, it hands over to the full scipy field. Either way every read gives
the value the full field holds.
"""

from __future__ import annotations

from heapq import heappop, heappush
from typing import Callable

import numpy as np
from scipy.sparse import csr_matrix

from ..world.distance import Field
from ..world.grid import Cell, Grid

UNREACHABLE = 0xFFFFFFFF
BUDGET = 512  # settled cells before the full field is cheaper (~5 ms of scipy)
FAR = 12  # a first read this many steps (Manhattan) from the goal: full field at once

Adjacency = list[tuple[tuple[Cell, int], ...]]  # cell -> ((cell, cost), ...) along the reversed graph


def adjacency(grid: Grid, free: np.ndarray, reversed_graph: csr_matrix) -> Adjacency:
    """The reversed graph scipy runs on, per cell (free-cell indices mapped back to cells)."""
    g = reversed_graph.tocsr()
    ptr, cols, w = g.indptr.tolist(), free[g.indices].tolist(), g.data.astype(np.int64).tolist()
    out: Adjacency = [()] * grid.size
    for i, c in enumerate(free.tolist()):
        out[c] = tuple(zip(cols[ptr[i]:ptr[i + 1]], w[ptr[i]:ptr[i + 1]]))
    return out


class LazyField:
    """``field[cell]`` like a full field's array; settles on demand."""

    __slots__ = ("goal", "_vals", "_heap", "_adj", "_open", "_full", "_width")
    itemsize = 4  # as a full field's array, for FieldCache's accounting

    def __init__(self, goal: Cell, adj: Adjacency, open_: bytes, width: int,
                 full: Callable[[Cell], Field]) -> None:
        """``open_[cell]``: 1 on a free cell; ``full(goal)``: the whole field."""
        self.goal, self._adj, self._open, self._width, self._full = goal, adj, open_, width, full
        self._vals: dict[Cell, int] | Field = {}
        self._heap: list[tuple[int, Cell]] = [(0, goal)]

    def __len__(self) -> int:
        return len(self._open)

    def __getitem__(self, c: Cell) -> int:
        try:
            return self._vals[c]
        except KeyError:
            return self._settle(c)

    @property
    def complete(self) -> bool:
        """True once the full field took over (or the reachable part is all settled)."""
        return not isinstance(self._vals, dict) or not self._heap

    def _settle(self, c: Cell) -> int:
        n = len(self._open)
        if c < 0:  # array semantics
            c += n
        if not 0 <= c < n:
            raise IndexError("field index out of range")
        vals = self._vals
        if c in vals:
            return vals[c]
        if not self._open[c]:
            vals[c] = UNREACHABLE
            return UNREACHABLE
        if not vals and _manhattan(self.goal, c, self._width) > FAR:
            return self._go_full(c)
        heap, adj = self._heap, self._adj
        while heap:
            d, x = heappop(heap)
            if x in vals:
                continue
            vals[x] = d
            for u, w in adj[x]:
                if u not in vals:
                    heappush(heap, (d + w, u))
            if x == c:
                return d
            if len(vals) > BUDGET:
                return self._go_full(c)
        vals[c] = UNREACHABLE  # the reachable part is settled: the rest is cut off
        return UNREACHABLE

    def _go_full(self, c: Cell) -> int:
        self._vals = self._full(self.goal)
        self._heap = []
        return self._vals[c]


def _manhattan(a: Cell, b: Cell, width: int) -> int:
    return abs(a // width - b // width) + abs(a % width - b % width)
