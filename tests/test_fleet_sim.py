"""The seeded fleet simulator (``dirac.sim.fleet``) and ``dirac sim``.

* A run is a pure function of its scenario: the same scenario gives the
  same digest, another seed or one job moved gives another;
  ``share=False`` (every robot decodes and plans for itself) gives the
  digest of the shortcuts.
* The protocol's traffic per robot per tick does not grow with the fleet.
* Faults given as a SPEC happen and are logged; a bad SPEC is refused.
* ``dirac sim`` prints the issue's figures as JSON, and refuses a job file
  with a job on an obstacle, naming the job.

Every run is checked against the invariants of DESIGN §4: no collision, no
job lost or duplicated, one snapshot digest per zone round, never two
super-leaders in a term, and every job done.
"""

from __future__ import annotations

import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pytest

from dirac.cli import build_parser, main
from dirac.cli.sim import scenario as cli_scenario
from dirac.controller import JobSpec
from dirac.jobs_stream import random_jobs
from dirac.runtime.agent import held
from dirac.runtime.results import _node
from dirac.sim.faults import FaultSpecError, parse_faults
from dirac.sim.fleet import FleetSim, Scenario, random_starts
from dirac.sim.network import LinkModel
from dirac.sim.results import SimResult, lost_jobs
from dirac.world.grid import Grid
from dirac.world.maps import load_paper_map
from dirac.world.zones import ZoneLayout

GRID = load_paper_map()
LAYOUT = ZoneLayout(GRID.height, GRID.width, 3, 3, 1)

CLI_KEYS = {
    "jobs_published", "jobs_done", "jobs_lost", "jobs_duplicated", "collisions", "ticks", "makespan",
    "mean_job_latency", "p95_job_latency", "leader_changes", "super_leader_changes",
    "messages_per_robot_per_tick", "bytes_per_robot_per_tick", "wall_s", "ticks_per_s", "digest",
}


def scenario(n: int = 5, jobs: int = 5, seed: int = 0, **kw) -> Scenario:
    """As ``dirac sim --agents n --jobs jobs --seed seed`` builds it."""
    rng = np.random.default_rng(seed)
    starts = random_starts(GRID, n, rng)
    return Scenario(GRID, LAYOUT, starts, random_jobs(GRID, LAYOUT, jobs, rng), seed=seed,
                    **{"max_ticks": 400, **kw})


def run(sc: Scenario) -> SimResult:
    return FleetSim(sc).run()


def check(res: SimResult, jobs: int, finished: bool = True) -> dict:
    """The §4 invariants, and (``finished``) every job done exactly once."""
    s = res.summary
    info = f"summary={s} faults={res.fault_log}"
    assert s["collisions"] == 0, info
    assert s["jobs_lost"] == 0, info
    assert s["jobs_duplicated"] == 0, info
    assert s["digest_splits"] == 0, info
    assert s["two_supers_in_a_term"] == 0, info
    assert res.violations == {}, info
    if finished:
        assert s["finished"] is True, info
        assert s["jobs_published"] == s["jobs_done"] == jobs, info
        assert s["jobs_open"] == 0, info
    return s


# ------------------------------------------------------------ determinism
def test_same_scenario_twice_gives_the_same_run() -> None:
    sc = scenario(5, 5, seed=3)
    a, b = run(sc), run(dataclasses.replace(sc))
    sa, sb = check(a, 5), check(b, 5)
    assert len(sa["digest"]) == 64
    assert sa["digest"] == sb["digest"]
    volatile = {"wall_s", "ticks_per_s"}
    assert {k: v for k, v in sa.items() if k not in volatile} == {k: v for k, v in sb.items() if k not in volatile}


def test_same_faulty_scenario_twice_gives_the_same_run() -> None:
    sc = scenario(5, 5, seed=4, faults=parse_faults("loss=0.1,dup=0.02,reorder=0.05"))
    a, b = run(sc), run(dataclasses.replace(sc))
    check(a, 5)
    assert a.summary["digest"] == b.summary["digest"]
    assert a.summary["messages_per_robot_per_tick"] == b.summary["messages_per_robot_per_tick"]


def test_another_seed_gives_another_digest() -> None:
    a = check(run(scenario(5, 5, seed=3)), 5)
    b = check(run(scenario(5, 5, seed=4)), 5)  # other starts, other jobs
    assert a["digest"] != b["digest"]


