"""The run's scenario file (dirac.runtime.scenario): what write_spec writes,
load_spec reads back the same, from JSON or TOML; a file that is missing, not
JSON, incomplete, with an unknown key, or with robots off the map, on an
obstacle or on one cell is refused by name, and the robot processes
(dirac-agent, dirac-world, dirac-jobs) exit 2 with that message, not a
traceback; so does an agent whose HAL cannot be opened."""

from __future__ import annotations

import json
import sys

import pytest

from dirac.controller import JobSpec
from dirac.runtime import agent, jobs, world
from dirac.runtime.scenario import Spec, SpecError, load_spec, write_spec
from dirac.world.maps import load_paper_map

GRID = load_paper_map()
FREE = [int(c) for c in GRID.free_cells()[:3]]
WALL = next(c for c in range(GRID.size) if not GRID.is_free(c))


def spec_dict(**kw) -> dict:
    return {"map": None, "zones": "3x3", "overlap": 1, "starts": FREE, **kw}


def write(tmp_path, d, name="s.json") -> str:
    p = tmp_path / name
    p.write_text(d if isinstance(d, str) else json.dumps(d))
    return str(p)


def test_write_then_load_gives_the_same_scenario(tmp_path) -> None:
    s = Spec(None, "3x3", 1, FREE, [JobSpec(FREE[0], 2, 100.0)], seed=4, step_ms=50.0, protocol={"round_ms": 80.0})
    write_spec(tmp_path / "s.json", s)
    back = load_spec(tmp_path / "s.json")
    assert (back.starts, back.jobs, back.seed, back.step_ms, back.protocol) == (s.starts, s.jobs, 4, 50.0, s.protocol)
    assert back.roster == 3 and len(back.layout) == 9 and back.grid.size == GRID.size


@pytest.mark.skipif(sys.version_info < (3, 11), reason="TOML scenarios need tomllib (Python >= 3.11)")
def test_a_toml_scenario_reads_as_its_json(tmp_path) -> None:
    # (TOML has no null: map = "" is the paper's map, as null is in JSON)
    toml = write(tmp_path, f'zones = "3x2"\noverlap = 2\nstarts = {FREE}\nseed = 9\nmap = ""\n', "s.toml")
    a = load_spec(toml)
    b = load_spec(write(tmp_path, spec_dict(zones="3x2", overlap=2, seed=9, map="")))
    assert (a.starts, a.seed, a.layout.rows, a.layout.cols, a.overlap) == (b.starts, 9, 3, 2, 2)


@pytest.mark.parametrize("content, words", [
    (None, "No such file"),
    ("{", "not valid JSON"),
    ("[1, 2]", "expected an object of scenario keys, got list"),
    ({}, "missing key(s) map, zones, overlap, starts"),
    (spec_dict(speed=3), "unknown key(s) speed"),
    (spec_dict(starts=[FREE[0], FREE[0]]), f"cell(s) [{FREE[0]}] hold two robots"),
    (spec_dict(starts=[FREE[0], 10**6]), "robot 1's start 1000000 is off the 30x30 map"),
    (spec_dict(starts=[WALL]), f"robot 0's start {WALL}"),
    (spec_dict(starts=["a"]), "starts[0]: 'a' is not a cell number"),
    (spec_dict(zones="3"), "zones must look like RxC"),
    (spec_dict(map="/nonexistent.map"), "/nonexistent.map"),
    (spec_dict(jobs=[{"cell": 1, "bogus": 2}]), "bogus"),
])
def test_a_bad_scenario_is_refused_by_name(tmp_path, content, words) -> None:
    path = str(tmp_path / "none.json") if content is None else write(tmp_path, content)
    with pytest.raises(SpecError) as err:
        load_spec(path)
    assert words in str(err.value) and path in str(err.value)


@pytest.mark.parametrize("main, option", [(agent.main, "--config"), (world.main, "--scenario"), (jobs.main, "--scenario")])
def test_a_robot_process_with_a_bad_scenario_exits_2(tmp_path, capsys, main, option) -> None:
    path = write(tmp_path, spec_dict(starts=[FREE[0], FREE[0]]))
    argv = {"--config": ["--id", "0"], "--scenario": []}[option] + [option, path, "--lcm-url", "memq://",
                                                                      "--run-dir", str(tmp_path)]
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert f"error: {option} {path}: starts: cell(s) [{FREE[0]}] hold two robots" in capsys.readouterr().err


@pytest.mark.parametrize("hal, words", [
    ("bogus:1", "unknown HAL 'bogus:1'"),
    ("mavlink:udpout:10.0.0.1:14550", "only udpin/udpout/tcp on 127.0.0.1"),
    ("mavlink:udpout:127.0.0.1:99999", "port 99999 is not in 1..65535"),
])
def test_an_agent_with_a_bad_hal_exits_2(tmp_path, capsys, hal, words) -> None:
    """(After its scenario: the HAL is opened with the scenario's frame.)"""
    argv = ["--id", "0", "--config", write(tmp_path, spec_dict()), "--lcm-url", "memq://",
            "--run-dir", str(tmp_path), "--state-dir", str(tmp_path / "state"), "--hal", hal]
    with pytest.raises(SystemExit) as exit_:
        agent.main(argv)
    assert exit_.value.code == 2
    assert f"error: --hal {hal}: " in (err := capsys.readouterr().err) and words in err
    assert not (tmp_path / "state").exists()  # no restart counted: the next start is the first
