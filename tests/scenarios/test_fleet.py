"""Fleet scenarios on the paper's 30x30 map (3x3 zones, overlap 1): the
faults DESIGN §4 names, one at a time, and the layouts that stress the
border rule and the load balancer.

Zones are row-major: zone 4 is rows 10-19, columns 10-19; zone 0 the top
left corner. Every run is checked against the invariants (no collision, no
job lost or duplicated, one digest per zone round, never two super-leaders
in a term) and must finish: every job done once the faults have healed.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from dirac.controller import JobSpec
from dirac.jobs_stream import random_jobs
from dirac.sim.faults import parse_faults
from dirac.sim.fleet import FleetSim, Scenario, random_starts
from dirac.world.maps import load_paper_map
from dirac.world.zones import ZoneLayout

GRID = load_paper_map()
LAYOUT = ZoneLayout(GRID.height, GRID.width, 3, 3, 1)


def cell(row: int, col: int) -> int:
    c = GRID.cell(row, col)
    assert GRID.is_free(c), f"({row}, {col}) is an obstacle"
    return c


def zone(c: int) -> int:
    return LAYOUT.owner(c)


def jobs_at(*cells: tuple[int, int], release_ms: float = 0.0) -> list[JobSpec]:
    return [JobSpec(i, cell(r, c), release_ms=release_ms) for i, (r, c) in enumerate(cells)]


QUIET_MS = 10_000.0


class Run:
    """One simulated run, its result and what was said on the network.

    A run whose fleet has not advanced a tick for QUIET_MS of simulated time
    since the last tick and the last fault is stopped there (``stalled``): it
    would only idle on to the simulator's time limit, unfinished."""

    def __init__(self, sc: Scenario) -> None:
        self.sc = sc
        self.sim = FleetSim(sc)
        self.stalled: int | None = None  # the fleet's tick when it was stopped
        self._watch()
        self.sent: dict[str, int] = {}  # publications per topic
        send = self.sim.net.send_arrays  # what the simulator sends through

        def counting_send(now, src, channel, data):
            topic = channel.split("_", 2)[2] if channel.startswith("DIRAC_Z") else channel
            self.sent[topic] = self.sent.get(topic, 0) + 1
            return send(now, src, channel, data)

        self.sim.net.send_arrays = counting_send
        self.recover_subs: list[tuple[int, int, bool]] = []  # (robot, zone, leads it) per RECOVER_STATE subscription
        subscribe = self.sim.net.subscribe

        def watched_subscribe(node, channel):
            if channel.endswith("_RECOVER_STATE"):
                z, n = int(channel[len("DIRAC_Z"):].split("_")[0]), self.sim.nodes.get(node)
                self.recover_subs.append((node, z, n is not None and z in n.leading))
            subscribe(node, channel)

        self.sim.net.subscribe = watched_subscribe
        self.res = self.sim.run()
        self.s = self.res.summary
        self.records = self.sim.controller.records()

    def _watch(self) -> None:
        sim = self.sim
        next_time = getattr(sim, "_next_time", None)
        if next_time is None or not all(hasattr(sim, a) for a in ("pending_faults", "open_windows", "tick_times")):
            return  # the simulator changed shape: run to its own limits
        calm_since = [0.0]

        def watched():
            t = next_time()
            if t is None:
                return None
            if sim.pending_faults or sim.open_windows:
                calm_since[0] = t
            if t - max(sim.tick_times[-1] if sim.tick_times else 0.0, calm_since[0]) > QUIET_MS:
                self.stalled = sim.max_tick
                return None
            return t

        sim._next_time = watched

    def __repr__(self) -> str:
        keys = ("finished", "jobs_published", "jobs_done", "jobs_open", "ticks", "sim_ms", "leader_changes",
                "super_leader_changes", "faults")
        stalled = "" if self.stalled is None else f" STALLED at tick {self.stalled}"
        return f"{self.res.violations}{stalled} {({k: self.s[k] for k in keys})} log={self.res.fault_log}"

    def fault_ms(self, what: str) -> float:
        """When the logged fault that mentions ``what`` happened."""
        for line in self.res.fault_log:
            if what in line:
                return float(re.match(r"t=([\d.]+)ms", line).group(1))
        raise AssertionError(f"no fault {what!r} in {self.res.fault_log}")

    def done_by(self, job_id: int) -> int:
        return self.records[job_id].done.robot