def test_the_seed_draws_the_network_faults() -> None:
    """Same starts and jobs, a lossy network: the seed decides which
    messages are lost, hence the run."""
    sc = scenario(5, 5, seed=3, faults=parse_faults("loss=0.05"))
    runs = [check(run(dataclasses.replace(sc, seed=s)), 5) for s in (3, 4)]
    assert runs[0]["digest"] != runs[1]["digest"]


def test_without_faults_every_seed_finishes() -> None:
    """The seed also draws the 1-3 ms delivery delays, and leadership
    hysteresis runs on time, so who leads when may change with it; the
    invariants and the finish may not."""
    sc = scenario(5, 5, seed=3)
    for s in (4, 5):
        check(run(dataclasses.replace(sc, seed=s)), 5)


def test_moving_one_job_changes_the_digest() -> None:
    sc = scenario(5, 5, seed=3)
    a = check(run(sc), 5)
    job = sc.jobs[2]
    taken = {j.cell for j in sc.jobs} | set(sc.starts)
    # the nearest free cell to the job's that nothing else uses
    cell = next(c for c in GRID.neighbors(job.cell) if c not in taken)
    jobs = [dataclasses.replace(j, cell=cell) if j.job_id == job.job_id else j for j in sc.jobs]
    b = check(run(dataclasses.replace(sc, jobs=jobs)), 5)
    assert a["digest"] != b["digest"]


@pytest.mark.parametrize("spec", ["none", "loss=0.1,dup=0.02"])
def test_no_shortcuts_gives_the_digest_of_the_shortcuts(spec: str) -> None:
    sc = scenario(6, 6, seed=11, faults=parse_faults(spec))
    a = run(sc)
    b = run(dataclasses.replace(sc, share=False))
    sa, sb = check(a, 6), check(b, 6)
    assert sa["shortcuts"] != sb["shortcuts"] and sb["shortcuts"] == "none"
    assert sa["digest"] == sb["digest"]
    assert sa["ticks"] == sb["ticks"]
    assert sa["messages_per_robot_per_tick"] == sb["messages_per_robot_per_tick"]


def delayed(sc: Scenario, delay_ms: tuple[float, float]) -> Scenario:
    return dataclasses.replace(sc, faults=dataclasses.replace(sc.faults, link=LinkModel(delay_ms=delay_ms)))


@pytest.mark.parametrize("n, jobs, seed, spread", [(30, 50, 0, "skewed"), (20, 30, 4, "uniform")])
def test_timing_changes_no_decision(n: int, jobs: int, seed: int, spread: str) -> None:
    """The same scenario on network delays of 1-3 ms, 0.2-8 ms and 5-30 ms
    (every message's arrival time, and the order of messages from different
    robots, change): the same trajectories and job results, and nothing
    decided by a timeout or by a message's lateness (DESIGN §2: what makes
    `dirac launch` give `dirac sim`'s digest across real processes)."""
    rng = np.random.default_rng(seed)
    starts = random_starts(GRID, n, rng)
    sc = Scenario(GRID, LAYOUT, starts, random_jobs(GRID, LAYOUT, jobs, rng, spread=spread), seed=seed,
                  max_ticks=400)
    runs = {d: check(run(delayed(sc, d)), jobs) for d in ((1.0, 3.0), (0.2, 8.0), (5.0, 30.0))}
    assert len({s["digest"] for s in runs.values()}) == 1, {d: s["digest"][:12] for d, s in runs.items()}
    for d, s in runs.items():
        # (late_jobs: jobs of a zone with no leader at their release round, taken in once one is named)
        decided = {k: v for k, v in s["timing"].items() if v and k != "late_jobs"}
        assert decided == {}, (d, s["timing"])


# ------------------------------------------------------------ traffic
def tiled(tiles: int, size: int = 12) -> Scenario:
    """``tiles`` copies side by side of one open size x size zone with the
    same five robots and three jobs: the fleet grows, nothing else does."""
    grid = Grid(np.ones((size, size * tiles), dtype=bool))
    starts, jobs = [], []
    for t in range(tiles):
        x0 = t * size
        starts += [r * grid.width + x0 + c for r, c in ((3, 3), (3, 8), (8, 3), (8, 8), (5, 6))]
        for r, c, ms in ((1, 10, 0.0), (10, 1, 0.0), (6, 6, 3000.0)):
            jobs.append(JobSpec(len(jobs), r * grid.width + x0 + c, release_ms=ms))
    return Scenario(grid, ZoneLayout(size, size * tiles, 1, tiles, 1), starts, jobs, seed=1, max_ticks=300)


