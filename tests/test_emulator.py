"""sim_backend.emulator (dirac-robot-emulator): options, a free body from a
scenario, the report it writes; the process runs in tests/processes/test_hil.py."""

import json

import pytest

from dirac.runtime.scenario import Spec, write_spec
from sim_backend.emulator import main, parser, scene


def test_one_link_required():
    with pytest.raises(SystemExit):
        parser().parse_args(["--id", "1"])
    with pytest.raises(SystemExit):
        parser().parse_args(["--id", "1", "--can", "virtual:a", "--mavlink", "udpin:127.0.0.1:1"])


def test_scene_from_a_scenario(tmp_path):
    spec = Spec(map=None, zones="2x2", overlap=1, starts=[31, 40], jobs=[], frame={"cell_size": 0.5}).resolve()
    write_spec(tmp_path / "s.json", spec)
    frame, free, start = scene(parser().parse_args(["--id", "1", "--can", "virtual:a", "--config", str(tmp_path / "s.json")]))
    assert (frame.width, frame.height, frame.cell_size) == (30, 30, 0.5)
    assert start == 40 and len(free) == 900 and free[40]


def test_runs_and_reports(tmp_path):
    assert main(["--id", "2", "--can", "virtual:emu-test", "--cell", "5", "--fault", "stall:1", "--run-dir",
                 str(tmp_path), "--time-limit", "0.2"]) == 0
    rep = json.loads((tmp_path / "emulator-2.json").read_text())
    assert rep == {"robot": 2, "executed": [], "repeats": 0, "dropped": 0, "refused": 0, "fired": [], "dead": False,
                   "stalled": False}


def test_bad_fault_and_no_start(tmp_path):
    with pytest.raises(ValueError):
        main(["--id", "2", "--can", "virtual:x", "--cell", "5", "--fault", "melt:1", "--time-limit", "0"])
    with pytest.raises(SystemExit, match="--cell"):
        main(["--id", "2", "--can", "virtual:x", "--time-limit", "0"])
