"""Distances: exact BFS fields, the bounded cache, the field width, lower_bound."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dirac.world.distance import Distances, lower_bound
from dirac.world.grid import CellError, Grid

# 3x5, '@' blocked. {0,1,5,10,11,12} is one component, {3,4,8} another, 14 is alone.
SMALL = ("..@..", ".@@.@", "...@.")
U16 = 0xFFFF
U32 = 0xFFFFFFFF


def grid_of(*rows: str) -> Grid:
    return Grid(np.array([[ch == "." for ch in row] for row in rows]))


def bfs_field(free: np.ndarray, goal: int, unreachable: int) -> list[int]:
    """Independent 4-connected BFS on the boolean array itself."""
    h, w = free.shape
    out = [unreachable] * (h * w)
    out[goal] = 0
    queue = deque([divmod(goal, w)])
    while queue:
        r, c = queue.popleft()
        for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= rr < h and 0 <= cc < w and free[rr, cc] and out[rr * w + cc] == unreachable:
                out[rr * w + cc] = out[r * w + c] + 1
                queue.append((rr, cc))
    return out


@st.composite
def grid_and_goal(draw: st.DrawFn) -> tuple[Grid, int]:
    h = draw(st.integers(1, 9))
    w = draw(st.integers(1, 9))
    cells = draw(st.lists(st.booleans(), min_size=h * w, max_size=h * w))
    goal = draw(st.integers(0, h * w - 1))
    cells[goal] = True
    return Grid(np.array(cells, dtype=bool).reshape(h, w)), goal


def test_small_map_fields_are_exact() -> None:
    d = Distances(grid_of(*SMALL))
    u = d.unreachable
    assert list(d.field(0)) == [0, 1, u, u, u, 1, u, u, u, u, 2, 3, 4, u, u]
    assert list(d.field(8)) == [u, u, u, 1, 2, u, u, u, 0, u, u, u, u, u, u]
    assert list(d.field(14)) == [u] * 14 + [0]


def test_narrow_fields_use_uint16_and_0xffff() -> None:
    d = Distances(grid_of(*SMALL))
    f = d.field(0)
    assert (d.typecode, f.typecode, f.itemsize, d.unreachable) == ("H", "H", 2, U16)
    assert len(f) == 15


@settings(deadline=None)
@given(grid_and_goal())
def test_field_matches_independent_bfs_on_every_cell(case: tuple[Grid, int]) -> None:
    g, goal = case
    d = Distances(g)
    assert list(d.field(goal)) == bfs_field(g.free, goal, d.unreachable)


@settings(deadline=None, max_examples=30)
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 0.45))
def test_field_matches_bfs_on_larger_random_maps(seed: int, density: float) -> None:
    rng = np.random.default_rng(seed)
    free = rng.random((40, 50)) >= density
    goal = int(rng.integers(free.size))
    free.flat[goal] = True
    d = Distances(Grid(free))
    assert list(d.field(goal)) == bfs_field(free, goal, d.unreachable)


@settings(deadline=None)
@given(grid_and_goal(), st.data())
def test_dist_is_symmetric_and_reads_the_field(case: tuple[Grid, int], data: st.DataObject) -> None:
    g, goal = case
    d = Distances(g)
    start = data.draw(st.sampled_from(g.free_cells().tolist()))
    assert d.dist(start, goal) == d.field(goal)[start] == d.dist(goal, start)


def test_dist_exact_and_unreachable() -> None:
    d = Distances(grid_of(*SMALL))
    assert d.dist(12, 0) == 4
    assert d.dist(4, 8) == 2
    assert d.dist(3, 0) == U16
    assert d.dist(0, 0) == 0


def test_cache_hit_returns_the_same_object() -> None:
    d = Distances(grid_of(*SMALL))
    f = d.field(0)
    assert d.field(0) is f
    assert d.computed == 1


def test_prefetch_computes_each_goal_once() -> None:
    d = Distances(grid_of(*SMALL))
    d.prefetch([8, 0, 8, 0])
    assert d.computed == 2
    d.field(0), d.field(8)
    assert d.computed == 2


def test_eviction_keeps_handed_out_fields_valid() -> None:
    g = grid_of(*SMALL)
    d = Distances(g, max_bytes=30)  # exactly one 15-cell uint16 field
    a = d.field(0)
    b = d.field(8)  # evicts 0
    a2 = d.field(0)  # recomputed, evicts 8
    assert d.computed == 3
    assert a2 is not a
    assert list(a) == list(a2) == bfs_field(g.free, 0, U16)
    assert list(b) == bfs_field(g.free, 8, U16)


def test_eviction_drops_the_least_recently_used_field() -> None:
    d = Distances(grid_of(*SMALL), max_bytes=60)  # room for two fields
    f0 = d.field(0)
    d.field(8)
    assert d.field(0) is f0  # touch 0: 8 is now the oldest
    d.field(1)  # evicts 8
    assert d.field(0) is f0
    assert d.computed == 3
    d.field(8)
    assert d.computed == 4


def test_field_larger_than_the_cache_is_returned_but_not_kept() -> None:
    g = grid_of(*SMALL)
    d = Distances(g, max_bytes=10)
    a, b = d.field(0), d.field(0)
    assert a is not b
    assert d.computed == 2
    assert list(a) == list(b) == bfs_field(g.free, 0, U16)


def test_wide_typecode_on_a_300x300_map() -> None:
    free = np.ones((300, 300), dtype=bool)
    free[:, 150] = False  # wall: the right half is cut off
    d = Distances(Grid(free))
    f = d.field(0)
    assert (d.typecode, f.typecode, f.itemsize, d.unreachable) == ("I", "I", 4, U32)
    assert len(f) == 90_000
    assert f[299 * 300 + 149] == 299 + 149
    assert f[151] == U32 and f[150] == U32
    assert d.dist(0, 299 * 300 + 299) == U32


def test_wide_typecode_on_an_empty_300x300_map_holds_long_distances() -> None:
    d = Distances(Grid(np.ones((300, 300), dtype=bool)))
    assert d.typecode == "I"
    assert d.dist(0, 300 * 300 - 1) == 598


@pytest.mark.parametrize("blocked, typecode", [(0, "I"), (1, "H")])
def test_wide_threshold_is_65535_free_cells(blocked: int, typecode: str) -> None:
    free = np.ones((255, 257), dtype=bool)  # 65,535 cells
    free.flat[1 : 1 + blocked] = False
    d = Distances(Grid(free))
    assert d.typecode == typecode


@pytest.mark.parametrize("goal, fragment", [(2, r"goal 2 \(row 0, col 2\) is on an obstacle"),
                                            (15, "off the 3x5 map"), (-1, "off the 3x5 map")])
def test_bad_goal_raises_cell_error(goal: int, fragment: str) -> None:
    d = Distances(grid_of(*SMALL))
    with pytest.raises(CellError, match=fragment):
        d.field(goal)
    with pytest.raises(CellError, match=fragment):
        d.dist(0, goal)
    assert d.computed == 0


@pytest.mark.parametrize("start", [-1, 4])
def test_dist_rejects_an_off_map_start(start: int) -> None:
    d = Distances(grid_of("..", ".."))
    with pytest.raises(CellError, match="off the 2x2 map"):
        d.dist(start, 0)


def test_lower_bound_is_sum_and_max_of_distances() -> None:
    d = Distances(grid_of(*SMALL))
    assert lower_bound(d, [12, 3, 0], [0, 8, 0]) == (4 + 1 + 0, 4)


def test_lower_bound_of_no_robots_is_zero() -> None:
    assert lower_bound(Distances(grid_of(*SMALL)), [], []) == (0, 0)


def test_lower_bound_names_the_robot_with_an_unreachable_goal() -> None:
    d = Distances(grid_of(*SMALL))
    with pytest.raises(ValueError, match=r"robot 1: goal 0 is unreachable from 3"):
        lower_bound(d, [12, 3, 4], [0, 0, 0])


def test_lower_bound_rejects_mismatched_lengths() -> None:
    d = Distances(grid_of(*SMALL))
    with pytest.raises(ValueError, match=r"2 starts but 1 goals"):
        lower_bound(d, [0, 1], [0])
    with pytest.raises(ValueError, match=r"0 starts but 1 goals"):
        lower_bound(d, [], [0])


def test_lower_bound_bad_goal_raises_cell_error() -> None:
    d = Distances(grid_of(*SMALL))
    with pytest.raises(CellError, match="goal 7 .* on an obstacle"):
        lower_bound(d, [0], [7])
