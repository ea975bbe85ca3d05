"""A seed sweep of the fleet simulator under random fault schedules.

Each seed is the run ``dirac sim --sweep`` makes for it: 3 robots and 3
random jobs on the paper map (3x3 zones, overlap 1), and the fault plan
``random_faults(default_rng([seed, 1]), 3, 9, 150)`` -- a base loss up to
0.3, sometimes duplication and reordering, and up to three crashes (each
restarted), partitions or loss bursts, all healed before tick 105. Every
run must keep the invariants (no collision, no job lost or duplicated, one
digest per zone round, never two super-leaders in a term) and finish: every
job done within 150 ticks.

A failure prints the seed, its SPEC and the command line that replays it::

    dirac sim --agents 3 --jobs 3 --max-ticks 150 --seed S --faults 'SPEC'

One thing differs from that command line: a run whose fleet has not
advanced a tick for ``QUIET_MS`` of simulated time, with no fault pending or
open, is stopped there (it would only idle on to the simulator's time limit)
and counts as not finished ("stalled").

Seeds that fail on the current protocol are listed in ``KNOWN`` with what
fails; each is an xfail(strict=True) case, so a fix shows up as an XPASS to
take off the list. ``python tests/test_fleet_sweep.py`` prints the list for
the code as it is.

The seeds run on ``DIRAC_SWEEP_WORKERS`` processes (default: 2, or 1 on a
one-core machine), in chunks of 25, so progress shows and a failure names
its chunk's seeds.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
from dataclasses import dataclass

import numpy as np
import pytest

from dirac.cli import build_parser
from dirac.cli.sim import scenario as cli_scenario
from dirac.sim.faults import FaultPlan, parse_faults, random_faults
from dirac.sim.fleet import FleetSim

AGENTS, JOBS, MAX_TICKS, ZONES = 3, 3, 150, 9
SEEDS, CHUNK = 500, 25
QUIET_MS = 10_000.0
WORKERS = max(1, int(os.environ.get("DIRAC_SWEEP_WORKERS", min(2, os.cpu_count() or 1))))

# seed -> what fails, on the protocol as of the commit that wrote this list
# (4 of 500 seeds; regenerate with ``python tests/test_fleet_sweep.py``).
# Slow, not stuck, none violates an invariant: given 1000 rounds each finishes,
# at the round in the comment. Jobs now enter their zones at round 5 (a release
# round, so that timing cannot change when), and a robot waits for every
# zone it belongs to while that zone's leader is alive: 3 robots under up to
# 30% loss and crashes take a few ticks more than 150, and a leader named
# after a failover starts past every round its zone may have run, which
# skips round numbers (node._known_round). Since a leader re-sends its
# snapshot two steps after deciding rather than one (a lost tick ack is
# asked for again 100 ms later), the 500 seeds take 13.89 s of simulated
# time on average against 13.44 s, 72.3 ticks against 72.4 (median 64
# against 66), and 18 of them 150 ticks or more against 10. A round's done
# now answered only where the sender lists the zone as not heard and not as
# their two dones cross, and a leader named after a vacancy starts past the
# vacancy's floor: 13.94 s, 71.6 ticks (median 65), 16 seeds. A leader
# recovering no longer waits for a member of its last snapshot that tells it
# (from outside the band) it has left: 13.83 s, 71.1 ticks (median 64), 11.
# A member's answer to a recovering leader now goes on RECOVER_STATE, which
# the leader alone hears, and a re-sent recovery tick names only whom the
# leader lacks (a member not named answers only with news): fewer copies
# drawn from the network's stream, so every run after a leader's recovery
# differs: 12 seeds (154, 193, 195, 354 and 425 no longer; 141, 166, 201,
# 225, 266 and 385 now).
# A zone's namings now reach the robots of the zone and of its neighbours
# (and an outsider named to it), not every robot: a robot that missed one
# learns it from the next re-announcement, so every run after a naming
# draws fewer copies from the network's stream and differs: 11 seeds (5,
# 141, 166, 198, 225 and 266 no longer; 15, 28, 30, 272 and 425 now).
# A super-leader that lost its term cut off and is elected again names the
# leaders of that term afresh with no floor (another may have led their zones
# meanwhile): they start past all their zone can have run since a round
# decided there, which skips round numbers: 16 seeds (113, 139, 181, 250 and
# 367 now; 139 and 272 take 365 and 340 ticks, round numbers skipped included).
# A leader named from outside a zone never led opens its first round at
# once instead of waiting out its recovery (nobody can answer it): every run
# with such a naming draws from the network's stream at other times: 16 seeds
# (15, 28, 181, 207, 250, 272 and 385 no longer; 127, 221, 225, 287, 457,
# 472 and 493 now; 287 and 139 take 374 and 356 ticks).
# A leader not leased keeps a job the controller sends it (it acks it only
# once a decision under a lease holds it): 17 seeds (221 no longer; 198 and
# 280 now).
# The tick budget (--max-ticks) counts rounds run, a leader's skip of round
# numbers counting one, no longer round numbers: a skip no longer ends a run
# in the middle of the recovery that made it (sweep seed 2037: a job held
# only by the controller after its zone's holders crashed, the run ended
# 1.4 s after the restarts by a skip of 230 round numbers): 3 seeds (every
# other seed above finishes; 127 now). A robot's bound on its zones' clocks
# is on its disk: restarted and named with no floor, it starts past all its
# zone can have run while it was down if no re-announcement brings a floor
# (sweep seed 26314); after a long outage that skips many round numbers and
# costs rounds: 397 (robot 1 down 21 s, its zone 8 restarted at round 275)
# is slow now; 478 stays slow, faster (180 rounds run, 228 before).
# A seed listed here is a strict xfail that says what fails and how to replay it.
# A robot first heard of in a zone is listed from its committed tick + 2, its
# arrival told on entering the band (ZoneLeader.admit), not in whichever
# round its state came in time for: a join costs its zone a round, and
# after crashes and restarts more runs are slow: 6 (127, 397 and 493 finish
# now; 41, 79, 275, 385, 455 are slow; every one finishes within 1,000
# rounds, with no violation). A leader hears a robot that addresses another
# term too (sweep seeds 548, 4239 were stuck): 409 is slow.
# A lost migration mandate goes again every beat until its zone's leader
# acknowledges it (epochs.py): under the sweep's losses balancing now does
# what it decided: 6 of the 7 slow seeds above finish in the budget (41 stays
# slow), and 472 is slow (a mandate none of whose copies came: given up and
# counted, unacked_mandates 1).
# A super-leader elected after a term it voted or stood in but never
# followed names that term's leaders and earlier ones with no floor
# (Voter.unheard): 472 finishes (129 rounds run, to round 229: numbers skipped).
KNOWN: dict[int, str] = {
    41: 'unfinished: 2/3 jobs done in 151 rounds (to round 150)',  # done at round 167 (167 rounds run)
}


def plan(seed: int) -> FaultPlan:
    return random_faults(np.random.default_rng([seed, 1]), AGENTS, ZONES, MAX_TICKS)


def argv(seed: int) -> list[str]:
    return ["sim", "--agents", str(AGENTS), "--jobs", str(JOBS), "--max-ticks", str(MAX_TICKS),
            "--seed", str(seed)]


def replay(seed: int) -> str:
    return f"dirac {' '.join(argv(seed))} --faults '{plan(seed)}'"


@dataclass(frozen=True)
class Outcome:
    seed: int
    spec: str
    violations: dict
    finished: bool
    ticks: int  # the last round number (a leader's skip of round numbers included)
    rounds: int  # rounds run (the budget: a skip counts one)
    jobs_done: int
    stalled_at: int | None  # the fleet's tick when the run was stopped as stalled

    @property
    def ok(self) -> bool:
        return not self.violations and self.finished

    def what(self) -> str:
        parts = [f"{k}={v}" for k, v in sorted(self.violations.items())]
        if not self.finished:
            if self.stalled_at is not None:
                parts.append(f"stalled at tick {self.stalled_at} ({self.jobs_done}/{JOBS} jobs done)")
            else:
                parts.append(f"unfinished: {self.jobs_done}/{JOBS} jobs done in {self.rounds} rounds (to round {self.ticks})")
        return ", ".join(parts) or "ok"

    def report(self) -> str:
        return f"seed {self.seed}: {self.what()}\n    replay: {replay(self.seed)}"


def run_seed(seed: int) -> Outcome:
    p = plan(seed)
    sim = FleetSim(cli_scenario(build_parser().parse_args(argv(seed)), seed, p))
    stalled: list[int] = []
    _watch(sim, stalled)
    res = sim.run()
    s = res.summary
    return Outcome(seed, str(p), dict(res.violations), bool(s["finished"]), int(s["ticks"]),
                   int(s["rounds_run"]), int(s["jobs_done"]),
                   stalled[0] if stalled else None)


def _watch(sim: FleetSim, stalled: list[int]) -> None:
    """Stop the run once no tick has come for QUIET_MS of simulated time
    since the last tick and the last fault. Only the end of the run changes,
    never its course: the simulator asks for its next event time, and gets
    "none" instead of one that lies beyond the quiet spell."""
    next_time = getattr(sim, "_next_time", None)
    if next_time is None or not all(hasattr(sim, a) for a in ("pending_faults", "open_windows", "tick_times")):
        return  # the simulator changed shape: run to its own limits
    calm_since = [0.0]

    def watched() -> float | None:
        t = next_time()
        if t is None:
            return None
        if sim.pending_faults or sim.open_windows:
            calm_since[0] = t
        last = max(sim.tick_times[-1] if sim.tick_times else 0.0, calm_since[0])
        if t - last > QUIET_MS:
            stalled.append(sim.max_tick)
            return None
        return t

    sim._next_time = watched


_RESULTS: dict[int, Outcome] = {}


@pytest.fixture(scope="module")
def pool():
    if WORKERS == 1:
        yield None
        return
    with multiprocessing.get_context("fork").Pool(WORKERS, initializer=_default_sigterm) as p:
        yield p


def _default_sigterm() -> None:
    """A worker dies on the pool's SIGTERM whatever it waits on. A forked
    worker inherits the pytest process's signal handlers, and in one loaded
    CI run SIGTERM was caught there: at the pool's exit a worker waiting on
    a futex did not die, and pytest hung in Pool.terminate's join."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def outcomes(seeds: list[int], pool=None) -> list[Outcome]:
    todo = [s for s in seeds if s not in _RESULTS]
    for o in (pool.imap(run_seed, todo) if pool is not None and len(todo) > 1 else map(run_seed, todo)):
        _RESULTS[o.seed] = o
    return [_RESULTS[s] for s in seeds]


