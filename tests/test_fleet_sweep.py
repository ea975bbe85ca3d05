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
# (225 of 500 seeds; regenerate with ``python tests/test_fleet_sweep.py``).
# Most runs that are only "unfinished" (no violation, no stall) are slow,
# not stuck: given 1000 ticks, 64 of those 68 finish, a few only after 800.
KNOWN: dict[int, str] = {
    3: 'jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    4: 'unfinished: 2/3 jobs done in 150 ticks',
    5: 'digest_splits=75, stalled at tick 71 (1/3 jobs done)',
    8: 'digest_splits=287',
    10: 'digest_splits=33, stalled at tick 95 (2/3 jobs done)',
    11: 'digest_splits=8, jobs_lost=2, unfinished: 1/3 jobs done in 150 ticks',
    13: 'unfinished: 2/3 jobs done in 150 ticks',
    15: 'digest_splits=43',
    25: 'digest_splits=11, jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    27: 'jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    28: 'unfinished: 2/3 jobs done in 345 ticks',
    29: 'digest_splits=56',
    30: 'unfinished: 2/3 jobs done in 150 ticks',
    40: 'digest_splits=138, jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    41: 'unfinished: 2/3 jobs done in 150 ticks',
    42: 'digest_splits=6, jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    43: 'digest_splits=57',
    44: 'digest_splits=125',
    46: 'digest_splits=92',
    47: 'digest_splits=32',
    49: 'digest_splits=56',
    51: 'unfinished: 2/3 jobs done in 150 ticks',
    53: 'digest_splits=21',
    55: 'digest_splits=37, stalled at tick 100 (1/3 jobs done)',
    60: 'digest_splits=46',
    64: 'unfinished: 2/3 jobs done in 150 ticks',
    66: 'unfinished: 1/3 jobs done in 150 ticks',
    67: 'stalled at tick 112 (2/3 jobs done)',
    71: 'stalled at tick 82 (2/3 jobs done)',
    76: 'digest_splits=39, jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    78: 'digest_splits=114, stalled at tick 59 (1/3 jobs done)',
    79: 'jobs_lost=1, unfinished: 0/3 jobs done in 150 ticks',
    80: 'unfinished: 2/3 jobs done in 150 ticks',
    82: 'unfinished: 2/3 jobs done in 150 ticks',
    87: 'digest_splits=31',
    89: 'digest_splits=102',
    92: 'stalled at tick 35 (2/3 jobs done)',
    93: 'unfinished: 2/3 jobs done in 150 ticks',
    94: 'digest_splits=59, unfinished: 2/3 jobs done in 150 ticks',
    95: 'jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    96: 'jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    97: 'stalled at tick 53 (0/3 jobs done)',
    98: 'unfinished: 1/3 jobs done in 150 ticks',
    100: 'digest_splits=81',
    101: 'digest_splits=39',
    102: 'digest_splits=57, jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    103: 'digest_splits=3',
    104: 'digest_splits=131, stalled at tick 91 (2/3 jobs done)',
    108: 'jobs_lost=1, unfinished: 0/3 jobs done in 150 ticks',
    110: 'digest_splits=2, unfinished: 2/3 jobs done in 150 ticks',
    111: 'unfinished: 1/3 jobs done in 150 ticks',
    112: 'digest_splits=1, jobs_lost=3, unfinished: 0/3 jobs done in 150 ticks',
    113: 'digest_splits=79',
    114: 'digest_splits=4, unfinished: 2/3 jobs done in 150 ticks',
    116: 'unfinished: 1/3 jobs done in 150 ticks',
    119: 'jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    120: 'digest_splits=14',
    122: 'unfinished: 0/3 jobs done in 150 ticks',
    124: 'unfinished: 2/3 jobs done in 150 ticks',
    126: 'unfinished: 2/3 jobs done in 150 ticks',
    127: 'digest_splits=29',
    128: 'unfinished: 1/3 jobs done in 150 ticks',
    129: 'jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    134: 'jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    137: 'unfinished: 1/3 jobs done in 150 ticks',
    139: 'digest_splits=232',
    140: 'unfinished: 2/3 jobs done in 150 ticks',
    141: 'digest_splits=2, stalled at tick 77 (0/3 jobs done)',
    142: 'unfinished: 2/3 jobs done in 150 ticks',
    143: 'unfinished: 2/3 jobs done in 150 ticks',
    144: 'unfinished: 2/3 jobs done in 150 ticks',
    145: 'digest_splits=60, unfinished: 2/3 jobs done in 150 ticks',
    146: 'digest_splits=1',
    150: 'digest_splits=58',
    154: 'stalled at tick 49 (1/3 jobs done)',
    156: 'unfinished: 2/3 jobs done in 150 ticks',
    161: 'digest_splits=62, jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    162: 'digest_splits=27, stalled at tick 58 (2/3 jobs done)',
    165: 'digest_splits=28, stalled at tick 82 (2/3 jobs done)',
    166: 'digest_splits=12',
    171: 'digest_splits=120, unfinished: 1/3 jobs done in 150 ticks',
    173: 'digest_splits=49',
    178: 'jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    179: 'digest_splits=62, unfinished: 2/3 jobs done in 150 ticks',
    180: 'digest_splits=130, stalled at tick 77 (2/3 jobs done)',
    183: 'unfinished: 2/3 jobs done in 150 ticks',
    184: 'digest_splits=21',
    192: 'unfinished: 2/3 jobs done in 150 ticks',
    193: 'digest_splits=77, unfinished: 2/3 jobs done in 150 ticks',
    195: 'digest_splits=2',
    198: 'digest_splits=62',
    201: 'digest_splits=38, stalled at tick 82 (2/3 jobs done)',
    203: 'digest_splits=37',
    204: 'unfinished: 2/3 jobs done in 150 ticks',
    206: 'digest_splits=1, unfinished: 1/3 jobs done in 150 ticks',
    207: 'digest_splits=1, unfinished: 0/3 jobs done in 150 ticks',
    209: 'unfinished: 2/3 jobs done in 150 ticks',
    212: 'digest_splits=1',
    214: 'digest_splits=9, stalled at tick 74 (2/3 jobs done)',
    216: 'jobs_lost=2, unfinished: 0/3 jobs done in 150 ticks',
    223: 'digest_splits=90, unfinished: 2/3 jobs done in 150 ticks',
    225: 'unfinished: 1/3 jobs done in 150 ticks',
    230: 'digest_splits=7, unfinished: 2/3 jobs done in 150 ticks',
    233: 'digest_splits=1, unfinished: 2/3 jobs done in 150 ticks',
    234: 'digest_splits=102, stalled at tick 94 (2/3 jobs done)',
    235: 'digest_splits=39, jobs_lost=2, unfinished: 1/3 jobs done in 150 ticks',
    238: 'unfinished: 2/3 jobs done in 150 ticks',
    249: 'unfinished: 2/3 jobs done in 150 ticks',
    250: 'digest_splits=77',
    251: 'digest_splits=2, stalled at tick 99 (2/3 jobs done)',
    252: 'digest_splits=33',
    255: 'unfinished: 2/3 jobs done in 150 ticks',
    256: 'unfinished: 1/3 jobs done in 150 ticks',
    257: 'digest_splits=24, stalled at tick 47 (2/3 jobs done)',
    258: 'digest_splits=63, jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    259: 'digest_splits=318',
    263: 'digest_splits=7',
    267: 'jobs_lost=1, unfinished: 1/3 jobs done in 150 ticks',
    268: 'digest_splits=4',
    271: 'digest_splits=50',
    272: 'digest_splits=89, unfinished: 2/3 jobs done in 150 ticks',
    274: 'stalled at tick 98 (2/3 jobs done)',
    275: 'unfinished: 1/3 jobs done in 150 ticks',
    279: 'unfinished: 2/3 jobs done in 150 ticks',
    280: 'digest_splits=18',
    283: 'digest_splits=8',
    284: 'digest_splits=28, stalled at tick 30 (2/3 jobs done)',
    287: 'unfinished: 2/3 jobs done in 150 ticks',
    289: 'digest_splits=65',
    292: 'unfinished: 1/3 jobs done in 150 ticks',
    297: 'digest_splits=4, unfinished: 2/3 jobs done in 150 ticks',
    299: 'stalled at tick 107 (2/3 jobs done)',
    300: 'unfinished: 2/3 jobs done in 150 ticks',
    302: 'digest_splits=2, jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    303: 'stalled at tick 59 (1/3 jobs done)',
    306: 'digest_splits=16, unfinished: 2/3 jobs done in 150 ticks',
    307: 'digest_splits=24, stalled at tick 84 (2/3 jobs done)',
    309: 'digest_splits=2, unfinished: 2/3 jobs done in 150 ticks',
    312: 'unfinished: 2/3 jobs done in 150 ticks',
    315: 'unfinished: 2/3 jobs done in 150 ticks',
    316: 'digest_splits=30',
    317: 'jobs_lost=2, unfinished: 1/3 jobs done in 150 ticks',
    318: 'unfinished: 2/3 jobs done in 150 ticks',
    319: 'digest_splits=34, unfinished: 2/3 jobs done in 150 ticks',
    322: 'digest_splits=1',
    323: 'jobs_lost=2, unfinished: 1/3 jobs done in 150 ticks',
    324: 'digest_splits=83',
    326: 'digest_splits=2',
    327: 'jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    328: 'digest_splits=49',
    331: 'jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    334: 'jobs_lost=3, unfinished: 0/3 jobs done in 150 ticks',
    339: 'unfinished: 0/3 jobs done in 150 ticks',
    343: 'unfinished: 2/3 jobs done in 150 ticks',
    344: 'unfinished: 2/3 jobs done in 150 ticks',
    346: 'digest_splits=55, jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    348: 'digest_splits=2, unfinished: 1/3 jobs done in 150 ticks',
    349: 'digest_splits=18',
    350: 'jobs_lost=1, unfinished: 0/3 jobs done in 150 ticks',
    352: 'digest_splits=216',
    354: 'stalled at tick 66 (1/3 jobs done)',
    357: 'unfinished: 2/3 jobs done in 150 ticks',
    360: 'unfinished: 1/3 jobs done in 150 ticks',
    361: 'jobs_lost=1, unfinished: 1/3 jobs done in 150 ticks',
    366: 'unfinished: 2/3 jobs done in 150 ticks',
    367: 'unfinished: 1/3 jobs done in 150 ticks',
    369: 'unfinished: 0/3 jobs done in 150 ticks',
    372: 'unfinished: 2/3 jobs done in 150 ticks',
    373: 'digest_splits=99, stalled at tick 103 (2/3 jobs done)',
    374: 'jobs_lost=2, unfinished: 0/3 jobs done in 150 ticks',
    375: 'digest_splits=40',
    380: 'digest_splits=50, unfinished: 2/3 jobs done in 150 ticks',
    381: 'jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    382: 'digest_splits=5, unfinished: 0/3 jobs done in 150 ticks',
    383: 'unfinished: 2/3 jobs done in 150 ticks',
    385: 'unfinished: 1/3 jobs done in 150 ticks',
    391: 'unfinished: 1/3 jobs done in 150 ticks',
    394: 'stalled at tick 99 (2/3 jobs done)',
    397: 'digest_splits=118, unfinished: 2/3 jobs done in 150 ticks',
    398: 'digest_splits=63',
    401: 'digest_splits=30',
    403: 'jobs_lost=1, unfinished: 1/3 jobs done in 150 ticks',
    406: 'digest_splits=34',
    411: 'unfinished: 1/3 jobs done in 150 ticks',
    412: 'digest_splits=91',
    413: 'jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    416: 'digest_splits=20',
    418: 'stalled at tick 20 (1/3 jobs done)',
    421: 'digest_splits=168',
    425: 'digest_splits=77',
    426: 'digest_splits=21, stalled at tick 22 (2/3 jobs done)',
    430: 'unfinished: 2/3 jobs done in 150 ticks',
    433: 'stalled at tick 92 (2/3 jobs done)',
    434: 'unfinished: 2/3 jobs done in 150 ticks',
    435: 'unfinished: 2/3 jobs done in 150 ticks',
    436: 'unfinished: 1/3 jobs done in 150 ticks',
    437: 'digest_splits=89',
    438: 'unfinished: 2/3 jobs done in 150 ticks',
    441: 'unfinished: 2/3 jobs done in 150 ticks',
    443: 'unfinished: 1/3 jobs done in 150 ticks',
    446: 'digest_splits=79, stalled at tick 66 (1/3 jobs done)',
    452: 'digest_splits=27',
    455: 'unfinished: 2/3 jobs done in 150 ticks',
    456: 'jobs_lost=1, unfinished: 1/3 jobs done in 150 ticks',
    457: 'digest_splits=25',
    459: 'digest_splits=33, stalled at tick 77 (2/3 jobs done)',
    464: 'jobs_lost=1, unfinished: 1/3 jobs done in 150 ticks',
    465: 'digest_splits=25',
    466: 'digest_splits=72, unfinished: 2/3 jobs done in 150 ticks',
    467: 'digest_splits=77, jobs_lost=3, unfinished: 0/3 jobs done in 150 ticks',
    468: 'stalled at tick 141 (2/3 jobs done)',
    472: 'unfinished: 2/3 jobs done in 150 ticks',
    476: 'digest_splits=15, jobs_lost=3, unfinished: 0/3 jobs done in 150 ticks',
    478: 'digest_splits=16, jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    480: 'unfinished: 2/3 jobs done in 150 ticks',
    482: 'jobs_lost=3, unfinished: 0/3 jobs done in 150 ticks',
    483: 'digest_splits=79',
    484: 'unfinished: 0/3 jobs done in 150 ticks',
    485: 'digest_splits=44, unfinished: 2/3 jobs done in 150 ticks',
    487: 'jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
    489: 'unfinished: 2/3 jobs done in 150 ticks',
    490: 'unfinished: 0/3 jobs done in 150 ticks',
    493: 'unfinished: 2/3 jobs done in 150 ticks',
    497: 'digest_splits=25, unfinished: 2/3 jobs done in 150 ticks',
    499: 'digest_splits=99, jobs_lost=1, unfinished: 2/3 jobs done in 150 ticks',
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
    ticks: int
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
                parts.append(f"unfinished: {self.jobs_done}/{JOBS} jobs done in {self.ticks} ticks")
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
    return Outcome(seed, str(p), dict(res.violations), bool(s["finished"]), int(s["ticks"]), int(s["jobs_done"]),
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
    with multiprocessing.get_context("fork").Pool(WORKERS) as p:
        yield p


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