class FromFirstMove(FleetSim):
    """Keeps the network's counters as they were at the first move (tick 0)."""

    at_first_move: tuple[int, dict[str, int]] | None = None

    def _advance(self, tick: int) -> None:
        if self.at_first_move is None:
            self.at_first_move = (self.net.stats.messages, dict(self.net.stats.heard))
        super()._advance(tick)


def test_messages_per_robot_per_tick_are_the_same_for_four_times_the_fleet() -> None:
    """10, 20 and 40 robots, zones of one size at one density: each robot
    talks to its zones only, so what it sends and what it hears per tick do
    not grow with the fleet (no channel reaches every robot or every leader
    each round). Counted from the first move: the leaders' first namings
    reach every robot once. Heard, but for ROUND_DONE (a zone hears its
    neighbours', and a row of 2 zones has fewer per zone than a row of 8).
    A zone's namings reach its robots and its neighbours' (``Node.neighbourhood``):
    the copies of them a robot hears per tick grow with its neighbours (an
    end zone of the row has one, the others two), not with the fleet."""
    sent, heard, namings = {}, {}, {}
    for tiles in (2, 4, 8):
        sim = FromFirstMove(tiled(tiles))
        s = check(sim.run(), 3 * tiles)
        sent0, heard0 = sim.at_first_move
        robot_ticks = s["ticks"] * 5 * tiles
        sent[5 * tiles] = (sim.net.stats.messages - sent0) / robot_ticks
        heard[5 * tiles] = sum(k - heard0.get(ch, 0) for ch, k in sim.net.stats.heard.items()
                               if not ch.endswith(("_ROUND_DONE", "_LEADER"))) / robot_ticks
        namings[5 * tiles] = sum(k - heard0.get(ch, 0) for ch, k in sim.net.stats.heard.items()
                                 if ch.endswith("_LEADER")) / robot_ticks
    assert max(sent.values()) <= 1.05 * min(sent.values()), sent
    assert max(heard.values()) <= 1.05 * min(heard.values()), heard
    # 2, 3 (a middle zone's robots) of 4 times the zones: to every robot, it was 4x
    assert 0 < namings[40] <= 1.5 * namings[10], namings


def test_a_job_reaches_its_zones_leader_not_every_leader() -> None:
    """Jobs and leases go out on their zone's channel: once every zone has a
    leader, each zone's JOBS and LEASE channels reach that leader alone (a
    fleet-wide channel reached every leader: O(zones) deliveries a job)."""
    sim = FleetSim(scenario(24, 24, seed=5))
    res = sim.run()
    check(res, 24)
    # who leads each zone as the run ends (a renamed leader leads on until
    # its hand-over round: then its successor, named already, does not yet)
    leaders = {z: r for r, node in sorted(sim.nodes.items()) for z in node.leading}
    assert len(leaders) >= 6, leaders
    for z, leader in sorted(leaders.items()):
        for topic in ("JOBS", "LEASE"):
            assert sim.net.subscribers(f"DIRAC_Z{z}_{topic}") == (leader,), (z, topic)


def test_messages_per_robot_per_tick_do_not_grow_with_the_fleet() -> None:
    """Each robot talks to its zones only: three times the fleet on the same
    map is not more traffic per robot and tick (it is less: the zones'
    own messages, ticks, snapshots, summaries, are shared by more robots)."""
    per = {}
    for n in (8, 24):
        s = check(run(scenario(n, n, seed=5)), n)
        per[n] = s["messages_per_robot_per_tick"]
        assert s["ticks"] > 10
    lo, hi = min(per.values()), max(per.values())
    assert per[24] < per[8], per
    assert hi < 30, per  # a fixed ceiling: a robot sends and hears a few dozen messages per tick at most
    assert lo > 1, per  # they are counted at all