CHUNKS = [list(range(i, min(i + CHUNK, SEEDS))) for i in range(0, SEEDS, CHUNK)]


def test_every_plan_replays_from_its_spec() -> None:
    """The printed SPEC is the plan: parsing it back gives the same plan."""
    for seed in range(SEEDS):
        p = plan(seed)
        assert parse_faults(str(p)) == p, seed


def test_the_sweep_exercises_faults() -> None:
    plans = [plan(seed) for seed in range(SEEDS)]
    kinds = {e.kind for p in plans for e in p.events}
    assert kinds >= {"crash", "crash-leader", "crash-super", "restart", "partition", "lossburst"}, kinds
    assert sum(bool(p.events) for p in plans) >= SEEDS // 2
    assert sum(p.link.loss > 0.1 for p in plans) >= SEEDS // 3


@pytest.mark.parametrize("seeds", CHUNKS, ids=[f"seeds{c[0]}-{c[-1]}" for c in CHUNKS])
def test_sweep(seeds: list[int], pool) -> None:
    bad = [o for o in outcomes(seeds, pool) if not o.ok and o.seed not in KNOWN]
    for o in bad:
        print(o.report())
    assert not bad, "\n" + "\n".join(o.report() for o in bad)


@pytest.mark.parametrize("seed", [
    pytest.param(s, marks=pytest.mark.xfail(strict=True, reason=f"{KNOWN[s]}; replay: {replay(s)}"))
    for s in sorted(KNOWN)
])
def test_known_failure(seed: int) -> None:
    (o,) = outcomes([seed])
    assert o.ok, o.report()


