"""Zones: a rows x cols partition of the map, and the overlap bands.

A zone's *core* is its rectangle of the partition; every cell has exactly
one owner, the zone whose core holds it. A zone's *band* is its core widened
by ``overlap`` cells on every side. A robot's *home* is the owner of its
cell; its *memberships* are every zone whose band holds its cell (so the
home, plus every zone whose core lies within ``overlap`` cells). With
overlap >= 1, every robot that could enter a cell in one step is a member of
that cell's owner: the safety rule of DESIGN §3 rests on it.

Zone ids are row-major from 0 (zone 4 is the centre of a 3x3 layout).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cached_property

from .grid import Cell

ZoneId = int


@dataclass(frozen=True)
class Zone:
    """A core rectangle, rows ``row0..row1`` and columns ``col0..col1`` inclusive."""

    id: ZoneId
    row0: int
    row1: int
    col0: int
    col1: int

    @property
    def centroid(self) -> tuple[float, float]:
        """The paper's G = ((x0+x1)/2, (y0+y1)/2), as (x, y) = (column, row)."""
        return ((self.col0 + self.col1) / 2, (self.row0 + self.row1) / 2)

    def centroid_dist4(self, row: int, col: int) -> int:
        """4 x squared Euclidean distance to the centroid: exact in integers."""
        dx = 2 * col - (self.col0 + self.col1)
        dy = 2 * row - (self.row0 + self.row1)
        return dx * dx + dy * dy

    def contains(self, row: int, col: int) -> bool:
        return self.row0 <= row <= self.row1 and self.col0 <= col <= self.col1


def parse_zones(text: str) -> tuple[int, int]:
    """'3x3' -> (3, 3), with a clear error for anything else."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise ValueError(f"zones must look like RxC (e.g. 3x3), got {text!r}")
    rows, cols = int(m.group(1)), int(m.group(2))
    if rows < 1 or cols < 1:
        raise ValueError(f"zones need at least 1 row and 1 column, got {text!r}")
    return rows, cols


class ZoneLayout:
    """The zones of one map: ownership, bands, memberships and neighbours."""

    def __init__(self, height: int, width: int, rows: int = 3, cols: int = 3, overlap: int = 1):
        if rows < 1 or cols < 1:
            raise ValueError(f"zones need at least 1 row and 1 column, got {rows}x{cols}")
        if rows > height or cols > width:
            raise ValueError(f"{rows}x{cols} zones do not fit a {height}x{width} map")
        if overlap < 1:
            raise ValueError(f"overlap must be at least 1 cell, got {overlap}")
        self.height, self.width = height, width
        self.rows, self.cols, self.overlap = rows, cols, overlap
        row_cuts = [i * height // rows for i in range(rows + 1)]
        col_cuts = [j * width // cols for j in range(cols + 1)]
        self.zones: tuple[Zone, ...] = tuple(
            Zone(i * cols + j, row_cuts[i], row_cuts[i + 1] - 1, col_cuts[j], col_cuts[j + 1] - 1)
            for i in range(rows)
            for j in range(cols)
        )
        self._row_zone = _strip_index(row_cuts, height)
        self._col_zone = _strip_index(col_cuts, width)

    def __len__(self) -> int:
        return len(self.zones)

    def __repr__(self) -> str:
        return f"ZoneLayout({self.height}x{self.width}, {self.rows}x{self.cols}, overlap={self.overlap})"

    def owner(self, cell: Cell) -> ZoneId:
        """The zone whose core holds ``cell``."""
        row, col = divmod(cell, self.width)
        return self._row_zone[row] * self.cols + self._col_zone[col]

    home = owner

    @cached_property
    def owner_table(self) -> list[ZoneId]:
        """``owner_table[cell]``: the hot loops index it directly."""
        return [self.owner(c) for c in range(self.height * self.width)]

    def memberships(self, cell: Cell) -> tuple[ZoneId, ...]:
        """Zones whose band holds ``cell``, ascending (always includes the home)."""
        return self.membership_table[cell]

    @cached_property
    def membership_table(self) -> list[tuple[ZoneId, ...]]:
        rows = [self._strips(r, self.height, self._row_zone, self.rows) for r in range(self.height)]
        cols = [self._strips(c, self.width, self._col_zone, self.cols) for c in range(self.width)]
        memo: dict[tuple[tuple[int, ...], tuple[int, ...]], tuple[ZoneId, ...]] = {}
        table = []
        for r in range(self.height):
            for c in range(self.width):
                key = (rows[r], cols[c])
                if key not in memo:
                    memo[key] = tuple(i * self.cols + j for i in key[0] for j in key[1])
                table.append(memo[key])
        return table

    def _strips(self, x: int, extent: int, strip_of: list[int], count: int) -> tuple[int, ...]:
        lo = strip_of[max(0, x - self.overlap)]
        hi = strip_of[min(extent - 1, x + self.overlap)]
        return tuple(range(lo, min(hi, count - 1) + 1))

    def band(self, zone: ZoneId) -> tuple[int, int, int, int]:
        """(row0, row1, col0, col1) of the zone's band, clipped to the map."""
        z = self.zones[zone]
        ov = self.overlap
        return (
            max(0, z.row0 - ov),
            min(self.height - 1, z.row1 + ov),
            max(0, z.col0 - ov),
            min(self.width - 1, z.col1 + ov),
        )

    def in_band(self, zone: ZoneId, cell: Cell) -> bool:
        """Does the zone's band hold ``cell``? (False off the map: a state may carry any cell.)"""
        return 0 <= cell < self.height * self.width and zone in self.membership_table[cell]

    def neighbours(self, zone: ZoneId) -> tuple[ZoneId, ...]:
        """Zones that can share a member with ``zone`` (their bands meet), ascending."""
        return self.neighbour_table[zone]

    @cached_property
    def neighbour_table(self) -> list[tuple[ZoneId, ...]]:
        shared: list[set[ZoneId]] = [set() for _ in self.zones]
        for zs in set(self.membership_table):
            for a in zs:
                shared[a].update(zs)
        return [tuple(sorted(s - {z})) for z, s in enumerate(shared)]


def _strip_index(cuts: list[int], extent: int) -> list[int]:
    """For each row (or column), the index of the strip of the partition holding it."""
    out = [0] * extent
    for k in range(len(cuts) - 1):
        for x in range(cuts[k], cuts[k + 1]):
            out[x] = k
    return out
