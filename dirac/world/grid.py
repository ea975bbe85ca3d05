"""The grid world: a numpy occupancy grid with 4-connected unit moves.

Cells are numbered ``row * width + col`` (the League of Robot Runners
convention), so a configuration of N robots is a plain list of N ints and
every hot loop indexes flat Python lists.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

Cell = int  # row * width + col
Coord = tuple[int, int]  # (row, col)
Config = list[Cell]  # robot i stands on config[i]


class CellError(ValueError):
    """A cell that is off the map or on an obstacle."""


@dataclass(frozen=True, eq=False)
class Grid:
    """Static map: ``free[row, col]`` is True where a robot may stand."""

    free: np.ndarray
    name: str = ""
    _neighbors: list[tuple[Cell, ...]] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        free = np.array(self.free, dtype=bool, copy=True, order="C")  # ours: read-only
        if free.ndim != 2 or free.shape[0] < 1 or free.shape[1] < 1:
            raise ValueError(f"grid must be a non-empty 2-D array, got shape {free.shape}")
        free.setflags(write=False)
        object.__setattr__(self, "free", free)
        object.__setattr__(self, "_neighbors", _neighbor_table(free))

    @property
    def height(self) -> int:
        return int(self.free.shape[0])

    @property
    def width(self) -> int:
        return int(self.free.shape[1])

    @property
    def size(self) -> int:
        return self.height * self.width

    def cell(self, row: int, col: int) -> Cell:
        if not (0 <= row < self.height and 0 <= col < self.width):
            raise CellError(f"({row}, {col}) is off the {self.height}x{self.width} map")
        return row * self.width + col

    def coord(self, cell: Cell) -> Coord:
        if not 0 <= cell < self.size:
            raise CellError(f"cell {cell} is off the {self.height}x{self.width} map")
        return divmod(cell, self.width)

    def on_map(self, cell: Cell) -> bool:
        return 0 <= cell < self.size

    def is_free(self, cell: Cell) -> bool:
        return 0 <= cell < self.size and bool(self.free.flat[cell])

    def check_free(self, cell: Cell, what: str = "cell") -> Cell:
        """Return ``cell`` or raise a CellError that says what is wrong with it."""
        row, col = self.coord(cell)
        if not self.free[row, col]:
            raise CellError(f"{what} {cell} (row {row}, col {col}) is on an obstacle")
        return cell

    def neighbors(self, cell: Cell) -> tuple[Cell, ...]:
        """Free 4-neighbours of a cell, in the fixed order up, left, right, down."""
        return self._neighbors[cell]

    @property
    def neighbor_table(self) -> list[tuple[Cell, ...]]:
        """``neighbor_table[c]`` is ``neighbors(c)``: the hot loops index it directly."""
        return self._neighbors

    def free_cells(self) -> np.ndarray:
        """Flat indices of all free cells, ascending."""
        return np.flatnonzero(self.free.ravel())

    def manhattan(self, a: Cell, b: Cell) -> int:
        ar, ac = divmod(a, self.width)
        br, bc = divmod(b, self.width)
        return abs(ar - br) + abs(ac - bc)


def _neighbor_table(free: np.ndarray) -> list[tuple[Cell, ...]]:
    height, width = free.shape
    table: list[tuple[Cell, ...]] = [()] * (height * width)
    for r, c in zip(*np.nonzero(free)):
        r, c = int(r), int(c)
        out = []
        for rr, cc in ((r - 1, c), (r, c - 1), (r, c + 1), (r + 1, c)):
            if 0 <= rr < height and 0 <= cc < width and free[rr, cc]:
                out.append(rr * width + cc)
        table[r * width + c] = tuple(out)
    return table
