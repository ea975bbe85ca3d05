"""The fleet simulator: every robot's protocol roles, the job controller and
the world in one process, over a seeded simulated network (delay, loss,
duplication, reordering, partitions, crashes and restarts) on a simulated
clock. Prints the run's figures and a digest of its outcome; ``--sweep N``
runs N seeds with random fault schedules and reports every violation with
the command line that replays it."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from ..jobs_stream import random_jobs, read_jobs
from ..sim import arenas
from ..sim.faults import FaultPlan, parse_faults, random_faults
from ..sim.fleet import FleetSim, Scenario, random_starts
from ..world.maps import load_paper_map
from ..world.movingai import read_map
from ..world.zones import ZoneLayout, parse_zones
from .common import Progress, emit

HELP = "simulate a whole fleet (protocol, faults, jobs) in one process"
UNFINISHED = 3  # exit status: no invariant broken, but jobs left within --max-ticks (1: violated, 2: bad input)


def add_arguments(p: argparse.ArgumentParser, arenas_flag: bool = True) -> None:
    """``dirac sim``'s options (``dirac launch`` shares them, but for
    ``--no-huge-arenas``: its robots are processes of their own)."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--map", help="MovingAI .map file")
    where.add_argument("--paper", action="store_true", help="the paper's 30x30 map (the default)")
    p.add_argument("--zones", default="3x3", metavar="RxC", help="zone layout (default 3x3)")
    p.add_argument("--overlap", type=int, default=1, metavar="K", help="overlap band in cells (default 1)")
    p.add_argument("--agents", type=int, default=10, metavar="N", help="robots (default 10)")
    p.add_argument("--jobs", type=int, default=20, metavar="J", help="random jobs (default 20)")
    p.add_argument("--jobs-file", help="jobs from a file (x y priority [release_ms] per line)")
    p.add_argument("--job-spread", default="uniform", choices=("uniform", "skewed"))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--faults", default="none", metavar="SPEC",
                   help="e.g. loss=0.1,dup=0.02,crash-leader@200,crash-super@400,"
                        "partition=zone4@300-500,restart@600")
    p.add_argument("--no-balance", action="store_true", help="no migration mandates")
    p.add_argument("--max-ticks", type=int, default=2000, metavar="K",
                   help="stop after K rounds past the first (a leader's skip of round numbers counts one)")
    p.add_argument("--no-shortcuts", action="store_true",
                   help="every robot decodes every payload and runs its own planner")
    if arenas_flag:
        p.add_argument("--no-huge-arenas", action="store_true",
                       help="keep Python's object arenas and glibc's malloc on small pages "
                            "(dirac/sim/arenas.py; the run is the same)")
    p.add_argument("--sweep", type=int, metavar="N", help="run N seeds from --seed with random faults")
    p.add_argument("--json", action="store_true")
    p.add_argument("--record", metavar="FILE",
                   help="an LCM log of all traffic (lcm-logger's format; dirac sim: at simulated time)")


def scenario(args: argparse.Namespace, seed: int, faults: FaultPlan | None = None) -> Scenario:
    grid = read_map(args.map) if args.map else load_paper_map()
    rows, cols = parse_zones(args.zones)
    layout = ZoneLayout(grid.height, grid.width, rows, cols, args.overlap)
    if args.agents < 1:
        raise ValueError("--agents must be at least 1")
    if args.jobs < 0:
        raise ValueError("--jobs must be at least 0")
    if args.max_ticks < 0:
        raise ValueError("--max-ticks must be at least 0")
    rng = np.random.default_rng(seed)
    starts = random_starts(grid, args.agents, rng)
    jobs = read_jobs(args.jobs_file, grid) if args.jobs_file else \
        random_jobs(grid, layout, args.jobs, rng, spread=args.job_spread)
    return Scenario(grid, layout, starts, jobs, seed=seed,
                    faults=faults if faults is not None else parse_faults(args.faults),
                    balance=not args.no_balance, max_ticks=args.max_ticks, share=not args.no_shortcuts)


def run(args: argparse.Namespace) -> int:
    huge = "off: --no-huge-arenas" if args.no_huge_arenas else arenas.install()
    if args.sweep:
        if args.record:
            raise ValueError("--record records one run, not a --sweep")
        return _sweep(args)
    sc = scenario(args, args.seed)
    progress = Progress(args.max_ticks, "sim", enabled=not args.json)
    fleet = FleetSim(sc, progress=lambda t, d, n: progress(t, d))
    log = _recorder(args, fleet) if getattr(args, "record", None) else None
    try:
        res = fleet.run()
    finally:
        if log is not None:
            log.close()
    progress.close()
    res.summary["huge_arenas"] = huge  # (where objects live: never what the run does)
    res.summary["huge_malloc"] = "off: --no-huge-arenas" if args.no_huge_arenas else arenas.huge_malloc()
    emit(res.summary, args.json, f"dirac sim: {args.agents} robots, {len(sc.jobs)} jobs, seed {args.seed}")
    s = res.summary
    if not args.json:
        for line in res.fault_log:
            print(f"  fault: {line}")
    if res.violations:
        print(f"dirac sim: invariants violated: {res.violations}", file=sys.stderr)
        return 1
    if not s["finished"]:
        print(f"dirac sim: not finished: {s['jobs_done']}/{s['jobs_published']} jobs done in {s['rounds_run']} rounds, "
              f"to round {s['ticks']} (--max-ticks {args.max_ticks})", file=sys.stderr)
        return UNFINISHED
    return 0


def _recorder(args: argparse.Namespace, fleet: FleetSim):
    """A log of the run: the scenario first, then each publication on its
    channel at its simulated time (replays and renders like a launched run)."""
    from ..viz.log import LogWriter

    meta = {"map": args.map, "zones": args.zones, "overlap": args.overlap, "agents": args.agents,
            "seed": args.seed, "step_ms": fleet.sc.step_ms, "source": "dirac sim"}
    log = LogWriter(args.record, meta)
    fleet.tap = log.write
    return log


def _sweep(args: argparse.Namespace) -> int:
    bad = []
    progress = Progress(args.sweep, "sweep", enabled=not args.json)
    rows, cols = parse_zones(args.zones)
    for i in range(args.sweep):
        seed = args.seed + i
        plan = random_faults(np.random.default_rng([seed, 1]), args.agents, rows * cols, args.max_ticks)
        res = FleetSim(scenario(args, seed, plan)).run()
        s = res.summary
        if res.violations or not s["finished"]:
            bad.append({"seed": seed, "faults": str(plan), "violations": res.violations, "finished": s["finished"],
                        "replay": f"dirac sim --agents {args.agents} --jobs {args.jobs} --seed {seed} "
                                  f"--zones {args.zones} --max-ticks {args.max_ticks} --faults '{plan}'"})
        progress(i + 1, len(bad))
    progress.close()
    violated = sum(1 for b in bad if b["violations"])
    out = {"seeds": args.sweep, "violations": violated, "unfinished": len(bad) - violated, "failing": bad}
    if args.json:
        print(json.dumps(out, sort_keys=True))
    else:
        print(f"dirac sim --sweep: {args.sweep} seeds ran, {violated} with violations, "
              f"{len(bad) - violated} unfinished in {args.max_ticks} rounds")
        for b in bad:
            print(f"  seed {b['seed']}: {b}", file=sys.stdout)
    return 1 if violated else (UNFINISHED if bad else 0)
