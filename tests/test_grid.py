"""Grid: flat cells, bounds and obstacle errors, 4-neighbour order, Manhattan."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dirac.world.grid import CellError, Grid


def grid_of(*rows: str) -> Grid:
    """'.' free, '@' obstacle."""
    return Grid(np.array([[ch == "." for ch in row] for row in rows]))


@st.composite
def grids(draw: st.DrawFn, max_side: int = 8) -> Grid:
    h = draw(st.integers(1, max_side))
    w = draw(st.integers(1, max_side))
    cells = draw(st.lists(st.booleans(), min_size=h * w, max_size=h * w))
    return Grid(np.array(cells, dtype=bool).reshape(h, w))


@given(st.integers(1, 50), st.integers(1, 50), st.data())
def test_cell_and_coord_round_trip(height: int, width: int, data: st.DataObject) -> None:
    g = Grid(np.ones((height, width), dtype=bool))
    row = data.draw(st.integers(0, height - 1))
    col = data.draw(st.integers(0, width - 1))
    cell = g.cell(row, col)
    assert cell == row * width + col
    assert g.coord(cell) == (row, col)


def test_size_height_width() -> None:
    g = grid_of("....", "....", "....")
    assert (g.height, g.width, g.size) == (3, 4, 12)


@pytest.mark.parametrize("row, col", [(-1, 0), (0, -1), (3, 0), (0, 4), (5, 9)])
def test_cell_off_map_raises_cell_error(row: int, col: int) -> None:
    g = grid_of("....", "....", "....")
    with pytest.raises(CellError, match=rf"\({row}, {col}\) is off the 3x4 map"):
        g.cell(row, col)


@pytest.mark.parametrize("cell", [-1, 12, 100])
def test_coord_off_map_raises_cell_error(cell: int) -> None:
    g = grid_of("....", "....", "....")
    with pytest.raises(CellError, match=rf"cell {cell} is off the 3x4 map"):
        g.coord(cell)


def test_cell_error_is_a_value_error() -> None:
    assert issubclass(CellError, ValueError)


def test_check_free_on_obstacle_names_the_cell_and_what() -> None:
    g = grid_of("....", ".@..", "....")
    with pytest.raises(CellError, match=r"goal 5 \(row 1, col 1\) is on an obstacle"):
        g.check_free(5, "goal")


def test_check_free_off_map_raises_cell_error() -> None:
    g = grid_of("....", ".@..", "....")
    with pytest.raises(CellError, match="off the 3x4 map"):
        g.check_free(12)
    with pytest.raises(CellError, match="off the 3x4 map"):
        g.check_free(-1)


def test_check_free_returns_a_free_cell() -> None:
    assert grid_of("....", ".@..", "....").check_free(6) == 6


def test_is_free_and_on_map() -> None:
    g = grid_of("..", "@.")
    assert [g.is_free(c) for c in (-1, 0, 1, 2, 3, 4)] == [False, True, True, False, True, False]
    assert [g.on_map(c) for c in (-1, 0, 3, 4)] == [False, True, True, False]


def test_neighbour_order_is_up_left_right_down() -> None:
    g = grid_of("...", "...", "...")
    assert g.neighbors(4) == (1, 3, 5, 7)


def test_neighbours_do_not_wrap_across_row_ends() -> None:
    g = grid_of("...", "...", "...")
    assert g.neighbors(2) == (1, 5)  # end of row 0: not 3
    assert g.neighbors(3) == (0, 4, 6)  # start of row 1: not 2
    assert g.neighbors(0) == (1, 3)
    assert g.neighbors(8) == (5, 7)


def test_neighbours_skip_obstacles_and_obstacles_have_none() -> None:
    g = grid_of(".@.", "...", ".@.")
    assert g.neighbors(4) == (3, 5)
    assert g.neighbors(1) == ()
    assert g.neighbors(0) == (3,)


def test_single_row_and_single_column_neighbours() -> None:
    assert grid_of("...").neighbors(1) == (0, 2)
    assert grid_of(".", ".", ".").neighbors(1) == (0, 2)
    assert grid_of(".").neighbors(0) == ()


@given(grids())
def test_neighbours_are_symmetric_free_unit_steps(g: Grid) -> None:
    for c in range(g.size):
        assert g.neighbor_table[c] == g.neighbors(c)
        for u in g.neighbors(c):
            assert g.is_free(c) and g.is_free(u)
            assert g.manhattan(c, u) == 1
            assert c in g.neighbors(u)


@given(grids())
def test_neighbours_are_exactly_the_free_orthogonal_cells_in_order(g: Grid) -> None:
    for c in map(int, g.free_cells()):
        r, k = g.coord(c)
        expected = tuple(
            rr * g.width + kk
            for rr, kk in ((r - 1, k), (r, k - 1), (r, k + 1), (r + 1, k))
            if 0 <= rr < g.height and 0 <= kk < g.width and g.free[rr, kk]
        )
        assert g.neighbors(c) == expected


def test_manhattan_is_exact_and_ignores_row_wrap() -> None:
    g = grid_of("....", "....", "....")
    assert g.manhattan(0, 11) == 5
    assert g.manhattan(11, 0) == 5
    assert g.manhattan(3, 4) == 4  # (0,3) to (1,0): adjacent in flat index only
    assert g.manhattan(6, 6) == 0


def test_free_cells_are_ascending_flat_indices() -> None:
    assert grid_of(".@.", "@..").free_cells().tolist() == [0, 2, 4, 5]


def test_free_array_is_read_only() -> None:
    g = grid_of("..")
    with pytest.raises(ValueError):
        g.free[0, 0] = False


@pytest.mark.parametrize("shape", [(0, 3), (3, 0), (5,), (2, 2, 2)])
def test_bad_shape_raises_value_error(shape: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match=r"non-empty 2-D array, got shape"):
        Grid(np.ones(shape, dtype=bool))
