"""The paper's 30x30 map: 9 zones of 10x10 with static rectangular obstacles."""

from __future__ import annotations

from collections import deque

import numpy as np

from dirac.world.maps import PAPER_MAP, load_paper_map
from dirac.world.movingai import format_map, read_map

ZONE = 10


def components(mask: np.ndarray) -> list[set[tuple[int, int]]]:
    """4-connected components of the True cells, by BFS."""
    seen = np.zeros_like(mask, dtype=bool)
    found = []
    for start in zip(*np.nonzero(mask)):
        if seen[start]:
            continue
        seen[start] = True
        part, queue = set(), deque([start])
        while queue:
            r, c = queue.popleft()
            part.add((int(r), int(c)))
            for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                inside = 0 <= rr < mask.shape[0] and 0 <= cc < mask.shape[1]
                if inside and mask[rr, cc] and not seen[rr, cc]:
                    seen[rr, cc] = True
                    queue.append((rr, cc))
        found.append(part)
    return found


def test_shape_and_name() -> None:
    grid = load_paper_map()
    assert (grid.height, grid.width, grid.name) == (30, 30, "paper-30x30")


def test_resource_file_is_canonical() -> None:
    grid = read_map(str(PAPER_MAP))
    assert np.array_equal(grid.free, load_paper_map().free)
    assert PAPER_MAP.read_text(encoding="ascii") == format_map(grid)


def test_free_cells_connected() -> None:
    grid = load_paper_map()
    parts = components(grid.free)
    assert len(parts) == 1 and len(parts[0]) == int(grid.free.sum())


def test_free_cells_connected_by_grid_neighbors() -> None:
    grid = load_paper_map()
    start = int(grid.free_cells()[0])
    seen, queue = {start}, deque([start])
    while queue:
        for nxt in grid.neighbors(queue.popleft()):
            if nxt not in seen:
                seen.add(nxt)
                queue.append(nxt)
    assert len(seen) == len(grid.free_cells())


def test_every_zone_has_obstacles() -> None:
    blocked = ~load_paper_map().free
    for zr in range(3):
        for zc in range(3):
            zone = blocked[ZONE * zr : ZONE * (zr + 1), ZONE * zc : ZONE * (zc + 1)]
            assert zone.any(), (zr, zc)


def test_blocked_fraction() -> None:
    assert 0.10 <= float((~load_paper_map().free).mean()) <= 0.20


def test_obstacles_are_rectangles_inside_one_zone() -> None:
    for part in components(~load_paper_map().free):
        rows = [r for r, _ in part]
        cols = [c for _, c in part]
        height, width = max(rows) - min(rows) + 1, max(cols) - min(cols) + 1
        assert len(part) == height * width, f"obstacle at {min(part)} is not a rectangle"
        assert min(rows) // ZONE == max(rows) // ZONE and min(cols) // ZONE == max(cols) // ZONE


def test_zone_borders_are_open() -> None:
    # Both cells on either side of each zone border are free: crossings everywhere.
    free = load_paper_map().free
    for k in (ZONE - 1, ZONE, 2 * ZONE - 1, 2 * ZONE):
        assert free[k, :].all() and free[:, k].all(), k