def fleet(starts, jobs, spec: str = "none", *, seed: int = 0, max_ticks: int = 400, **kw) -> Run:
    return Run(Scenario(GRID, LAYOUT, list(starts), list(jobs), seed=seed, faults=parse_faults(spec),
                        max_ticks=max_ticks, **kw))


def random_fleet(n: int, jobs: int, spec: str = "none", *, seed: int = 0, **kw) -> Run:
    rng = np.random.default_rng(seed)
    starts = random_starts(GRID, n, rng)
    return fleet(starts, random_jobs(GRID, LAYOUT, jobs, rng), spec, seed=seed, **kw)


def check(run: Run, finished: bool = True, once: bool = False) -> None:
    """The §4 invariants; ``finished``: every job done; ``once``: no job was
    ever assigned to two robots (no robot died, so none needed to be)."""
    s = run.s
    assert s["collisions"] == 0, run
    assert s["jobs_lost"] == 0, run
    assert s["jobs_duplicated"] == 0, run
    assert s["digest_splits"] == 0, run
    assert s["two_supers_in_a_term"] == 0, run
    assert run.res.violations == {}, run
    if finished:
        assert s["finished"] is True, run
        assert s["jobs_done"] == s["jobs_published"] == len(run.sc.jobs), run
    if once:
        for j, r in run.records.items():
            robots = {a.robot for a in r.assignments}  # as far as the controller heard them
            assert len(robots) <= 1, (j, r, run)
            if r.done is not None and robots:
                assert robots == {r.done.robot}, (j, r, run)


# Seven robots: three in zone 4 (its leader among them), the others around it;
# nine jobs, three of them in zone 4.
CENTRE_STARTS = [cell(14, 14), cell(11, 18), cell(18, 11), cell(5, 5), cell(14, 3), cell(24, 20), cell(8, 22)]
CENTRE_JOBS = jobs_at((10, 10), (19, 19), (14, 19), (0, 0), (29, 29), (0, 29), (29, 0), (20, 14), (9, 14))


# ------------------------------------------------------------ leaders
# Robot 0, at (14, 14), is zone 4's leader: the member nearest its centroid.
# It stands where the two corridors of zone 4 cross (columns 14-15 between
# the blocks at rows 12-13 and 16-17, rows 14-15 between the blocks at
# columns 12-13 and 16-17).
# Tick 5: robot 0 dies where zone 4's corridors cross, at (14, 14); its last
# move unknown, its cell and four neighbours stay blocked, and robots whose
# way runs through the cross are routed round it (protocol.planner.detours).
@pytest.mark.parametrize("tick", [5, 30])
def test_zone_leader_crash_mid_round(tick: int) -> None:
    run = fleet(CENTRE_STARTS, CENTRE_JOBS, f"crash-leader=zone4@{tick}", max_ticks=300)
    check(run)
    crash = re.search(r"crash robot (\d+) \(leader of zone4\)", "\n".join(run.res.fault_log))
    assert crash, run
    # robot 0 leads zone 4 from the start; by tick 30 it may have handed over
    # (another member nearer the centroid for `hysteresis` summaries)
    assert tick > 5 or crash.group(1) == "0", run
    assert run.s["leader_changes"] >= 1, run
    assert run.sim.crashed == {int(crash.group(1))}, run
    # the members' freshest snapshots reach the recovering leader alone (not
    # every member, each retransmission): only a zone's leader listens
    assert tick == 30 or run.sent.get("RECOVER_STATE", 0) > 0, run.sent
    assert all(leads for _, _, leads in run.recover_subs), run.recover_subs


def test_zone_leader_crash_and_restart() -> None:
    run = fleet(CENTRE_STARTS, CENTRE_JOBS, "crash-leader=zone4@20,restart@40")
    check(run)
    assert run.s["leader_changes"] >= 1, run
    assert not run.sim.crashed and run.sim.incarnation[0] == 1, run


def test_super_leader_crash() -> None:
    run = random_fleet(5, 8, "crash-super@20", seed=3)
    check(run)
    assert "crash robot" in run.res.fault_log[0] and "super-leader" in run.res.fault_log[0], run
    assert run.s["super_leader_changes"] >= 1, run


def test_super_leader_crash_and_restart() -> None:
    run = random_fleet(5, 8, "crash-super@20,restart@35", seed=3)
    check(run)
    assert run.s["super_leader_changes"] >= 1, run


