"""dirac launch with real processes in a private namespace: a small fleet
finishes cleanly; the same scenario twice and in dirac sim (determinism);
--record gives a log that lcm-logplayer replays."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import lcm
import pytest

from dirac.runtime.clock import ready_count
from dirac.runtime.launcher import lcm_binary

from .conftest import BASE, N, assert_clean, namespaces, need_netns, run_launch, sim_digest

pytestmark = pytest.mark.processes


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    need_netns()
    rec = tmp_path_factory.mktemp("rec") / "run.lcmlog"
    return run_launch(tmp_path_factory.mktemp("a"), "--record", str(rec)), rec


def test_small_fleet_finishes_clean(first):
    out, _ = first
    assert_clean(out)
    s = out["summary"]
    assert s["agent_starts"] == N and s["isolated"] and s["lcm_url"].startswith("udpm://")


def test_no_process_left(first):
    out, _ = first
    for p in out["run"].agents.values():
        pid = p["status"]["pid"]
        assert subprocess.run(["kill", "-0", str(pid)], capture_output=True).returncode != 0


def test_record_replays(first):
    _, rec = first
    events = list(lcm.EventLog(str(rec), "r"))
    channels = {e.channel for e in events}
    assert any(c.endswith("_LEADER") for c in channels) and "DIRAC_HAL_CMD" in channels
    assert any(c.endswith("_GLOBAL_TICK") for c in channels)
    # lcm-logplayer plays the whole log (into memq: nothing leaves the process)
    r = subprocess.run([lcm_binary("lcm-logplayer"), "-s", "50", "-l", "memq://", str(rec)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


def test_same_digest_twice_and_as_sim(first, tmp_path):
    """Timing cannot change a decision: two launches (real clocks, real
    scheduling) and the simulator give one digest. Each run also says what
    timing decided (timeouts fired, messages after their round): nothing."""
    out, _ = first
    again = run_launch(tmp_path)
    assert_clean(again)
    runs = {"launch 1": out["summary"], "launch 2": again["summary"]}
    for name, s in runs.items():
        assert not any(s["timing"].values()), (name, s["timing"])
    digests = {name: s["digest"] for name, s in runs.items()} | {"sim": sim_digest()}
    assert len(set(digests.values())) == 1, digests


def test_over_dds_the_same_digest_as_over_lcm(first, tmp_path):
    """The fleet on Cyclone DDS (loopback), the world link on LCM: the same
    run, and the world's monitor watches the fleet on DDS (a renaming seen).
    Unless a timeout fired (the run says what timing decided: on a loaded
    machine it can), in which case the run must still be clean."""
    out, _ = first
    dds = run_launch(tmp_path, "--transport", "dds")
    assert_clean(dds)
    s = dds["summary"]
    fired = {k: v for k, v in s["timing"].items() if v}
    why = (f"timing decided: {fired or 'nothing'}; leader changes {s['leader_changes']}, "
           f"super-leader changes {s['super_leader_changes']}, ticks {s['ticks']}; logs in {s['run_dir']}")
    print(f"over DDS: digest {s['digest'][:12]}, {why}")
    if not fired:
        assert s["digest"] == out["summary"]["digest"], why
        assert s["leader_changes"] == out["summary"]["leader_changes"] >= 1, why
    assert s["leader_changes"] >= 1, why  # the world sees the fleet's renamings on DDS


def test_record_draws_the_run(first):
    """dirac viz / dirac render's model of the recorded log ends where the world did."""
    from dirac.viz.log import read_log
    from dirac.viz.model import DONE, frames
    from dirac.viz.scene import scene_of

    out, rec = first
    log = read_log(rec)
    assert log.problem is None, log.problem
    last = frames(log.events, scene_of(None, zones="2x2").layout)[-1]
    run = out["run"]
    assert [r[1] for r in last["robots"]] == [run.world.cell_of(r) for r in range(N)]
    assert {z[0]: z[1] for z in last["zones"]} == {int(z): r for z, r in run.world_report["leader_of"].items()}
    assert sum(j[2] == DONE for j in last["jobs"]) == out["summary"]["jobs_done"] == len(last["jobs"])


def _started_in(run_dir: Path) -> list[int]:
    """Pids of live processes whose command line names ``run_dir`` (every
    process a launch starts is given its run directory)."""
    pids = []
    for d in Path("/proc").iterdir():
        try:
            if d.name.isdigit() and str(run_dir).encode() in (d / "cmdline").read_bytes():
                pids.append(int(d.name))
        except OSError:  # (gone meanwhile)
            pass
    return sorted(pids)


def test_sigterm_stops_every_process(tmp_path):
    """A launch from the library (as pytest runs it, no CLI handler) that is
    sent SIGTERM once its processes run stops every one of them and deletes
    its namespace, rather than leaving them running in it."""
    need_netns()
    run_dir = tmp_path / "run"
    code = ("import sys; from dirac.cli import build_parser; from dirac.cli.launch import launch; "
            "launch(build_parser().parse_args(sys.argv[1:]))")
    p = subprocess.Popen([sys.executable, "-c", code, "launch", *BASE, "--isolate", "--run-dir", str(run_dir)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        end = time.monotonic() + 60
        while ready_count(run_dir) < N + 2 and p.poll() is None and time.monotonic() < end:
            time.sleep(0.1)
        running = [q for q in _started_in(run_dir) if q != p.pid]
        assert len(running) >= N + 2, (running, p.poll())  # the world, the agents, the controller
        assert f"dirac-{p.pid}" in namespaces()
        p.send_signal(signal.SIGTERM)
        err = p.communicate(timeout=60)[1].decode()
        left, ns_left = [q for q in _started_in(run_dir) if q in running], f"dirac-{p.pid}" in namespaces()
    finally:
        _reap(p, run_dir)  # (if the launch did not: the test fails below, and leaves nothing)
    assert p.returncode != -signal.SIGTERM and "KeyboardInterrupt" in err, (p.returncode, err[-2000:])
    assert (left, ns_left) == ([], False)


def _reap(p: subprocess.Popen, run_dir: Path) -> None:
    """SIGKILL the launcher and every process it started, delete its namespace."""
    for q in [p.pid] * (p.poll() is None) + _started_in(run_dir):
        try:
            os.kill(q, signal.SIGKILL)
        except ProcessLookupError:
            pass
    p.wait(timeout=10)
    if f"dirac-{p.pid}" in namespaces():
        time.sleep(0.5)
        subprocess.run(["ip", "netns", "delete", f"dirac-{p.pid}"], check=False, timeout=10)
