"""The command line end to end: dirac mapf, lifelong and demo, as a user runs them."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from dirac.cli import main

DATA = Path(__file__).parent / "data" / "mapf"
MAP = DATA / "random-32-32-10.map"
SCEN = DATA / "random-32-32-10-random-1-head20.scen"
TINY = DATA / "lorr-tiny" / "tiny.json"

MAPF_KEYS = {
    "solved", "agents", "at_goal", "makespan", "soc", "lb_soc", "lb_makespan",
    "collisions", "steps", "wall_s", "ms_per_step", "digest",
}


def run_json(capsys, *argv: str) -> dict:
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_mapf_solves_a_small_movingai_instance(capsys) -> None:
    out = run_json(capsys, "mapf", "--map", str(MAP), "--scen", str(SCEN), "--agents", "20")
    assert MAPF_KEYS <= out.keys()
    assert out["solved"] is True and out["agents"] == 20 and out["at_goal"] == 20
    assert out["collisions"] == 0
    assert out["soc"] >= out["lb_soc"] > 0 and out["makespan"] >= out["lb_makespan"]
    assert len(out["digest"]) == 64


def test_mapf_is_deterministic_and_the_seed_matters(capsys) -> None:
    argv = ("mapf", "--map", str(MAP), "--scen", str(SCEN), "--agents", "20", "--zones", "2x2")
    a, b = run_json(capsys, *argv), run_json(capsys, *argv)
    assert a["digest"] == b["digest"]
    c = run_json(capsys, *argv, "--seed", "7")
    assert c["solved"]  # another seed may plan otherwise, but must still solve


def test_mapf_table_ends_with_the_digest(capsys) -> None:
    assert main(["mapf", "--map", str(MAP), "--scen", str(SCEN), "--agents", "5"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1].startswith("digest ") and len(lines[-1].split()[1]) == 64


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--agents", "0"], "--agents must be at least 1"),
        (["--agents", "21"], "expected at least 21"),
        (["--agents", "5", "--zones", "3by3"], "zones must look like RxC"),
        (["--agents", "5", "--overlap", "0"], "overlap must be at least 1"),
    ],
)
def test_mapf_bad_input_is_a_clear_error(capsys, argv, message) -> None:
    assert main(["mapf", "--map", str(MAP), "--scen", str(SCEN), *argv]) == 2
    err = capsys.readouterr().err
    assert "error" in err and message in err


def test_mapf_missing_map_names_the_file(capsys, tmp_path) -> None:
    missing = tmp_path / "nope.map"
    assert main(["mapf", "--map", str(missing), "--scen", str(SCEN), "--agents", "3"]) == 2
    assert str(missing) in capsys.readouterr().err


def test_mapf_bad_map_file_names_file_and_line(capsys, tmp_path) -> None:
    bad = tmp_path / "bad.map"
    bad.write_text("type octile\nheight 2\nwidth 2\nmap\n..\n.x\n")
    assert main(["mapf", "--map", str(bad), "--scen", str(SCEN), "--agents", "3"]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:6" in err


def test_lifelong_on_a_lorr_problem(capsys) -> None:
    out = run_json(capsys, "lifelong", "--problem", str(TINY), "--steps", "40")
    assert out["steps"] == 40 and out["collisions"] == 0
    assert out["errands_completed"] > 0
    assert out["errands_per_step"] == pytest.approx(out["errands_completed"] / 40, abs=1e-3)


def test_lifelong_random_stream_is_seeded(capsys) -> None:
    argv = ("lifelong", "--map", str(MAP), "--agents", "30", "--steps", "60")
    a, b = run_json(capsys, *argv), run_json(capsys, *argv)
    assert a["digest"] == b["digest"] and a["errands_completed"] > 0


def test_lifelong_needs_an_instance(capsys) -> None:
    assert main(["lifelong", "--map", str(MAP), "--steps", "5"]) == 2
    assert "--agents N" in capsys.readouterr().err


def test_demo_prints_a_table_and_writes_a_picture(capsys, tmp_path) -> None:
    assert main(["demo", "--planner", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "pibt" in out and "force" in out and out.strip().splitlines()[-1].startswith("digest ")
    png = tmp_path / "demo-planner.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_console_script_runs() -> None:
    exe = Path(sys.executable).with_name("dirac")
    proc = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "mapf" in proc.stdout and "lifelong" in proc.stdout


@pytest.mark.parametrize("argv, words", [
    (["--port", "99999"], "--port must be 0..65535"),
    (["--port", "-1"], "--port must be 0..65535"),
    (["--step-ms", "0"], "--step-ms must be > 0"),
])
def test_viz_bad_input_is_a_clear_error(capsys, tmp_path, argv, words) -> None:
    assert main(["viz", "--replay", str(tmp_path / "none.log"), *argv]) == 2
    assert words in capsys.readouterr().err


def test_viz_on_a_port_taken_is_a_clear_error(capsys, tmp_path) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["viz", "--replay", str(tmp_path / "none.log"), "--port", str(port)]) == 2
    assert f"cannot serve on 127.0.0.1:{port}" in capsys.readouterr().err
