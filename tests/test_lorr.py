"""League of Robot Runners .agents / .tasks / problem JSON readers."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from dirac.world.errors import MapFormatError
from dirac.world.grid import Grid
from dirac.world.lorr import parse_agents, parse_tasks, read_agents, read_problem, read_tasks
from dirac.world.movingai import read_map

LOCAL = Path(__file__).resolve().parent / "data" / "mapf" / "lorr-tiny"
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "mapf"
LORR = SHARED / "lorr"
needs_shared = pytest.mark.skipif(not LORR.is_dir(), reason=f"shared LoRR data not found at {LORR}")

# tiny.map (8 wide, 6 high):   E......E / .@@..@@. / .SS..SS. / .@@..@@. / ........ / @......@
OBSTACLE = 9  # row 1, col 1
OFF_MAP = 48


def tiny_grid() -> Grid:
    return read_map(LOCAL / "maps" / "tiny.map")


def assert_error(excinfo: pytest.ExceptionInfo[MapFormatError], path: Path, line: int | None, fragment: str) -> None:
    err = excinfo.value
    assert err.path == str(path)
    assert err.line == line
    assert fragment in err.reason
    prefix = f"{path}: " if line is None else f"{path}:{line}: "
    assert str(err) == prefix + err.reason


def naive_records(path: Path) -> list[str]:
    """An independent reading: drop comments, drop the count line."""
    lines = [s for s in path.read_text().splitlines() if not s.startswith("#")]
    assert int(lines[0]) == len(lines) - 1
    return lines[1:]


# --- the hand-written tiny instance -------------------------------------------


def test_tiny_map_has_e_and_s_free() -> None:
    grid = tiny_grid()
    assert (grid.height, grid.width, int(grid.free.sum())) == (6, 8, 38)
    assert grid.is_free(0) and grid.is_free(17) and not grid.is_free(OBSTACLE)


def test_tiny_agents() -> None:
    assert read_agents(LOCAL / "agents" / "tiny_4.agents", tiny_grid()) == [0, 7, 33, 38]


def test_tiny_tasks() -> None:
    assert read_tasks(LOCAL / "tasks" / "tiny.tasks", tiny_grid()) == [(17, 0), (22, 7, 18), (21,)]


def test_tiny_problem_takes_first_team_size_agents() -> None:
    problem = read_problem(LOCAL / "tiny.json")
    assert problem.grid.name == "tiny"
    assert problem.starts == (0, 7, 33)  # teamSize 3 of the file's 4 agents
    assert problem.team_size == 3
    assert problem.tasks == ((17, 0), (22, 7, 18), (21,))
    assert problem.num_tasks_reveal == 1.5
    assert problem.path == LOCAL / "tiny.json"


def test_comments_anywhere_and_crlf() -> None:
    text = "# v\r\n2\r\n# between\r\n0\r\n7\r\n"
    assert parse_agents(text, tiny_grid()) == [0, 7]


def test_zero_tasks() -> None:
    assert parse_tasks("0\n", tiny_grid()) == []


# --- bad agents / tasks files -------------------------------------------------

BAD_AGENTS = [
    ("empty", "", None, "empty file"),
    ("only-comments", "# version for LoRR 2024\n", None, "no count line (only comments)"),
    ("count-not-int", "# v\nfour\n0\n", 2, "number of agents is not an integer: 'four'"),
    ("count-negative", "-1\n", 1, "number of agents is negative"),
    ("too-few", "# v\n3\n0\n7\n", 2, "expected 3 agents, found 2"),
    ("too-many", "1\n0\n7\n", 1, "expected 1 agents, found 2"),
    ("off-map", "# v\n2\n0\n48\n", 4, f"agent 1: cell {OFF_MAP} is off the map (6 rows x 8 columns)"),
    ("on-obstacle", "2\n# c\n9\n0\n", 3, "agent 0: cell 9 (row 1, col 1) is on an obstacle"),
    ("not-a-number", "1\nx\n", 2, "agent 0: 'x' is not a cell number"),
    ("negative-cell", "1\n-1\n", 2, "agent 0: '-1' is not a cell number"),
    ("blank-line", "2\n0\n\n", 3, "agent 1: '' is not a cell number"),
    ("duplicate", "3\n0\n7\n0\n", 4, "agent 2 starts on cell 0, as does the agent on line 2"),
]


@pytest.mark.parametrize(("name", "text", "line", "fragment"), BAD_AGENTS, ids=[c[0] for c in BAD_AGENTS])
def test_bad_agents(tmp_path: Path, name: str, text: str, line: int | None, fragment: str) -> None:
    path = tmp_path / f"{name}.agents"
    path.write_text(text)
    with pytest.raises(MapFormatError) as excinfo:
        read_agents(path, tiny_grid())
    assert_error(excinfo, path, line, fragment)


BAD_TASKS = [
    ("empty", "", None, "empty file"),
    ("count-mismatch", "# v\n3\n17,0\n21\n", 2, "expected 3 tasks, found 2"),
    ("empty-errand", "2\n17,0\n22,,18\n", 3, "task 1 errand 1: '' is not a cell number"),
    ("trailing-comma", "1\n17,\n", 2, "task 0 errand 1: '' is not a cell number"),
    ("spaced-errand", "1\n17, 0\n", 2, "task 0 errand 1: ' 0' is not a cell number"),
    ("errand-on-obstacle", "# v\n2\n17\n0,9\n", 4, "task 1 errand 1: cell 9 (row 1, col 1) is on an obstacle"),
    ("errand-off-map", "1\n17,0,100\n", 2, "task 0 errand 2: cell 100 is off the map"),
]


@pytest.mark.parametrize(("name", "text", "line", "fragment"), BAD_TASKS, ids=[c[0] for c in BAD_TASKS])
def test_bad_tasks(tmp_path: Path, name: str, text: str, line: int | None, fragment: str) -> None:
    path = tmp_path / f"{name}.tasks"
    path.write_text(text)
    with pytest.raises(MapFormatError) as excinfo:
        read_tasks(path, tiny_grid())
    assert_error(excinfo, path, line, fragment)


# --- bad problem files --------------------------------------------------------


@pytest.fixture
def tiny_copy(tmp_path: Path) -> Path:
    """A writable copy of the tiny instance; returns its folder."""
    shutil.copytree(LOCAL, tmp_path / "tiny")
    return tmp_path / "tiny"


def write_problem(folder: Path, **changes: object) -> Path:
    data = json.loads((LOCAL / "tiny.json").read_text())
    data.update(changes)
    data = {k: v for k, v in data.items() if v is not None}
    path = folder / "edited.json"
    path.write_text(json.dumps(data, indent=4))  # one key per line, from line 2
    return path


def key_line(path: Path, key: str) -> int:
    return next(i + 1 for i, s in enumerate(path.read_text().splitlines()) if f'"{key}"' in s)


@pytest.mark.parametrize(
    ("changes", "key", "fragment"),
    [
        ({"teamSize": 5}, "teamSize", "teamSize 5 exceeds the 4 agents in 'agents/tiny_4.agents'"),
        ({"teamSize": "3"}, "teamSize", "teamSize must be a positive integer, got '3'"),
        ({"teamSize": 0}, "teamSize", "teamSize must be a positive integer, got 0"),
        ({"teamSize": True}, "teamSize", "teamSize must be a positive integer, got True"),
        ({"numTasksReveal": -1}, "numTasksReveal", "numTasksReveal must be a positive number, got -1"),
        ({"mapFile": "maps/nope.map"}, "mapFile", "mapFile 'maps/nope.map' not found"),
        ({"agentFile": 7}, "agentFile", "agentFile must be a file name, got 7"),
    ],
)
def test_bad_problem_field(tiny_copy: Path, changes: dict[str, object], key: str, fragment: str) -> None:
    path = write_problem(tiny_copy, **changes)
    with pytest.raises(MapFormatError) as excinfo:
        read_problem(path)
    assert_error(excinfo, path, key_line(path, key), fragment)


def test_problem_missing_key(tiny_copy: Path) -> None:
    path = write_problem(tiny_copy, taskFile=None)
    with pytest.raises(MapFormatError) as excinfo:
        read_problem(path)
    assert_error(excinfo, path, None, "missing key 'taskFile'")


def test_problem_without_num_tasks_reveal_defaults_to_1(tiny_copy: Path) -> None:
    assert read_problem(write_problem(tiny_copy, numTasksReveal=None)).num_tasks_reveal == 1.0


@pytest.mark.parametrize(
    ("text", "line", "fragment"),
    [
        ("", None, "empty file"),
        ('{\n  "teamSize": 3,\n  "mapFile": \n}\n', 4, "invalid JSON: Expecting value"),
        ("[1, 2]\n", 1, "expected a JSON object, found list"),
    ],
    ids=["empty", "syntax", "not-an-object"],
)
def test_bad_problem_json(tmp_path: Path, text: str, line: int | None, fragment: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(MapFormatError) as excinfo:
        read_problem(path)
    assert_error(excinfo, path, line, fragment)


def test_problem_reports_errors_in_the_linked_file(tiny_copy: Path) -> None:
    agents = tiny_copy / "agents" / "tiny_4.agents"
    agents.write_text("# v\n4\n0\n7\n9\n38\n")
    with pytest.raises(MapFormatError) as excinfo:
        read_problem(tiny_copy / "tiny.json")
    assert_error(excinfo, agents, 5, "agent 2: cell 9 (row 1, col 1) is on an obstacle")


# --- the shared LoRR instances ------------------------------------------------

PROBLEMS = [  # (json, map, team size, tasks, max errands per task)
    ("2023-example/warehouse.domain/EI23-warehouse_small_10.json", "warehouse_small", 10, 20000, 1),
    ("2023-example/warehouse.domain/EI23-warehouse_small_800.json", "warehouse_small", 800, 20000, 1),
    ("2023-main-round/warehouse.domain/MR23-I-10.json", "warehouse_large", 10000, 500000, 1),
    ("2024-main-round/warehouse.domain/WAREHOUSE.json", "warehouse_large", 10000, 100000, 2),
    ("2024-main-round/random.domain/RANDOM-01.json", "random-32-32-20", 100, 100000, 5),
    ("start-kit-2026/warehouse.domain/fulfill-example_2500.json", "warehouse_long_corridor_large", 2500, 22500, 3),
]


@needs_shared
@pytest.mark.parametrize(("rel", "map_name", "team", "n_tasks", "max_errands"), PROBLEMS)
def test_shared_problems(rel: str, map_name: str, team: int, n_tasks: int, max_errands: int) -> None:
    problem = read_problem(LORR / rel)
    assert problem.grid.name == map_name
    assert problem.team_size == len(problem.starts) == team
    assert len(problem.tasks) == n_tasks
    assert max(len(t) for t in problem.tasks) == max_errands


@needs_shared
def test_every_shared_team_size_equals_its_agent_count() -> None:
    # So taking the first teamSize agents never drops one in the real data.
    jsons = sorted(LORR.glob("*/*.domain/*.json"))
    assert len(jsons) == 14
    for path in jsons:
        data = json.loads(path.read_text())
        assert data["teamSize"] == len(naive_records(path.parent / data["agentFile"])), path


@needs_shared
def test_warehouse_large_10000_agents() -> None:
    domain = LORR / "2024-main-round" / "warehouse.domain"
    grid = read_map(domain / "maps" / "warehouse_large.map")
    agents = read_agents(domain / "agents" / "warehouse_large_10000.agents", grid)
    assert len(agents) == 10000
    assert agents == [int(s) for s in naive_records(domain / "agents" / "warehouse_large_10000.agents")]
    assert agents[:3] == [54427, 51027, 38348]


@needs_shared
def test_multi_errand_tasks() -> None:
    grid = read_map(LORR / "2024-main-round" / "random.domain" / "maps" / "random-32-32-20.map")
    path = LORR / "2024-main-round" / "random.domain" / "tasks" / "random_32_32_20.tasks"
    tasks = read_tasks(path, grid)
    assert len(tasks) == 100000
    assert tasks[0] == (566, 822, 422, 356)
    assert {len(t) for t in tasks} == {2, 3, 4, 5}
    assert tasks == [tuple(int(c) for c in s.split(",")) for s in naive_records(path)]


@needs_shared
def test_warehouse_errands_are_on_emitters_and_service_points() -> None:
    # Why 'E' must be passable: every errand of the 2024 warehouse sits on E or S.
    domain = LORR / "2024-main-round" / "warehouse.domain"
    grid = read_map(domain / "maps" / "warehouse_large.map")
    tasks = read_tasks(domain / "tasks" / "warehouse_large.tasks", grid)
    assert tasks[0] == (69250, 51948) and all(len(t) == 2 for t in tasks)
    chars = np.array([list(r) for r in (domain / "maps" / "warehouse_large.map").read_text().splitlines()[4:]])
    kinds = {str(chars.flat[c]) for t in tasks for c in t}
    assert kinds == {"E", "S"}
