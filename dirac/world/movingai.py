"""MovingAI ``.map`` / ``.scen`` readers and a ``.map`` writer.

One map parser serves MovingAI and League of Robot Runners maps (same
header). Moves are 4-connected whatever the legacy ``type octile`` header says.

Error messages name the 1-based file line; rows and columns inside a message
are 0-based map coordinates (row = y, column = x, as in ``.scen`` files).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dirac.world._textio import parse_int, parse_length, parse_positive, read_text, split_lines
from dirac.world.errors import MapFormatError
from dirac.world.grid import Cell, Grid

PASSABLE = frozenset(".GSE")  # E: LoRR emitter; S: MovingAI swamp / LoRR service point
BLOCKED = frozenset("@OTW")
_KNOWN = PASSABLE | BLOCKED
_HEADER_LINES = 4
_SCEN_FIELDS = 9
_SCEN_VERSIONS = ("1", "1.0")  # '1.0' appears in older MovingAI scenario files

_FREE_LUT = np.zeros(256, dtype=bool)
_FREE_LUT[[ord(c) for c in PASSABLE]] = True


def read_map(path: str | os.PathLike[str]) -> Grid:
    """Read a ``.map`` file; the grid is named after the file's stem."""
    return parse_map(read_text(path), os.fspath(path), name=Path(path).stem)


def parse_map(text: str, path: str = "<string>", name: str | None = None) -> Grid:
    """Parse ``.map`` text; ``name`` defaults to the stem of ``path``."""
    lines = split_lines(text)
    if not lines:
        raise MapFormatError(path, None, "empty file")
    _check_type(_header(lines, 0, "type", "octile", path), path)
    height = parse_positive(_header(lines, 1, "height", "H", path), "height", path, 2)
    width = parse_positive(_header(lines, 2, "width", "W", path), "width", path, 3)
    _check_map_line(lines, path)
    rows = lines[_HEADER_LINES:]
    _check_row_count(len(rows), height, path)
    free = np.empty((height, width), dtype=bool)
    for y, row in enumerate(rows):
        free[y] = _parse_row(row, y, width, path)
    if name is None:
        name = "" if path == "<string>" else Path(path).stem
    return Grid(free, name=name)


def _header(lines: list[str], index: int, key: str, placeholder: str, path: str) -> str:
    """The value of header line ``index``, which must read ``key value``."""
    line = index + 1
    if index >= len(lines):
        raise MapFormatError(path, line, f"expected header '{key} {placeholder}', found end of file")
    tokens = lines[index].split()
    if len(tokens) != 2 or tokens[0] != key:
        raise MapFormatError(path, line, f"expected header '{key} {placeholder}', found {lines[index]!r}")
    return tokens[1]


def _check_type(value: str, path: str) -> None:
    if value != "octile":
        raise MapFormatError(path, 1, f"unsupported map type {value!r}, expected 'octile'")


def _check_map_line(lines: list[str], path: str) -> None:
    if len(lines) < _HEADER_LINES:
        raise MapFormatError(path, _HEADER_LINES, "expected header 'map', found end of file")
    if lines[_HEADER_LINES - 1].strip() != "map":
        raise MapFormatError(path, _HEADER_LINES, f"expected header 'map', found {lines[3]!r}")


def _check_row_count(found: int, height: int, path: str) -> None:
    if found < height:
        line = _HEADER_LINES + found + 1
        raise MapFormatError(path, line, f"expected {height} rows (height {height}), found {found}")
    if found > height:
        line = _HEADER_LINES + height + 1
        raise MapFormatError(path, line, f"unexpected line after the last of {height} rows (height {height})")


def _parse_row(row: str, y: int, width: int, path: str) -> np.ndarray:
    line = _HEADER_LINES + y + 1
    if len(row) != width:
        raise MapFormatError(path, line, f"row {y} has {len(row)} characters, expected {width}")
    if not _KNOWN.issuperset(row):
        x, char = next((x, c) for x, c in enumerate(row) if c not in _KNOWN)
        raise MapFormatError(path, line, f"unknown map character {char!r} at column {x}")
    return _FREE_LUT[np.frombuffer(row.encode("ascii"), dtype=np.uint8)]


def format_map(grid: Grid) -> str:
    """The grid as ``.map`` text: free cells ``.``, obstacles ``@``."""
    chars = np.where(grid.free, ord("."), ord("@")).astype(np.uint8)
    rows = [r.tobytes().decode("ascii") for r in chars]
    header = ["type octile", f"height {grid.height}", f"width {grid.width}", "map"]
    return "\n".join(header + rows) + "\n"