def test_super_leader_crash_twice() -> None:
    run = random_fleet(6, 8, "crash-super@10,crash-super@40,restart@70", seed=4)
    check(run)
    assert sum("super-leader" in line for line in run.res.fault_log) == 2, run
    assert run.s["super_leader_changes"] >= 2, run


# Zone 4's members in three of its corners, in the open, away from its
# corridors: its leader is robot 0 (at (10, 10): as near the centroid as
# robot 1, and the lower id). One robot in each other zone but zone 8.
OPEN_STARTS = [cell(10, 10), cell(19, 19), cell(10, 19), cell(5, 5), cell(14, 3), cell(24, 20),
               cell(8, 22), cell(20, 4), cell(14, 26)]


def test_a_job_published_while_its_zone_has_no_leader() -> None:
    """Zone 4's leader dies at tick 20; jobs in zone 4 keep coming out every
    250 ms around that time. The controller retransmits until the new leader
    takes them: none is lost, each is done once."""
    jobs = [JobSpec(i, c, release_ms=2000.0 + 250.0 * i)
            for i, c in enumerate([cell(10, 12), cell(18, 10), cell(15, 15), cell(19, 12), cell(14, 11),
                                   cell(17, 19), cell(18, 15), cell(10, 19), cell(14, 18), cell(16, 10),
                                   cell(19, 19), cell(14, 16)])]
    assert {zone(j.cell) for j in jobs} == {4} and zone(OPEN_STARTS[0]) == 4
    run = fleet(OPEN_STARTS, jobs, "crash-leader=zone4@20")
    check(run)
    assert run.sim.crashed == {0}, run
    crash = run.fault_ms("leader of zone4")
    leaderless = [j.job_id for j in jobs if crash < j.release_ms < crash + run.sc.protocol.leader_timeout_ms]
    assert leaderless, (crash, run)  # some jobs really came out while zone 4 had no leader
    for j in leaderless:
        assert run.records[j].attempts > 1, run.records[j]  # retransmitted: nobody took it at first
        assert run.records[j].done is not None, run.records[j]


# ------------------------------------------------------------ robots
def test_robot_crash_and_restart_rejoins() -> None:
    """Robot 1 shares zone 4 with robots 0 and 2: after its restart it
    resyncs from zone 4's leader (its job 1 went to robot 0 meanwhile), and
    of the two jobs that appear next to where it restarted, (12, 19), at
    least one is its own."""
    jobs = CENTRE_JOBS[:4] + [JobSpec(4, cell(12, 18), release_ms=12000.0),
                              JobSpec(5, cell(11, 19), release_ms=12000.0)]
    run = fleet(CENTRE_STARTS, jobs, "crash=robot1@15,restart=robot1@30")
    check(run)
    log = "\n".join(run.res.fault_log)
    assert "crash robot 1" in log and "restart robot 1" in log, run
    assert run.fault_ms("restart robot 1") < 12000.0, run
    assert run.sim.incarnation[1] == 1 and 1 in run.sim.nodes, run
    assert run.sim.nodes[1].agent.committed >= 30, run  # back on the fleet's clock
    assert 1 in (run.done_by(4), run.done_by(5)), run  # and taking jobs again


def test_lone_robot_crash_and_restart() -> None:
    """Robot 3 is alone in zone 0 and leads it; it restarts with nothing,
    rejoins and takes the job released next to it afterwards."""
    assert [zone(c) for c in CENTRE_STARTS].count(0) == 1 and zone(CENTRE_STARTS[3]) == 0
    jobs = CENTRE_JOBS[:3] + [JobSpec(3, cell(2, 8), release_ms=12000.0)]
    run = fleet(CENTRE_STARTS, jobs, "crash=robot3@15,restart=robot3@30")
    check(run)
    assert run.fault_ms("restart robot 3") < 12000.0, run
    assert run.sim.nodes[3].agent.committed >= 30, run
    assert run.done_by(3) == 3, run


def test_lone_leader_restart_does_not_rerun_rounds() -> None:
    run = random_fleet(4, 4, "crash=robot1@20,restart=robot1@40", seed=2, max_ticks=300)
    check(run)


def test_permanent_crash_the_others_finish() -> None:
    """Robot 3, alone in zone 0, dies for good at tick 10; the job at (0, 0)
    in zone 0 is done by a robot sent there."""
    run = fleet(CENTRE_STARTS, CENTRE_JOBS, "crash=robot3@10")
    check(run)
    assert run.sim.crashed == {3}, run
    assert all(r.done.robot != 3 for r in run.records.values()), run


