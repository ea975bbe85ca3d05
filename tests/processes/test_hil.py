"""Hardware in the loop, as processes: dirac-agent processes drive CAN
emulator processes over python-can udp_multicast (inside the launch's
private namespace) and MAVLink emulator processes over signed UDP on
127.0.0.1, beside sim robots; a HAL drives a lone emulator process over
each link. Each injected fault gives the expected behaviour."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from dirac.cli import build_parser
from dirac.cli.launch import launch
from dirac.runtime.hal_links import free_udp_port
from dirac.runtime.netns import Namespace
from hal import HalError
from hal.frame import CellFrame
from hal.mavlink import MavlinkHal

from .conftest import BASE, assert_clean, namespaces, need_netns, sim_digest

pytestmark = [pytest.mark.processes, pytest.mark.hil]
MIX = ["--hal-mix", "sim:4,can:2,mavlink:2"]  # robots 4, 5: CAN; 6, 7: MAVLink
FAULTS = ["4:stall:3", "6:die:3", "5:drop-tx:2", "5:dup-rx:4", "5:refuse:2", "7:drop-rx:2", "7:dup-tx:3"]


def run(tmp_path, *extra: str, limit: str = "45") -> dict:
    need_netns()
    argv = ["launch", *BASE[:-2], "--time-limit", limit, "--isolate", "--run-dir", str(tmp_path / "run"), *MIX, *extra]
    out = launch(build_parser().parse_args(argv))
    assert f"dirac-{os.getpid()}" not in namespaces()  # its namespace is gone (others' may come and go)
    return out


def world_cells(out) -> dict[int, int]:
    return dict(out["run"].world_report["world"].positions)


def agent_cells(out) -> dict[int, int]:
    return {r: a["status"]["cell"] for r, a in out["run"].agents.items()}


def assert_cells_believed_are_true(out) -> None:
    """Each agent's cell is its robot's true cell (the world's), or -- stopped in
    the middle of a step -- the cell its last step left: never a cell it is not in."""
    world = out["run"].world_report["world"]
    truth, log = world_cells(out), world.log()
    for r, cell in agent_cells(out).items():
        if cell == truth[r]:
            continue
        last = [mv for mv in log if mv[1] == r][-1:]  # (tick, robot, from, to)
        assert last and last[0][2:] == (cell, truth[r]), (r, cell, truth[r], last)


def assert_each_command_once(emulators: dict) -> None:
    for r, e in emulators.items():
        ticks = [x[-2] for x in e["executed"]]  # CAN: (seq, tick, cell); MAVLink: (tick, cell)
        assert ticks == sorted(set(ticks)), f"robot {r} executed a tick twice"


def test_mixed_fleet_finishes_clean_as_in_sim(tmp_path):
    out = run(tmp_path)
    assert_clean(out)
    s = out["summary"]
    assert s["hal"]["links"] == {"can": 2, "mavlink": 2, "sim": 4}
    # the links change nothing the protocol decides: timing decided nothing, so dirac sim's run
    assert not any(s["timing"].values()), s["timing"]
    assert s["digest"] == sim_digest()
    emus = out["hal"]
    assert sorted(emus) == sorted(s["hal"]["emulators"]) == ["4", "5", "6", "7"]
    assert_each_command_once(emus)
    for r, e in emus.items():
        assert len(e["executed"]) >= s["ticks"] - 1, r  # a command per tick reached the robot
    for r in ("6", "7"):
        sig = emus[r]["signing"]
        assert sig["goodsig_count"] > 0 and sig["badsig_count"] == sig["unsigned_count"] == 0
    assert agent_cells(out) == world_cells(out)


def test_faults_on_the_links(tmp_path):
    """A stalled CAN robot, a MAVLink robot whose link dies, lost and repeated
    frames and a refused move on the others: no collision, no job lost or done twice, no move
    believed that did not happen (every agent's cell is the world's), the
    faulty robots reported and declared dead with their cells blocked, and the
    rest of the fleet goes on."""
    out = run(tmp_path, "--max-ticks", "40", *(a for f in FAULTS for a in ("--robot-fault", f)), limit="120")
    s = out["summary"]
    assert (s["collisions"], s["jobs_lost"], s["jobs_duplicated"]) == (0, 0, 0)
    assert out["violations"] == {}
    emus = out["hal"]
    assert emus["4"]["stalled"] and emus["6"]["dead"]
    assert sorted(emus["5"]["fired"]) == ["drop-tx:2", "dup-rx:4", "refuse:2"]
    assert emus["5"]["refused"] >= 1  # a refused move: the agent heard it failed, and stayed
    assert sorted(emus["7"]["fired"]) == ["drop-rx:2", "dup-tx:3"]
    assert_each_command_once(emus)
    assert_cells_believed_are_true(out)  # stopped at the tick limit: some robots are mid-step
    agents = out["run"].agents
    assert agents[4]["status"]["hal_faulted"].startswith("move seq")  # stall
    assert agents[6]["status"]["hal_faulted"] == "heartbeat lost"
    assert all(not agents[r]["status"]["hal_faulted"] for r in (0, 1, 2, 3, 5, 7))
    blocked = {}
    for a in agents.values():
        for snap in (led["snapshot"] for led in a["leading"].values()):
            if snap is not None:
                for r, c in zip(snap.dead, snap.dead_cells):
                    blocked.setdefault(r, set()).add(c)
    cells = world_cells(out)
    assert cells[4] in blocked.get(4, ()) and cells[6] in blocked.get(6, ())
    # the others went on well past the faults (robots 5, 7 kept moving on their links) to the tick limit
    assert s["stopped_by"] == "max ticks" and s["ticks"] >= 40
    last_faulty = max(x[-2] for r in ("4", "6") for x in emus[r]["executed"])
    assert min(max(x[-2] for x in emus[r]["executed"]) for r in ("5", "7")) >= last_faulty + 20
    assert s["jobs_done"] >= 1


def emulator(tmp_path, *args: str, prefix=()) -> subprocess.Popen:
    cmd = [*prefix, sys.executable, "-m", "sim_backend.emulator", "--run-dir", str(tmp_path), "--time-limit", "30", *args]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=open(tmp_path / "emu.log", "ab"),
                            start_new_session=True)


def stop(p: subprocess.Popen) -> None:
    p.terminate()
    try:
        p.wait(10)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait(5)


def test_mavlink_emulator_process_signed(tmp_path):
    key = tmp_path / "key"
    key.write_bytes(os.urandom(32))
    port = free_udp_port()
    p = emulator(tmp_path, "--id", "2", "--mavlink", f"udpin:127.0.0.1:{port}", "--key-file", str(key),
                 "--cell", "0", "--speed", "20", "--fault", "dup-rx:2", "--fault", "drop-tx:3")
    frame = CellFrame(30, 30)
    try:
        hal = MavlinkHal(2, f"mavlink:udpout:127.0.0.1:{port}", frame=frame, key_file=str(key))
        assert hal.wait_pose(10.0) == 0
        got = []
        for k, cell in enumerate([1, 2, 32, 32, 62]):
            hal.command(k, cell, time.monotonic() * 1000)
            end = time.monotonic() + 3
            while hal.pending and time.monotonic() < end:
                hal.on_timer(time.monotonic() * 1000)
                got += hal.poll(0)
                time.sleep(0.002)
        assert [(r.tick, r.cell, r.ok) for r in got] == [(0, 1, True), (1, 2, True), (2, 32, True), (3, 32, True),
                                                        (4, 62, True)]
        hal.close()
        bad = MavlinkHal(2, f"mavlink:udpout:127.0.0.1:{port}", frame=frame, key=os.urandom(32))
        with pytest.raises(HalError):
            bad.wait_pose(1.5)  # wrongly signed (the rover is up): refused both ways
        assert bad.signing()["badsig_count"] > 0
        bad.close()
    finally:
        stop(p)
    rep = json.loads((tmp_path / "emulator-2.json").read_text())
    assert rep["executed"] == [[0, 1], [1, 2], [2, 32], [3, 32], [4, 62]]
    assert rep["fired"] == ["dup-rx:2", "drop-tx:3"] and rep["signing"]["badsig_count"] > 0


DRIVER = """
import json, sys, time
from hal.can import CanHal
from hal.frame import CellFrame
hal = CanHal(3, sys.argv[1], frame=CellFrame(30, 30), move_timeout_ms=500)
hal.wait_pose(15.0)
got = []
for k, cell in enumerate(json.loads(sys.argv[2])):
    hal.command(k, cell, time.monotonic() * 1000)
    end = time.monotonic() + 2
    while hal.pending and time.monotonic() < end:
        hal.on_timer(time.monotonic() * 1000)
        got += hal.poll(0)
        time.sleep(0.002)
print(json.dumps({"got": [list(r) for r in got], "faulted": hal.faulted, "resent": hal.resent}))
"""


def test_can_emulator_process_over_udp_multicast_in_a_namespace(tmp_path):
    need_netns()
    bus = "udp_multicast:239.74.163.2"
    with Namespace(f"dirac-hil-{os.getpid()}") as ns:
        p = emulator(tmp_path, "--id", "3", "--can", bus, "--cell", "0", "--speed", "20", "--fault", "drop-rx:2",
                     "--fault", "dup-tx:3", "--fault", "stall:4", prefix=ns.prefix())
        try:
            r = subprocess.run([*ns.prefix(), sys.executable, "-c", DRIVER, bus, "[1, 2, 2, 32, 62]"],
                               capture_output=True, text=True, timeout=60)
        finally:
            stop(p)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    # moves 1..3 done (a lost command re-sent, a repeated outcome ignored); the 4th stalls: never reported
    assert [tuple(x[:3]) for x in res["got"]] == [(0, 1, True), (1, 2, True), (2, 2, True), (3, 32, True)]
    assert res["faulted"].startswith("move seq") and res["resent"] >= 1
    rep = json.loads((tmp_path / "emulator-3.json").read_text())
    assert [t for _, t, _ in rep["executed"]] == [0, 1, 2, 3] and rep["stalled"]  # (seq, tick, cell)
