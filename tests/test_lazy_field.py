"""Lazy guidance fields (dirac.planning.lazy_field) equal the whole fields.

A lazy field settles cells from the goal outward only as far as it is
read, then hands over to the whole scipy field; every read must give what
the whole field holds, wherever it is read first and in whatever order.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dirac.planning.guidance import UNREACHABLE, Guidance
from dirac.planning.lazy_field import FAR, LazyField
from dirac.world.grid import Grid
from dirac.world.movingai import parse_map, read_map

DATA = Path(__file__).resolve().parent / "data" / "mapf"
LARGE = (Path(__file__).resolve().parents[2] / "shared" / "data" / "mapf" / "lorr" / "2024-main-round"
         / "warehouse.domain" / "maps" / "warehouse_large.map")


def whole(guided: Guidance, goal: int) -> list[int]:
    return list(guided._rows([goal])[0])


def near(grid: Grid, goal: int, radius: int) -> list[int]:
    r0, c0 = divmod(goal, grid.width)
    return [r * grid.width + c for r in range(max(0, r0 - radius), min(grid.height, r0 + radius + 1))
            for c in range(max(0, c0 - radius), min(grid.width, c0 + radius + 1))]


def check_goals(grid: Grid, guided: Guidance, goals: list[int], rng: np.random.Generator) -> int:
    """Read each goal's field near the goal, then anywhere; returns how many stayed lazy."""
    lazy = 0
    for g in goals:
        want = whole(guided, g)
        f = guided.field(g)
        assert isinstance(f, LazyField)
        cells = near(grid, g, 3)
        for c in rng.permutation(cells).tolist():
            assert f[c] == want[c], (g, c)
        lazy += not f.complete
        for c in rng.integers(0, grid.size, 50).tolist():
            assert f[c] == want[c], (g, c)
    return lazy


def test_lazy_fields_equal_whole_fields_on_a_real_map() -> None:
    grid = read_map(DATA / "random-32-32-10.map")
    guided = Guidance(grid, one_way=5.0, goal_cells=grid.free_cells()[::7].tolist(), goal_penalty=1.0)
    rng = np.random.default_rng(3)
    goals = grid.free_cells().tolist()
    assert check_goals(grid, guided, goals, rng) > len(goals) // 2  # most stayed lazy near their goal
    f = guided.field(goals[5])
    assert list(f) == whole(guided, goals[5])  # every cell, in order


@pytest.mark.skipif(not LARGE.is_file(), reason=f"shared LoRR map not found at {LARGE}")
def test_lazy_fields_equal_whole_fields_on_warehouse_large() -> None:
    grid = read_map(LARGE)
    guided = Guidance(grid, one_way=5.0)
    rng = np.random.default_rng(1)
    goals = rng.choice(grid.free_cells(), 30, replace=False).tolist()
    assert check_goals(grid, guided, goals, rng) == len(goals)


def test_a_far_first_read_or_a_cut_off_cell_reads_as_the_whole_field() -> None:
    rows = ["..@" + "." * 20, "..@" + "." * 20, "..@" + "." * 20]
    grid = parse_map("type octile\nheight 3\nwidth 23\nmap\n" + "\n".join(rows) + "\n")
    guided = Guidance(grid, one_way=2.0)
    f = guided.field(0)
    assert f[1] == whole(guided, 0)[1] and not f.complete
    assert f[5] == UNREACHABLE  # the other side of the wall: everything reachable settled
    assert f[2] == UNREACHABLE  # an obstacle
    assert f[-1] == whole(guided, 0)[-1]  # array semantics
    with pytest.raises(IndexError):
        f[grid.size]
    far = guided.field(3)
    assert far[3 + FAR + 2] == whole(guided, 3)[3 + FAR + 2] and far.complete
    assert guided.full_computed == 1
