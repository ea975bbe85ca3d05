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


@pytest.mark.parametrize("argv, words", [
    (["--can", "virtual:x", "--cell", "5", "--fault", "melt:1"], "bad fault 'melt:1'"),
    (["--can", "virtual:x"], "a free body needs --cell or a scenario start"),
    (["--can", "virtual:x", "--cell", "900"], "start cell 900 is off the map (30x30 cells)"),
    (["--can", "virtual:x", "--cell", "5", "--config", "/nonexistent.json"], "/nonexistent.json: No such file"),
    # refused at once, not after a minute waiting for a world that cannot answer
    (["--mavlink", "bogus", "--world", "tcpq://127.0.0.1:1"], "MAVLink URL 'bogus': only udpin/udpout/tcp"),
    (["--mavlink", "udpin:127.0.0.1:14999", "--world", "memq://"], "memq:// is this process's own bus"),
])
def test_bad_input_exits_2_before_any_wait(capsys, argv, words):
    with pytest.raises(SystemExit) as exit_:
        main(["--id", "2", *argv, "--time-limit", "0"])
    assert exit_.value.code == 2
    assert words in capsys.readouterr().err
