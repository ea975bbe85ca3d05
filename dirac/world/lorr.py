"""League of Robot Runners (LoRR) ``.agents`` / ``.tasks`` / problem-JSON readers.

Cells are linearized ``row * width + col``. In both files the first
non-comment line is a count, then one record per line; lines starting with
``#`` (version banners, 2024+) are skipped anywhere. Agent and task indices in
messages are 0-based, as LoRR numbers them; lines are 1-based.

LoRR robots use a rotate/forward action model; we only take the cells.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dirac.world._textio import parse_int, read_text, split_lines
from dirac.world.errors import MapFormatError
from dirac.world.grid import Cell, Grid
from dirac.world.movingai import read_map

Task = tuple[Cell, ...]  # errand cells, visited in order


def read_agents(path: str | os.PathLike[str], grid: Grid) -> list[Cell]:
    """Start cells, one per agent; they must be free and distinct."""
    return parse_agents(read_text(path), grid, os.fspath(path))


def parse_agents(text: str, grid: Grid, path: str = "<string>") -> list[Cell]:
    checker = _CellChecker(grid, path)
    starts: list[Cell] = []
    first_line: dict[Cell, int] = {}
    for i, (line, record) in enumerate(_records(text, "agents", path)):
        cell = checker.check(record, line, f"agent {i}")
        if cell in first_line:
            reason = f"agent {i} starts on cell {cell}, as does the agent on line {first_line[cell]}"
            raise MapFormatError(path, line, reason)
        first_line[cell] = line
        starts.append(cell)
    return starts


def read_tasks(path: str | os.PathLike[str], grid: Grid) -> list[Task]:
    """Tasks as tuples of errand cells (one errand in 2023 files, several since 2024)."""
    return parse_tasks(read_text(path), grid, os.fspath(path))


def parse_tasks(text: str, grid: Grid, path: str = "<string>") -> list[Task]:
    checker = _CellChecker(grid, path)
    tasks: list[Task] = []
    for i, (line, record) in enumerate(_records(text, "tasks", path)):
        errands = record.split(",")
        tasks.append(tuple(checker.check(e, line, f"task {i} errand {j}") for j, e in enumerate(errands)))
    return tasks


def _records(text: str, what: str, path: str) -> list[tuple[int, str]]:
    """(line number, text) of each record after the count line, checked against it."""
    numbered = [(i + 1, s) for i, s in enumerate(split_lines(text)) if not s.startswith("#")]
    if not numbered:
        raise MapFormatError(path, None, "empty file" if not text else "no count line (only comments)")
    count_line, head = numbered[0]
    count = parse_int(head, f"number of {what}", path, count_line)
    if count < 0:
        raise MapFormatError(path, count_line, f"number of {what} is negative: {count}")
    body = numbered[1:]
    if len(body) != count:
        raise MapFormatError(path, count_line, f"expected {count} {what}, found {len(body)}")
    return body


class _CellChecker:
    """Parses a cell token and checks it is on the map and free."""

    def __init__(self, grid: Grid, path: str) -> None:
        self._grid = grid
        self._free = grid.free.ravel().tolist()  # a list: fast per-cell lookups
        self._path = path

    def check(self, token: str, line: int, what: str) -> Cell:
        grid = self._grid
        if not (token.isascii() and token.isdigit()):
            raise MapFormatError(self._path, line, f"{what}: {token!r} is not a cell number")
        cell = int(token)
        if cell >= grid.size:
            reason = f"{what}: cell {cell} is off the map ({grid.height} rows x {grid.width} columns)"
            raise MapFormatError(self._path, line, reason)
        if not self._free[cell]:
            row, col = divmod(cell, grid.width)
            reason = f"{what}: cell {cell} (row {row}, col {col}) is on an obstacle"
            raise MapFormatError(self._path, line, reason)
        return cell


@dataclass(frozen=True)
class LorrProblem:
    """A LoRR problem JSON with its map, starts and task list loaded.

    ``starts`` holds the first ``team_size`` agents of the agent file, as the
    LoRR start kit does (``read_int_vec(agentFile, teamSize)``); a file with
    fewer agents is an error. ``num_tasks_reveal`` is a float: 2024+ files
    use 1.5 (2023 files hold an int; absent means 1). ``path`` is the JSON.
    """

    grid: Grid
    starts: tuple[Cell, ...]
    tasks: tuple[Task, ...]
    team_size: int
    num_tasks_reveal: float
    path: Path


def read_problem(json_path: str | os.PathLike[str]) -> LorrProblem:
    """Load a problem JSON; mapFile/agentFile/taskFile are relative to its folder."""
    path = Path(json_path)
    text = read_text(path)
    data = _load_json(text, os.fspath(path))
    field = _Fields(data, text, os.fspath(path))
    team_size = field.integer("teamSize")
    reveal = field.number("numTasksReveal", default=1.0)
    grid = read_map(field.file("mapFile", path.parent))
    agents = read_agents(field.file("agentFile", path.parent), grid)
    if team_size > len(agents):
        reason = f"teamSize {team_size} exceeds the {len(agents)} agents in {data['agentFile']!r}"
        raise MapFormatError(path, field.line("teamSize"), reason)
    tasks = read_tasks(field.file("taskFile", path.parent), grid)
    return LorrProblem(grid, tuple(agents[:team_size]), tuple(tasks), team_size, reveal, path)


def _load_json(text: str, path: str) -> dict[str, Any]:
    if not text.strip():
        raise MapFormatError(path, None, "empty file")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise MapFormatError(path, e.lineno, f"invalid JSON: {e.msg}") from None
    if not isinstance(data, dict):
        raise MapFormatError(path, 1, f"expected a JSON object, found {type(data).__name__}")
    return data


class _Fields:
    """Typed access to the problem JSON's keys; errors point at the key's line."""

    def __init__(self, data: dict[str, Any], text: str, path: str) -> None:
        self._data, self._lines, self._path = data, text.split("\n"), path

    def line(self, key: str) -> int | None:
        # json gives no positions for values: take the first line naming the key.
        needle = json.dumps(key)
        return next((i + 1 for i, s in enumerate(self._lines) if needle in s), None)

    def _get(self, key: str) -> Any:
        if key not in self._data:
            raise MapFormatError(self._path, None, f"missing key {key!r}")
        return self._data[key]

    def _fail(self, key: str, reason: str) -> MapFormatError:
        return MapFormatError(self._path, self.line(key), f"{key} {reason}")

    def integer(self, key: str) -> int:
        value = self._get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise self._fail(key, f"must be a positive integer, got {value!r}")
        return value

    def number(self, key: str, default: float) -> float:
        value = self._data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise self._fail(key, f"must be a positive number, got {value!r}")
        return float(value)

    def file(self, key: str, base: Path) -> Path:
        value = self._get(key)
        if not isinstance(value, str) or not value:
            raise self._fail(key, f"must be a file name, got {value!r}")
        resolved = base / value
        if not resolved.is_file():
            raise self._fail(key, f"{value!r} not found (looked for {resolved})")
        return resolved
