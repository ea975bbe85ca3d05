"""Single-robot routes on the static map: A*, and descent on a distance field."""

from __future__ import annotations

import heapq
from typing import Callable, Mapping, Sequence, TypeVar

from ..world.grid import Cell, Grid

Heuristic = Callable[[Cell], int]
T = TypeVar("T")


def astar(grid: Grid, start: Cell, goal: Cell, h: Heuristic | None = None) -> list[Cell]:
    """Shortest 4-connected path from start to goal, both included; [] if none.

    ``h`` defaults to the Manhattan distance; an exact distance field
    (``field.__getitem__``) makes it expand only the path.
    """
    grid.check_free(start, "start")
    grid.check_free(goal, "goal")
    if h is None:
        def h(c: Cell, _g: Cell = goal) -> int:
            return grid.manhattan(c, _g)
    nbr = grid.neighbor_table
    parent: dict[Cell, Cell] = {start: start}
    cost = {start: 0}
    frontier = [(h(start), 0, start)]
    while frontier:
        _, neg_g, c = heapq.heappop(frontier)
        g = -neg_g
        if c == goal:
            return unwind(parent, goal)
        if g > cost[c]:
            continue
        for u in nbr[c]:
            gu = g + 1
            if gu < cost.get(u, 1 << 62):
                cost[u], parent[u] = gu, c
                # tie on f: prefer the deeper node (fewer re-expansions)
                heapq.heappush(frontier, (gu + h(u), -gu, u))
    return []


def unwind(parent: Mapping[T, T], last: T) -> list[T]:
    """The chain of ``parent`` links from its root (its own parent) to ``last``."""
    path = [last]
    while parent[last] != last:
        last = parent[last]
        path.append(last)
    path.reverse()
    return path


def descend(
    field: Sequence[int], start: Cell, neighbors: Sequence[tuple[Cell, ...]], length: int
) -> list[Cell]:
    """The first ``length`` cells after ``start`` of a shortest route to the
    field's goal (ties: the first neighbour in up, left, right, down order)."""
    route: list[Cell] = []
    c = start
    for _ in range(length):
        if field[c] == 0:
            break
        best = min(neighbors[c], key=field.__getitem__, default=c)
        if field[best] >= field[c]:
            break  # unreachable goal: no way down
        route.append(best)
        c = best
    return route