# ------------------------------------------------------------ partitions
# Zone 4's leader cut off (robot 0, at (14, 14)), then the whole of zone 4
# (robots 0, 1, 2): the rest go on, and after the heal everything is done.
@pytest.mark.parametrize("spec", ["partition=leader=zone4@10-25", "partition=zone4@15-45"])
def test_partition_heals(spec: str) -> None:
    run = fleet(CENTRE_STARTS, CENTRE_JOBS, spec)
    check(run)
    log = "\n".join(run.res.fault_log)
    assert "partition healed" in log, run
    cut = re.search(r"partition \[([\d, ]+)\]", log)
    # zone 4's leader alone; or the robots in zone 4 at the cut (robot 0, its
    # leader, and whoever of the others had not yet left for their jobs)
    assert cut, run
    got = {int(x) for x in cut.group(1).split(",")}
    assert got == {0} if "leader=" in spec else (0 in got and len(got) >= 2), run


@pytest.mark.parametrize("spec", ["partition=leader=zone4@10-25", "partition=zone4@15-45"])
def test_partition_assigns_each_job_once(spec: str) -> None:
    """The cut-off side holds its jobs: declared dead by the other side, but
    within its job lease, so nobody else is given them before the heal."""
    check(fleet(CENTRE_STARTS, CENTRE_JOBS, spec), once=True)


def test_partition_of_a_minority_of_robots() -> None:
    check(random_fleet(5, 6, "partition=robot0+robot1@10-40", seed=8))


def test_partition_of_a_minority_of_robots_assigns_each_job_once() -> None:
    # job 4 was robot 0's, then robot 2's, before the job lease
    check(random_fleet(5, 6, "partition=robot0+robot1@10-40", seed=8), once=True)


# ------------------------------------------------------------ loss
def test_thirty_percent_loss() -> None:
    run = random_fleet(4, 4, "loss=0.3", seed=2, max_ticks=600)
    check(run)


def test_loss_duplication_and_reordering() -> None:
    run = random_fleet(5, 5, "loss=0.1,dup=0.05,reorder=0.1,reorder-ms=30", seed=5, max_ticks=600)
    check(run, once=True)


def test_a_loss_burst_heals() -> None:
    run = random_fleet(5, 5, "lossburst=0.8@10-30", seed=6, max_ticks=300)
    check(run, once=True)
    assert "lossburst healed" in "\n".join(run.res.fault_log), run


def test_a_short_loss_burst_heals() -> None:
    run = random_fleet(5, 5, "lossburst=0.5@10-20", seed=6, max_ticks=400)
    check(run, once=True)


# ------------------------------------------------------------ borders
# A leader gives its jobs to the idle robots whose home is its zone; a
# robot crosses a border when a mandate sends it to a zone with work and no
# idle robot. Three robots just left of the zone 3 | zone 4 border (columns
# 9 | 10) and three just above the zone 2 / zone 5 border (rows 9 / 10);
# zones 4 and 5 empty. First jobs just across those borders, then (released
# at BACK_MS, after the first batch: jobs enter at round 5 + release_ms / 100) jobs back on the robots' own side.
BACK_MS = 6000.0
CROSS_STARTS = [(14, 8), (15, 9), (18, 8), (8, 24), (9, 27), (8, 28)]
CROSS_OUT = [(14, 12), (15, 13), (18, 12), (11, 24), (12, 27), (11, 28)]
CROSS_BACK = [(14, 6), (15, 5), (18, 5), (6, 24), (5, 28), (8, 21)]


def crossings(run: Run, starts: list[int]) -> set[tuple[int, int]]:
    """Zone to zone moves, read from who did which job when: a robot that
    stood in zone a (its start, or its previous job) and did a job in zone b."""
    seq: dict[int, list[int]] = {r: [zone(c)] for r, c in enumerate(starts)}
    for r in sorted((r for r in run.records.values() if r.done is not None), key=lambda r: r.done.ms):
        seq[r.done.robot].append(zone(r.job.cell))
    return {(a, b) for zs in seq.values() for a, b in zip(zs, zs[1:]) if a != b}


def cross_jobs() -> list[JobSpec]:
    out = [JobSpec(i, cell(*rc)) for i, rc in enumerate(CROSS_OUT)]
    return out + [JobSpec(len(out) + i, cell(*rc), release_ms=BACK_MS) for i, rc in enumerate(CROSS_BACK)]