# ------------------------------------------------------------ faults
def test_a_run_ends_with_the_faults_due_by_its_last_tick() -> None:
    """A restart due at the tick the run stops at happens: the run does not
    end with the robot down and its jobs only on its disk (sweep seed 9266,
    whose fleet skipped round numbers past the restart's tick)."""
    sc = scenario(5, 10, seed=6, max_ticks=20, faults=parse_faults("crash=robot1@10,restart=robot1@20"))
    sim = FleetSim(sc)
    res = sim.run()
    assert sim.max_tick == 20 and "restart robot 1" in "\n".join(res.fault_log), res.fault_log
    assert 1 in sim.nodes and not sim.crashed and res.summary["jobs_lost"] == 0


def test_faults_from_a_spec_are_logged() -> None:
    spec = "crash=robot1@10,restart=robot1@20,partition=robot0+robot2@25-35,lossburst=0.5@38-44"
    sc = scenario(5, 10, seed=6, faults=parse_faults(spec))
    res = run(sc)
    check(res, 10)
    log = "\n".join(res.fault_log)
    assert "crash robot 1 (crash)" in log
    assert "restart robot 1" in log
    assert "partition [0, 2]" in log
    assert "partition healed" in log
    assert "loss 0.5" in log and "lossburst healed" in log
    # in SPEC order of ticks: the crash before its restart, the partition before its heal
    order = [next(i for i, line in enumerate(res.fault_log) if what in line)
             for what in ("crash robot 1", "restart robot 1", "partition [0, 2]", "partition healed", "loss 0.5")]
    assert order == sorted(order), res.fault_log
    assert res.summary["faults"] == str(parse_faults(spec))


def test_no_faults_no_log() -> None:
    res = run(scenario(4, 4, seed=1))
    check(res, 4)
    assert res.fault_log == []
    assert res.summary["faults"] == "none"


@pytest.mark.parametrize("spec", [
    "crash=robotX@10", "crash-leader=zone@5", "partition=zone4@50-40", "loss=1.5", "lossburst=0.3@10",
    "explode@10", "crash=robot1@10,,restart@20", "restart@-1",
])
def test_a_bad_spec_is_refused(spec: str) -> None:
    with pytest.raises(FaultSpecError):
        parse_faults(spec)


def test_a_bad_spec_on_the_command_line_exits_2(capsys) -> None:
    assert main(["sim", "--agents", "3", "--jobs", "3", "--faults", "crash=robotX@10", "--json"]) == 2
    err = capsys.readouterr().err
    assert "crash=robotX@10" in err and "robot<N>" in err


def test_a_scenario_whose_faults_name_a_robot_it_lacks_is_refused() -> None:
    with pytest.raises(FaultSpecError, match="no robot5 in this fleet"):
        scenario(5, faults=parse_faults("crash=robot5@10"))
    with pytest.raises(ValueError, match="max_ticks must be >= 0"):
        scenario(5, max_ticks=-1)


@pytest.mark.parametrize("argv, words", [
    (["--faults", "partition=zone9@3-5"], "no zone9 in this fleet (zone0..zone8)"),
    (["--faults", "crash=robot3@10"], "no robot3 in this fleet (robot0..robot2)"),
    (["--max-ticks", "-1"], "--max-ticks must be at least 0"),
    (["--jobs", "-5"], "--jobs must be at least 0"),
])
def test_bad_fleet_input_on_the_command_line_exits_2(capsys, argv, words) -> None:
    assert main(["sim", "--agents", "3", "--jobs", "3", *argv, "--json"]) == 2
    assert words in capsys.readouterr().err


# ------------------------------------------------------------ the command line
SIM_ARGS = ["sim", "--agents", "4", "--jobs", "4", "--seed", "2", "--max-ticks", "300"]


def test_a_run_that_does_not_finish_exits_3(capsys) -> None:
    """No invariant broken, but 10 ticks are too few for 4 jobs: not a success."""
    assert main(["sim", "--agents", "4", "--jobs", "4", "--seed", "2", "--max-ticks", "10", "--json"]) == 3
    out, err = capsys.readouterr()
    s = json.loads(out)
    assert not s["finished"] and s["jobs_done"] < 4 and "not finished" in err