def write_map(grid: Grid, path: str | os.PathLike[str]) -> None:
    # newline="\n": the same bytes on every platform.
    with open(path, "w", encoding="ascii", newline="\n") as f:
        f.write(format_map(grid))


@dataclass(frozen=True)
class ScenEntry:
    """One ``.scen`` line: a start/goal pair for one agent.

    ``start`` and ``goal`` are flat cells ``y * width + x`` using the scen's
    own width. ``optimal_length`` is the file's last column: the single-agent
    *octile* distance (8-connected, sqrt(2) diagonals). It is NOT the
    4-connected shortest path, so it is no lower bound for our moves;
    recompute BFS distances on the grid. Some files hold 0 there.
    """

    bucket: int
    map_name: str
    width: int
    height: int
    start: Cell
    goal: Cell
    optimal_length: float


def read_scen(path: str | os.PathLike[str], grid: Grid | None = None, n: int | None = None) -> list[ScenEntry]:
    """Read a ``.scen`` file; see :func:`parse_scen`."""
    return parse_scen(read_text(path), os.fspath(path), grid=grid, n=n)


def parse_scen(text: str, path: str = "<string>", grid: Grid | None = None, n: int | None = None) -> list[ScenEntry]:
    """Parse ``.scen`` text.

    With ``grid``, every entry must match its size and have free start and
    goal cells. ``n`` takes the first ``n`` entries (the standard N-agent
    instance); lines past them are not read. Fewer than ``n`` is an error.
    The map-name column is kept as written (some files hold absolute paths).
    """
    if n is not None and n < 0:
        raise ValueError(f"n must be non-negative, got {n}")
    lines = split_lines(text)
    if not lines:
        raise MapFormatError(path, None, "empty file")
    _check_version(lines[0], path)
    body = lines[1:]
    if n is not None:
        if len(body) < n:
            raise MapFormatError(path, None, f"expected at least {n} entries, found {len(body)}")
        body = body[:n]
    entries = [_parse_scen_line(row, i + 2, path) for i, row in enumerate(body)]
    _check_sizes(entries, path)
    if grid is not None:
        for i, entry in enumerate(entries):
            _check_on_grid(entry, grid, i + 2, path)
    return entries


def _check_version(first: str, path: str) -> None:
    tokens = first.split()
    if len(tokens) != 2 or tokens[0] != "version" or tokens[1] not in _SCEN_VERSIONS:
        raise MapFormatError(path, 1, f"expected 'version 1', found {first!r}")


def _parse_scen_line(row: str, line: int, path: str) -> ScenEntry:
    fields = row.split("\t")
    if len(fields) != _SCEN_FIELDS:
        reason = f"expected {_SCEN_FIELDS} tab-separated fields, found {len(fields)}"
        raise MapFormatError(path, line, reason)
    bucket = parse_int(fields[0], "bucket", path, line)
    if not fields[1]:
        raise MapFormatError(path, line, "map name is empty")
    width = parse_positive(fields[2], "map width", path, line)
    height = parse_positive(fields[3], "map height", path, line)
    names = ("start x", "start y", "goal x", "goal y")
    sx, sy, gx, gy = (parse_int(f, what, path, line) for f, what in zip(fields[4:8], names))
    length = parse_length(fields[8], "optimal length", path, line)
    for what, x, y in (("start", sx, sy), ("goal", gx, gy)):
        if not (0 <= x < width and 0 <= y < height):
            reason = f"{what} (x={x}, y={y}) is off the map (width {width}, height {height})"
            raise MapFormatError(path, line, reason)
    return ScenEntry(bucket, fields[1], width, height, sy * width + sx, gy * width + gx, length)


def _check_sizes(entries: list[ScenEntry], path: str) -> None:
    # Cells are numbered with each line's width: mixed sizes would mix numberings.
    if not entries:
        return
    first = entries[0]
    for i, entry in enumerate(entries[1:], start=3):
        if (entry.width, entry.height) != (first.width, first.height):
            reason = (
                f"map size width {entry.width}, height {entry.height} differs from "
                f"line 2's width {first.width}, height {first.height}"
            )
            raise MapFormatError(path, i, reason)


def _check_on_grid(entry: ScenEntry, grid: Grid, line: int, path: str) -> None:
    if (entry.width, entry.height) != (grid.width, grid.height):
        reason = (
            f"map size width {entry.width}, height {entry.height} does not match "
            f"the grid's width {grid.width}, height {grid.height}"
        )
        raise MapFormatError(path, line, reason)
    for what, cell in (("start", entry.start), ("goal", entry.goal)):
        if not grid.is_free(cell):
            y, x = divmod(cell, entry.width)
            raise MapFormatError(path, line, f"{what} (x={x}, y={y}) is on an obstacle")
