"""The fleet model on a recorded simulated run: what the log's pictures say
against the simulator's own ground truth, deltas that rebuild every frame,
and bad logs reported as such."""

from __future__ import annotations

import os

import pytest

import dirac_msgs as m
from dirac.viz.log import SCENARIO_CHANNEL, Event, LogError, LogWriter, read_log
from dirac.viz.model import ASSIGNED, DEAD, DONE, OPEN, FleetModel, delta, frames
from dirac.viz.scene import meta, scene_of

from viz_runs import recorded


@pytest.fixture(scope="module")
def run():
    path, fleet, summary = recorded()
    log = read_log(path)
    scene = scene_of(log.scenario)
    return log, scene, frames(log.events, scene.layout), fleet, summary


def test_the_log_is_whole_and_carries_the_scenario(run):
    log, scene, fr, fleet, summary = run
    assert log.problem is None
    assert log.scenario["agents"] == 10 and log.scenario["zones"] == "3x3"
    assert len(scene.layout) == 9 and scene.grid.width == 30
    assert all(e.channel != SCENARIO_CHANNEL for e in log.events)
    assert len(log.events) == fleet.net.stats.messages  # every publication, once


def test_frames_advance_in_time_and_tick(run):
    _, _, fr, _, summary = run
    assert [f["i"] for f in fr] == list(range(len(fr)))
    assert all(a["t"] < b["t"] for a, b in zip(fr, fr[1:]))
    assert all(a["tick"] <= b["tick"] for a, b in zip(fr, fr[1:]))
    # the picture's tick is the latest round opened; the summary counts the
    # ticks moved: a zone may open the next round (one ahead of a neighbour,
    # no more) before the run stops
    assert summary["ticks"] <= fr[-1]["tick"] <= summary["ticks"] + 1


def test_final_picture_matches_the_simulator(run):
    _, scene, fr, fleet, summary = run
    last = fr[-1]
    assert [r[0] for r in last["robots"]] == list(range(10))
    assert len(last["zones"]) == 9
    free = scene.grid.free.ravel()
    assert all(free[r[1]] for r in last["robots"])
    # where the world put every robot still running (robot 3 crashed at tick 5)
    for r in last["robots"]:
        if r[0] != 3:
            assert r[1] == fleet.world.cell_of(r[0]), r
    assert [r[3] for r in last["robots"] if r[0] == 3] == [DEAD]
    assert sum(r[3] == DEAD for r in last["robots"]) == 1
    # zone of each robot is the owner of its cell, and the counts add up
    assert all(r[4] == scene.layout.owner(r[1]) for r in last["robots"])
    assert sum(z[4] for z in last["zones"]) == 9  # the dead one is not counted
    jobs = last["jobs"]
    assert len(jobs) == summary["jobs_published"] == 10
    assert sum(j[2] == DONE for j in jobs) == summary["jobs_done"] == 10
    assert all(j[0] >= 0 for j in jobs)  # a mandate's migrations are not jobs
    leaders = {z[0]: z[1] for z in last["zones"]}
    assert leaders == {z: r for z, r in fleet.leader_of.items()}
    assert last["super"][0] in max(fleet.supers_by_term.items())[1]


def test_jobs_go_open_assigned_done_in_that_order(run):
    _, _, fr, _, _ = run
    seen: dict[int, list[int]] = {}
    for f in fr:
        for j in f["jobs"]:
            states = seen.setdefault(j[0], [])
            if not states or states[-1] != j[2]:
                states.append(j[2])
    for job, states in seen.items():
        assert states == sorted(states) and states[-1] == DONE, (job, states)
    assert any(OPEN in s for s in seen.values()) and any(ASSIGNED in s for s in seen.values())


def test_deltas_rebuild_every_frame(run):
    _, _, fr, _, _ = run
    robots = {r[0]: r for r in fr[0]["robots"]}
    jobs = {j[0]: j for j in fr[0]["jobs"]}
    sizes = []
    for prev, cur in zip(fr, fr[1:]):
        d = delta(prev, cur)
        robots.update({r[0]: r for r in d["robots"]})
        jobs.update({j[0]: j for j in d["jobs"]})
        assert [robots[k] for k in sorted(robots)] == cur["robots"]
        assert [jobs[k] for k in sorted(jobs)] == cur["jobs"]
        assert d["zones"] == cur["zones"] and d["tick"] == cur["tick"]
        sizes.append(len(d["robots"]))
    assert min(sizes) < 10  # incremental: quiet frames send fewer rows than the fleet


def test_meta_draws_the_map_and_bands(run):
    _, scene, _, _, _ = run
    d = meta(scene)
    assert len(d["cells"]) == 900 and d["cells"].count("1") == int((~scene.grid.free).sum())
    z4 = d["zones"][4]
    assert z4[:5] == [4, 10, 19, 10, 19] and z4[5:] == [9, 20, 9, 20]


def test_foreign_and_undecodable_messages_are_counted_not_drawn(run):
    _, scene, _, _, _ = run
    model = FleetModel(scene.layout)
    model.apply(Event(0.0, "SOMEONE_ELSE", b"abc"))
    model.apply(Event(1.0, "DIRAC_Z4_DB_UPDATE", b"\x00" * 40))
    s = m.agent_state_t()
    s.robot_id, s.zone, s.cell, s.intent, s.goal, s.job_id, s.status = 7, 4, 465, 466, 500, 3, 1
    model.apply(Event(2.0, "DIRAC_Z4_DB_UPDATE", s.encode()))
    pic = model.picture()
    assert pic["counts"] == {"messages": 3, "undecodable": 1, "foreign": 1}
    assert pic["robots"] == [[7, 465, 466, 1, scene.layout.owner(465), 3, 500]]
    assert pic["jobs"] == [[3, -1, ASSIGNED, 7]]