def test_a_sweep_counts_violations_and_unfinished_runs_apart(capsys) -> None:
    assert main(["sim", "--sweep", "2", "--agents", "3", "--jobs", "3", "--max-ticks", "10", "--json"]) == 3
    out = json.loads(capsys.readouterr().out)
    assert (out["seeds"], out["violations"], out["unfinished"]) == (2, 0, 2)
    assert all(b["violations"] == {} and "dirac sim" in b["replay"] for b in out["failing"])


def test_dirac_sim_prints_the_issue_figures(capsys) -> None:
    assert main([*SIM_ARGS, "--faults", "loss=0.05", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert CLI_KEYS <= out.keys(), CLI_KEYS - out.keys()
    assert out["jobs_published"] == out["jobs_done"] == 4
    assert out["finished"] is True
    for k in ("jobs_lost", "jobs_duplicated", "collisions", "digest_splits", "two_supers_in_a_term"):
        assert out[k] == 0, (k, out)
    assert 0 < out["makespan"] <= out["ticks"] <= 300
    # latencies in ticks: a job published before tick 0 counts from tick -1
    assert 0 <= out["mean_job_latency"] <= out["p95_job_latency"] <= out["ticks"] + 1
    assert out["messages_per_robot_per_tick"] > 0 and out["bytes_per_robot_per_tick"] > out["messages_per_robot_per_tick"]
    assert out["wall_s"] > 0 and out["ticks_per_s"] > 0
    assert len(out["digest"]) == 64 and int(out["digest"], 16) >= 0


def test_dirac_sim_replays_what_the_simulator_runs(capsys) -> None:
    """A command line printed for a failing seed replays that very run."""
    from dirac.cli import build_parser
    from dirac.cli.sim import scenario as cli_scenario

    spec = "loss=0.1,crash-leader@25,restart@45"
    argv = [*SIM_ARGS, "--faults", spec]
    direct = run(cli_scenario(build_parser().parse_args(argv), 2))
    check(direct, 4)
    assert main([*argv, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["leader_changes"] == direct.summary["leader_changes"] >= 1
    assert out["digest"] == direct.summary["digest"]
    assert out["faults"] == spec


def test_dirac_sim_table_ends_with_the_digest(capsys) -> None:
    assert main([*SIM_ARGS, "--faults", "crash=robot0@20,restart=robot0@30"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("dirac sim: 4 robots, 4 jobs, seed 2")
    assert any(line.strip().startswith("fault: ") and "crash robot 0" in line for line in lines)
    digest = [line for line in lines if line.startswith("digest ")]
    assert len(digest) == 1 and len(digest[0].split()[1]) == 64


def test_a_job_on_an_obstacle_is_refused_by_name(tmp_path, capsys) -> None:
    row, col = 1, 13  # '@' on the paper map
    assert not GRID.is_free(GRID.cell(row, col))
    jobs = tmp_path / "jobs.txt"
    jobs.write_text("# x y priority\n0 0 1\n%d %d 0\n" % (col, row))
    assert main(["sim", "--agents", "3", "--jobs-file", str(jobs), "--json"]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    assert f"{jobs}:3:" in cap.err  # the file and its line
    assert "job 1" in cap.err and "obstacle" in cap.err
    assert f"x={col}, y={row}" in cap.err


def test_a_job_file_runs(tmp_path, capsys) -> None:
    jobs = tmp_path / "jobs.txt"
    jobs.write_text("0 0 1\n29 29 0\n15 9 2 500\n")
    assert main(["sim", "--agents", "4", "--jobs-file", str(jobs), "--max-ticks", "400", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["jobs_published"] == out["jobs_done"] == 3 and out["finished"] is True
    assert out["collisions"] == out["jobs_lost"] == out["jobs_duplicated"] == 0


def test_hand_placed_jobs_each_assigned_once() -> None:
    """Jobs in zones without a robot (5 and 6) are done too, and with no
    fault each job goes to one robot only."""
    starts = [GRID.cell(0, 0), GRID.cell(0, 29), GRID.cell(29, 29)]
    jobs = [JobSpec(0, GRID.cell(9, 9)), JobSpec(1, GRID.cell(10, 20), priority=2), JobSpec(2, GRID.cell(24, 5))]
    assert [LAYOUT.owner(j.cell) for j in jobs] == [0, 5, 6]
    sim = FleetSim(Scenario(GRID, LAYOUT, starts, jobs, seed=1, max_ticks=400))
    res = sim.run()
    check(res, 3)
    for j, r in sim.controller.records().items():
        assert r.done is not None and {a.robot for a in r.assignments} == {r.done.robot}, (j, r)


SEED_4729 = ["sim", "--agents", "3", "--jobs", "3", "--seed", "4729", "--faults",
             "loss=0.137,crash=robot2@25,partition=leader=zone1@28-56,restart=robot2@48,crash-super@99,restart@100"]


def _snap(zone: int, tick: int, term: int, jobs: tuple[int, ...] = (), done: tuple[int, ...] = ()):
    return SimpleNamespace(zone=zone, tick=tick, term=term, jobs=[SimpleNamespace(job_id=j) for j in jobs],
                           done_jobs=list(done))


def _leader(snap, tick: int, term: int, pool: tuple[int, ...] = (), new: tuple[int, ...] = ()):
    return SimpleNamespace(snapshot=snap, tick=tick, term=term, state=SimpleNamespace(pool=dict.fromkeys(pool), done={}),
                           jobs=SimpleNamespace(new_jobs=dict.fromkeys(new)))


def _taken(*jobs: int) -> SimpleNamespace:
    rec = SimpleNamespace(acked_ms=1.0, assignments=(), done=None, refused=None)
    return SimpleNamespace(records=lambda: {j: rec for j in jobs})


def test_lost_jobs_counts_what_a_live_successor_holds() -> None:
    """Sweep seed 4729 (at 9775097): zone 6's leader, its only holder of job
    1, crashed; the partitioned super-leader gave the zone to itself, with
    no state, and its snapshots (ticks 28-30) lacked the job. The leader
    restarted, was named again by the new super-leader with the job in its
    store and acked it 'held', still waiting for its first round at the
    end. A live leader's working state at the freshest round or later holds
    its jobs; an older leader's does not."""
    inherited = _snap(6, 25, 10, jobs=(1,))
    stale = SimpleNamespace(agent=SimpleNamespace(latest={}),
                            leading={6: _leader(_snap(6, 28, 20), 30, 20)})
    successor = SimpleNamespace(agent=SimpleNamespace(latest={6: inherited}),
                                leading={6: _leader(inherited, 177, 30, pool=(1,))})
    assert lost_jobs(SimpleNamespace(nodes={0: stale, 2: successor}, controller=_taken(1))) == []
    assert lost_jobs(SimpleNamespace(nodes={0: stale}, controller=_taken(1))) == [1]
    behind = SimpleNamespace(agent=SimpleNamespace(latest={}), leading={6: _leader(inherited, 26, 30, pool=(1,))})
    assert lost_jobs(SimpleNamespace(nodes={0: stale, 2: behind}, controller=_taken(1))) == [1]  # older than tick 28
    waiting = SimpleNamespace(agent=SimpleNamespace(latest={}), leading={6: _leader(None, 26, 30, new=(1,))})
    assert lost_jobs(SimpleNamespace(nodes={0: stale, 2: waiting}, controller=_taken(1))) == []  # heard, not yet decided


def test_seed_4729_finishes_and_a_launch_reports_what_the_simulator_holds() -> None:
    """The seed finishes given time; and lost_jobs reads a launch's agent
    reports (runtime.agent.held) as it reads the simulator's nodes: the same
    verdict with any one robot left out. (60 rounds: the run ends at round
    218, past a skip of round numbers, with 2 jobs done and one robot alone
    holding the third.)"""
    args = build_parser().parse_args(SEED_4729 + ["--max-ticks", "60"])
    sim = FleetSim(cli_scenario(args, args.seed))
    sim.run()
    reports = {r: _node(held(n)) for r, n in sim.nodes.items()}
    verdicts = []
    for left_out in [None, *sorted(sim.nodes)]:
        nodes = {r: n for r, n in sim.nodes.items() if r != left_out}
        want = lost_jobs(SimpleNamespace(nodes=nodes, controller=sim.controller))
        assert lost_jobs(SimpleNamespace(nodes={r: reports[r] for r in nodes}, controller=sim.controller)) == want
        verdicts.append(want)
    assert verdicts[0] == [] and any(verdicts[1:]), verdicts  # a robot alone holds some job: the check can fail
    args = build_parser().parse_args(SEED_4729 + ["--max-ticks", "1000"])
    check(FleetSim(cli_scenario(args, args.seed)).run(), 3)
