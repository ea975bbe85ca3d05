"""astar (shortest 4-connected routes) and descend (walking down a distance field)."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from dirac.planning.astar import astar, descend
from dirac.world.distance import Distances
from dirac.world.grid import CellError, Grid


def grid_of(*rows: str) -> Grid:
    return Grid(np.array([[ch == "." for ch in row] for row in rows]))


def bfs(free: np.ndarray, start: int) -> dict[int, int]:
    """Independent BFS on the boolean array: {reachable cell: distance}."""
    h, w = free.shape
    dist = {start: 0}
    queue = deque([start])
    while queue:
        c = queue.popleft()
        r, k = divmod(c, w)
        for rr, kk in ((r - 1, k), (r + 1, k), (r, k - 1), (r, k + 1)):
            u = rr * w + kk
            if 0 <= rr < h and 0 <= kk < w and free[rr, kk] and u not in dist:
                dist[u] = dist[c] + 1
                queue.append(u)
    return dist


def assert_free_walk(g: Grid, path: list[int], start: int, goal: int) -> None:
    assert path[0] == start and path[-1] == goal
    for a, b in zip(path, path[1:]):
        assert g.is_free(a) and g.is_free(b)
        assert g.manhattan(a, b) == 1
        assert b in g.neighbors(a)


@st.composite
def problems(draw: st.DrawFn) -> tuple[Grid, int, int]:
    h = draw(st.integers(1, 8))
    w = draw(st.integers(1, 8))
    cells = draw(st.lists(st.booleans(), min_size=h * w, max_size=h * w))
    start = draw(st.integers(0, h * w - 1))
    goal = draw(st.integers(0, h * w - 1))
    cells[start] = cells[goal] = True
    return Grid(np.array(cells, dtype=bool).reshape(h, w)), start, goal


# A 5x2 map on which the default (Manhattan) A* returns a 7-step path; the shortest is 5.
DETOUR = ("..", "..", "..", "@.", "..")

def test_unique_shortest_route_through_a_maze() -> None:
    g = grid_of(".@...", ".@.@.", "...@.")
    assert astar(g, 0, 4) == [0, 5, 10, 11, 12, 7, 2, 3, 4]


def test_route_around_an_obstacle_is_shortest() -> None:
    g = grid_of(*DETOUR)
    path = astar(g, 1, 8)
    assert_free_walk(g, path, 1, 8)
    assert len(path) - 1 == 5


def test_start_equal_to_goal_is_a_one_cell_path() -> None:
    assert astar(grid_of("...", ".@."), 3, 3) == [3]


def test_unreachable_goal_gives_an_empty_path() -> None:
    assert astar(grid_of(".@.", ".@.", ".@."), 0, 2) == []


@pytest.mark.parametrize("start, goal, fragment", [
    (1, 0, r"start 1 \(row 0, col 1\) is on an obstacle"),
    (0, 1, r"goal 1 \(row 0, col 1\) is on an obstacle"),
    (-1, 0, "off the 2x3 map"),
    (0, 6, "off the 2x3 map"),
])
def test_bad_start_or_goal_raises_cell_error(start: int, goal: int, fragment: str) -> None:
    with pytest.raises(CellError, match=fragment):
        astar(grid_of(".@.", "..."), start, goal)


@settings(deadline=None)
@given(problems())
def test_path_is_a_free_four_neighbour_walk_from_start_to_goal(case: tuple[Grid, int, int]) -> None:
    g, start, goal = case
    path = astar(g, start, goal)
    if path:
        assert_free_walk(g, path, start, goal)
        assert len(path) - 1 >= bfs(g.free, start)[goal]


@settings(deadline=None)
@given(problems())
def test_path_is_empty_exactly_when_the_goal_is_unreachable(case: tuple[Grid, int, int]) -> None:
    g, start, goal = case
    assert (astar(g, start, goal) == []) == (goal not in bfs(g.free, start))


@settings(deadline=None)
@given(problems())
@example((grid_of(*DETOUR), 1, 8))
def test_path_length_equals_the_bfs_distance(case: tuple[Grid, int, int]) -> None:
    g, start, goal = case
    path = astar(g, start, goal)
    reach = bfs(g.free, start)
    assert (len(path) - 1 if path else None) == reach.get(goal)


@settings(deadline=None)
@given(problems())
@example((grid_of(*DETOUR), 1, 8))
def test_exact_field_heuristic_gives_the_shortest_path(case: tuple[Grid, int, int]) -> None:
    g, start, goal = case
    field = Distances(g).field(goal)
    path = astar(g, start, goal, field.__getitem__)
    reach = bfs(g.free, start)
    assert (len(path) - 1 if path else None) == reach.get(goal)
    if path:
        assert_free_walk(g, path, start, goal)


def test_descend_breaks_ties_up_left_right_down() -> None:
    g = grid_of("...", "...", "...")
    field = Distances(g).field(8)
    # from 0: right (1) before down (3); from 1: right (2) before down (4); ...
    assert descend(field, 0, g.neighbor_table, 10) == [1, 2, 5, 8]


def test_descend_stops_after_length_cells() -> None:
    g = grid_of("...", "...", "...")
    field = Distances(g).field(8)
    assert descend(field, 0, g.neighbor_table, 2) == [1, 2]
    assert descend(field, 0, g.neighbor_table, 0) == []


def test_descend_from_the_goal_or_toward_an_unreachable_goal_is_empty() -> None:
    g = grid_of(".@.", ".@.")
    d = Distances(g)
    assert descend(d.field(0), 0, g.neighbor_table, 5) == []
    assert descend(d.field(0), 2, g.neighbor_table, 5) == []


@settings(deadline=None)
@given(problems(), st.integers(0, 70))
def test_descend_walks_strictly_down_to_the_goal(case: tuple[Grid, int, int], length: int) -> None:
    g, start, goal = case
    field = Distances(g).field(goal)
    route = descend(field, start, g.neighbor_table, length)
    if field[start] == Distances(g).unreachable:
        assert route == []
        return
    assert len(route) == min(length, field[start])
    for a, b in zip([start] + route, route):
        assert b in g.neighbors(a)
        assert field[b] == field[a] - 1
    if length >= field[start]:
        assert (route[-1] if route else start) == goal