# seeds past the first SEEDS that a 10,000-seed sweep (bench/sweep_bench.py)
# found failing, kept here once fixed: 5151, round 91 of zone 0 run twice by
# a leader that a super-leader cut off had named (superleader._renew); 26314
# (seeds 20000-29999), round 51 of zone 5 run twice by a robot restarted and
# named its leader, which knew nothing of the rounds run while it was down,
# and 21203, stuck after a crash-leader, crash-super and robot crash, both
# fixed by a robot's bound on its zones' clocks kept on its disk (rounds_seen.py);
# 7235, round 44 of zone 8 run twice: its leader, cut off at round 20, was
# renamed by a new super-leader at 21, with no led neighbour to bound what
# the leader another had named meanwhile ran (superleader._renew: no floor)
FOUND_BY_THE_LONG_SWEEP = [5151, 7235, 21203, 26314]


@pytest.mark.parametrize("seed", FOUND_BY_THE_LONG_SWEEP)
def test_a_seed_the_long_sweep_found(seed: int) -> None:
    (o,) = outcomes([seed])
    assert o.ok, o.report()


def test_a_job_polled_back_to_an_unleased_leader_is_not_dropped() -> None:
    """Seed 3605 of the 10,000 (found on 793c2ce): zone 5's state died with
    its only holder; the controller's poll reached its new leader before its
    lease, which dropped the job, and the run ended 0.4 ms before the next
    poll (jobs_lost 2). It stays slow (the jobs come late), with nothing lost."""
    (o,) = outcomes([3605])
    assert o.violations == {}, o.report()