def test_writer_and_reader_round_trip(tmp_path):
    p = tmp_path / "w.log"
    w = LogWriter(p, {"zones": "2x2"})
    w.write(5.0, "A", b"x")
    w.write(17.5, "B", b"yz")
    w.close()
    r = read_log(p)
    assert r.problem is None and r.scenario == {"zones": "2x2"}
    assert r.events == [Event(5.0, "A", b"x"), Event(17.5, "B", b"yz")]


def test_truncated_log_says_how_much_is_missing(run, tmp_path):
    log, *_ = run
    data = open(log.path, "rb").read()
    cut = tmp_path / "cut.log"
    cut.write_bytes(data[: len(data) // 2])
    r = read_log(cut)
    assert r.problem and "truncated" in r.problem and f"{len(data) // 2} bytes" in r.problem
    assert 0 < len(r.events) < len(log.events)
    assert r.events == log.events[: len(r.events)]


def test_garbage_and_empty_logs_are_errors(tmp_path):
    g = tmp_path / "g.log"
    g.write_bytes(os.urandom(5000))
    with pytest.raises(LogError, match="not an LCM log"):
        read_log(g)
    e = tmp_path / "e.log"
    e.write_bytes(b"")
    with pytest.raises(LogError, match="empty"):
        read_log(e)
    with pytest.raises(LogError, match="cannot open"):
        read_log(tmp_path / "none.log")


def test_a_launched_run_recorded_by_lcm_logger(tmp_path):
    """tests/data/launch-4robots.log.gz: lcm-logger's log of a real `dirac launch`
    (4 robot processes, 2x2 zones, 3 jobs; the command and the world's and job
    controller's own reports at the end are in launch-4robots.json)."""
    import gzip
    import json
    from pathlib import Path

    data = Path(__file__).parent / "data"
    truth = json.loads((data / "launch-4robots.json").read_text())
    log_path = tmp_path / "launch.log"
    log_path.write_bytes(gzip.decompress((data / "launch-4robots.log.gz").read_bytes()))
    log = read_log(log_path)
    assert log.problem is None and log.scenario is None  # lcm-logger's: no scenario event
    assert any(e.channel.startswith("DIRAC_HAL_FB_") for e in log.events)
    scene = scene_of(None, zones="2x2")
    last = frames(log.events, scene.layout)[-1]
    world = truth["world"]
    assert [r[1] for r in last["robots"]] == world["positions"]  # the world's ground truth
    assert {z[0]: z[1] for z in last["zones"]} == {int(z): r for z, r in world["leader_of"].items()}
    # the viz shows the latest round opened, the world the latest executed: the
    # fleet may have opened one more as the launch stopped it
    assert last["super"][0] == world["super"] and last["tick"] - world["max_tick"] in (0, 1)
    assert sum(j[2] == DONE for j in last["jobs"]) == truth["jobs"]["jobs_done"] == len(last["jobs"])
    assert last["counts"]["undecodable"] == 0
    assert last["counts"]["foreign"] == sum(e.channel == "LCM_SELF_TEST" for e in log.events) > 0  # lcm's own


def test_recording_changes_nothing_in_the_run(tmp_path, capsys):
    import json

    from dirac.cli import main as dirac_main

    base = ["sim", "--agents", "6", "--jobs", "4", "--seed", "5", "--json"]
    assert dirac_main(base) == 0
    plain = json.loads(capsys.readouterr().out)
    log = tmp_path / "r.log"
    assert dirac_main(base + ["--record", str(log)]) == 0
    recorded_run = json.loads(capsys.readouterr().out)
    assert recorded_run["digest"] == plain["digest"]
    again = tmp_path / "again.log"
    assert dirac_main(base + ["--record", str(again)]) == 0
    capsys.readouterr()
    assert again.read_bytes() == log.read_bytes()  # seeded: the same log, byte for byte
    r = read_log(log)
    assert r.problem is None and r.scenario["agents"] == 6 and r.scenario["source"] == "dirac sim"
    assert len(r.events) > 100 and all(a.t_ms <= b.t_ms for a, b in zip(r.events, r.events[1:]))


def test_record_is_for_one_run(tmp_path, capsys):
    from dirac.cli import main as dirac_main

    assert dirac_main(["sim", "--sweep", "2", "--record", str(tmp_path / "r.log")]) == 2
    assert "not a --sweep" in capsys.readouterr().err
    assert not (tmp_path / "r.log").exists()


def test_a_late_state_does_not_move_a_robot_back(run):
    _, scene, _, _, _ = run
    model = FleetModel(scene.layout)

    def state(tick, cell):
        s = m.agent_state_t()
        s.robot_id, s.zone, s.tick, s.cell, s.intent, s.goal, s.job_id = 2, 4, tick, cell, cell, -1, -1
        return Event(float(tick), "DIRAC_Z4_DB_UPDATE", s.encode())

    def ack(tick, cell):
        a = m.tick_ack_t()
        a.robot_id, a.zone, a.tick, a.cell, a.digest = 2, 4, tick, cell, bytes(32)
        return Event(float(tick) + 0.5, "DIRAC_Z4_TICK_ACK", a.encode())

    cell = lambda: model.picture()["robots"][0][1]  # noqa: E731
    model.apply(state(5, 465))
    model.apply(ack(5, 466))  # stepped during round 5
    model.apply(state(5, 465))  # round 5's state again (another zone's copy, a re-send)
    assert cell() == 466
    model.apply(state(6, 466))
    model.apply(ack(6, 496))
    assert cell() == 496 and model.picture()["tick"] == 6
