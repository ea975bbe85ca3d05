"""Where migrating robots go: the nearest free cells of the target zone's core."""

from __future__ import annotations

from collections import deque
from functools import lru_cache
from typing import Mapping

import numpy as np

from ..world.grid import Cell, Grid
from ..world.zones import ZoneLayout

FAR = np.iinfo(np.int32).max


@lru_cache(maxsize=256)
def _core_field(grid: Grid, layout: ZoneLayout, zone: int) -> np.ndarray:
    """BFS distance from every cell to the zone's core (0 inside it)."""
    dist = np.full(grid.height * grid.width, FAR, dtype=np.int32)
    z = layout.zones[zone]
    q: deque[Cell] = deque()
    for r in range(z.row0, z.row1 + 1):
        for c in range(z.col0, z.col1 + 1):
            cell = r * grid.width + c
            if grid.is_free(cell):
                dist[cell] = 0
                q.append(cell)
    nbr = grid.neighbor_table
    while q:
        c = q.popleft()
        d = dist[c] + 1
        for n in nbr[c]:
            if dist[n] > d:
                dist[n] = d
                q.append(n)
    return dist


def migration_targets(
    grid: Grid, layout: ZoneLayout, to_zone: int, idle: Mapping[int, Cell], count: int
) -> list[tuple[int, Cell]]:
    """The ``count`` idle robots nearest to ``to_zone``'s core (ties: lower
    id), each with the core cell it reaches first along a shortest path."""
    dist = _core_field(grid, layout, to_zone)
    ranked = sorted((int(dist[c]), r) for r, c in idle.items() if dist[c] < FAR and dist[c] > 0)
    out = []
    for _, robot in ranked[:max(0, count)]:
        out.append((robot, _descend(grid, dist, idle[robot])))
    return out


def _descend(grid: Grid, dist: np.ndarray, cell: Cell) -> Cell:
    nbr = grid.neighbor_table
    while dist[cell] > 0:
        cell = min(nbr[cell], key=lambda n: (dist[n], n))
    return cell