def test_a_skip_of_round_numbers_counts_one_round_of_the_budget() -> None:
    """Seed 2037 of the 10,000 (found on d75a61d, when --max-ticks counted
    round numbers): zone 2's holders crashed, its job was left with the
    controller alone, and after the restarts a floorless renaming skipped
    230 round numbers, which spent the budget 1.4 s later with the one poll
    that reached the new leader lost (jobs_lost 1). The budget now counts
    the rounds run: nothing lost. (Since restarted robots keep their bound
    on their zones' clocks on disk, the skip comes at once; since a join is
    listed from its committed tick + 2 the run is slower; since a lost
    mandate goes again it finishes: all 3 jobs by round 143, in 126 rounds
    run, the skip's round numbers not spent from the budget.)"""
    (o,) = outcomes([2037])
    assert o.violations == {}, o.report()
    assert (o.finished, o.rounds, o.ticks, o.jobs_done) == (True, 126, 143, 3)


def main() -> None:
    """Print KNOWN for the code as it is (all seeds, on WORKERS processes)."""
    with multiprocessing.get_context("fork").Pool(WORKERS) as p:
        res = outcomes(list(range(SEEDS)), p)
    bad = [o for o in res if not o.ok]
    print(f"# {len(bad)} of {SEEDS} seeds fail", file=sys.stderr)
    print("KNOWN: dict[int, str] = {")
    for o in bad:
        print(f"    {o.seed}: {o.what()!r},")
    print("}")


if __name__ == "__main__":
    main()