def test_robots_cross_zone_borders_both_ways() -> None:
    starts = [cell(*rc) for rc in CROSS_STARTS]
    jobs = cross_jobs()
    assert [zone(c) for c in starts] == [3, 3, 3, 2, 2, 2]
    assert [zone(j.cell) for j in jobs] == [4, 4, 4, 5, 5, 5, 3, 3, 3, 2, 2, 2]
    run = fleet(starts, jobs, max_ticks=600)
    check(run, once=True)
    first = [run.records[j.job_id].done.ms for j in jobs if j.release_ms == 0]
    assert max(first) < BACK_MS, run  # out, then back
    ways = crossings(run, starts)
    for way in ((3, 4), (4, 3), (2, 5), (5, 2)):
        assert way in ways, (way, ways, run)


def test_robots_cross_zone_borders_under_loss() -> None:
    starts = [cell(*rc) for rc in CROSS_STARTS]
    run = fleet(starts, cross_jobs(), "loss=0.15,reorder=0.05", seed=3, max_ticks=800)
    check(run, once=True)
    assert len(crossings(run, starts)) >= 2, run


def test_a_crowd_at_a_corner_zone() -> None:
    """Twelve robots just outside zone 0 (the top left corner), twelve jobs
    inside it: they all squeeze in through its two borders."""
    starts = [cell(r, c) for r, c in [(10, 0), (10, 2), (10, 4), (10, 6), (11, 8), (10, 9),
                                      (8, 10), (6, 10), (4, 11), (2, 10), (0, 11), (9, 12)]]
    assert all(zone(c) != 0 for c in starts)
    jobs = jobs_at((0, 0), (0, 4), (1, 8), (3, 0), (4, 6), (5, 2), (5, 9), (7, 3), (8, 0), (8, 8), (9, 5), (3, 11 - 4))
    assert {zone(j.cell) for j in jobs} == {0}
    run = fleet(starts, jobs, max_ticks=600)
    check(run, once=True)


def test_a_crowd_at_a_corner_zone_with_a_leader_crash() -> None:
    starts = [cell(r, c) for r, c in [(10, 0), (10, 2), (10, 4), (10, 6), (11, 8), (10, 9),
                                      (8, 10), (6, 10), (4, 11), (2, 10), (0, 11), (9, 12)]]
    jobs = jobs_at((0, 0), (0, 4), (1, 8), (3, 0), (4, 6), (5, 2), (5, 9), (7, 3), (8, 0), (8, 8))
    run = fleet(starts, jobs, "crash-leader=zone0@25", max_ticks=600)
    check(run)


# ------------------------------------------------------------ balancing
# Four robots in zone 0, four jobs in zone 8 (the far corner): no robot is a
# member of zone 8, so only a migration mandate brings one there.
FAR_STARTS = [cell(1, 1), cell(4, 8), cell(8, 3), cell(9, 9)]
FAR_JOBS = jobs_at((27, 27), (29, 20), (22, 25), (25, 29))


def test_load_balancing_moves_robots_to_the_work() -> None:
    assert {zone(c) for c in FAR_STARTS} == {0} and {zone(j.cell) for j in FAR_JOBS} == {8}
    run = fleet(FAR_STARTS, FAR_JOBS, max_ticks=600)
    check(run, once=True)
    assert run.sent.get("MANDATE", 0) >= 1, run.sent  # the super-leader issued mandates
    assert {zone(run.sim.world.cell_of(r)) for r in range(len(FAR_STARTS))} - {0}, run  # robots left zone 0


def test_without_balancing_the_far_jobs_wait() -> None:
    """The control: with balancing off nobody goes to zone 8 and no job is
    done (nor lost)."""
    run = fleet(FAR_STARTS, FAR_JOBS, balance=False, max_ticks=120)
    check(run, finished=False)
    assert run.s["jobs_done"] == 0 and run.s["jobs_open"] == len(FAR_JOBS), run
    assert run.sent.get("MANDATE", 0) == 0, run.sent
    assert {zone(run.sim.world.cell_of(r)) for r in range(len(FAR_STARTS))} == {0}, run


def test_load_balancing_with_a_super_leader_crash() -> None:
    run = fleet(FAR_STARTS + [cell(5, 12)], FAR_JOBS, "crash-super@30,restart@60", max_ticks=600)
    check(run)
    assert run.s["super_leader_changes"] >= 1, run
