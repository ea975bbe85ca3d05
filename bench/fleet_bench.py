"""The paper's experiment: the whole fleet protocol on the paper's 30x30 map.

Every cell of the grid robots x jobs runs the fleet simulator
(``dirac.sim.fleet.FleetSim``: every robot's node, the job controller and the
world over a simulated network, no faults) with load balancing on and off, on
the same seeded scenarios: 3x3 zones with a one-cell overlap, random distinct
start cells, jobs on distinct cells spread unevenly across the zones
(``job_spread="skewed"``: 60% in a hot zone, 25% in a warm one), all released
at once, each scenario built as ``dirac sim`` builds it (seed s: starts, then
jobs, from ``np.random.default_rng(s)``). Figures are averaged over the seeds.

Beside them stands a lower bound computed from the same scenario, no
congestion and instant coordination assumed (``batch_bound``): the optimal
assignment of the jobs to (robot, round) slots, with
``scipy.optimize.linear_sum_assignment``.

    .venv/bin/python bench/fleet_bench.py            # seeds 0-2, ~4 min
    .venv/bin/python bench/fleet_bench.py --quick    # seed 0 only
    .venv/bin/python bench/fleet_bench.py --robots 10,30 --jobs 50 --seeds 0-4

Writes bench/out/fleet.md (summary), fleet.json (every run's summary and every
scenario's bound) and fleet.png. Exit status 1 if any run had a collision or
another safety violation (a lost or duplicated job, a digest split, two
super-leaders in a term) or raised.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from common import (
    report_exception,
    DEFAULT_OUT,
    Progress,
    fmt,
    fmt_time,
    format_ranges,
    markdown_table,
    mean,
    parse_ranges,
    report_written,
    run_meta,
    warn,
    write_json,
    write_text,
)

from dirac.jobs_stream import random_jobs
from dirac.sim.fleet import FleetSim, Scenario, random_starts
from dirac.world.distance import Distances
from dirac.world.grid import Cell, Grid
from dirac.world.maps import load_paper_map
from dirac.world.zones import ZoneLayout

ROBOTS = (5, 10, 20, 30)
JOBS = (10, 30, 50)
SEEDS = "0-2"
QUICK_SEEDS = "0"
ZONES = (3, 3)
OVERLAP = 1
SPREAD = "skewed"
MAX_TICKS = 1500
SAFETY = ("collisions", "jobs_lost", "jobs_duplicated", "digest_splits", "two_supers_in_a_term")


# --------------------------------------------------------------------------- #
# The bound
# --------------------------------------------------------------------------- #


@dataclass(frozen=True)
class Bound:
    """Lower bounds of one scenario (one batch of jobs, all released at t=0).

    Robots move one cell per tick; ticks are numbered from 0 (tick 0 is the
    first move), so a robot that has made m moves stands where tick m-1 put it.
    A job's latency, as the simulator counts it, is (tick of its completion)
    - (tick at its publication) = done tick + 1, since the jobs are published
    before the first move (tick -1).

    Slot (r, k) is robot r's k-th job (k = 0, 1, ...). Any schedule serves
    job j in some slot (r, k), and then needs at least
    ``c(r, k, j) = max(d(r, j), dmin(r) + k)`` moves for it: d(r, j) by the
    triangle inequality (whatever r did before), and dmin(r) + k because r's
    first job is at least dmin(r) (its nearest job) away and each later job is
    on another cell, at least one move further. So

    * mean latency >= min over job->slot assignments of the mean of
      max(c, 1) (``linear_sum_assignment`` on a J x (N*J) matrix): this is the
      centralised min-sum assignment, in rounds when J > N;
    * makespan >= T* - 1, T* the smallest T for which every job has its own
      slot with c <= T (the bottleneck assignment over the same slots, by
      bisection on T with ``linear_sum_assignment`` as the feasibility test).

    Both ignore congestion, the protocol's own delays (elections, requests,
    leases, hand-offs between zones) and the priorities.
    """

    robots: int
    jobs: int
    seed: int
    makespan: float  # ticks (the summary's "makespan": tick of the last completion)
    mean_latency: float  # ticks (the summary's job latency)
    moves_makespan: int  # T*
    nearest_mean: float  # mean over jobs of the nearest robot's distance (a weaker latency bound)
    nearest_max: int  # max over jobs of the nearest robot's distance (a weaker makespan bound, in moves)
    # The plain one-job-per-robot min-sum assignment (N x J; only min(N, J) jobs
    # assigned): not a bound (a robot may serve two close jobs), for reference.
    one_round_mean: float
    one_round_max: int
    one_round_assigned: int


def distance_matrix(dist: Distances, starts: Sequence[Cell], cells: Sequence[Cell]) -> np.ndarray:
    """D[r, j]: shortest-path distance from robot r's start to job j's cell."""
    s = np.asarray(starts, dtype=np.int64)
    fields = [dist.field(c) for c in cells]
    cols = [np.frombuffer(f, dtype=np.dtype(f.typecode))[s] for f in fields]
    d = np.stack(cols, axis=1).astype(np.int64)
    if (d == dist.unreachable).all(axis=0).any():
        raise ValueError("a job is unreachable from every robot")
    return np.where(d == dist.unreachable, 10**9, d)


def batch_bound(d: np.ndarray, seed: int = 0) -> Bound:
    """The lower bounds of ``Bound`` for the distance matrix ``d`` (robots x jobs)."""
    from scipy.optimize import linear_sum_assignment

    n, j = d.shape
    dmin = d.min(axis=1)
    k = np.arange(j)
    # slots (r, k) as rows r*J + k: c = max(d[r, j], dmin[r] + k)
    slot = np.maximum(d[:, None, :], (dmin[:, None] + k[None, :])[:, :, None]).reshape(n * j, j)
    cost = slot.T  # jobs x slots
    lat = np.maximum(cost, 1)
    rows, cols = linear_sum_assignment(lat)
    mean_lat = float(lat[rows, cols].mean())

    values = np.unique(cost)
    lo, hi = 0, len(values) - 1  # the largest value is always feasible
    while lo < hi:
        mid = (lo + hi) // 2
        over = (cost > values[mid]).astype(np.int8)
        r_, c_ = linear_sum_assignment(over)
        if over[r_, c_].sum() == 0:
            hi = mid
        else:
            lo = mid + 1
    t_star = int(values[lo])

    near = d.min(axis=0)
    r1, c1 = linear_sum_assignment(d)
    one = d[r1, c1]
    return Bound(n, j, seed, float(max(t_star - 1, 0)), mean_lat, t_star, float(near.mean()),
                 int(near.max()), float(one.mean()), int(one.max()), len(one))


# --------------------------------------------------------------------------- #
# Runs
# --------------------------------------------------------------------------- #


@dataclass
class Record:
    robots: int
    jobs: int
    seed: int
    balance: bool
    status: str = "error"  # ok | unsafe | error
    finished: bool | None = None  # every job done before max_ticks
    ticks: int | None = None
    makespan: int | None = None  # the summary's: tick of the last completion (of the jobs done)
    mean_job_latency: float | None = None  # over the jobs done
    p95_job_latency: float | None = None
    messages_per_robot_per_tick: float | None = None
    bytes_per_robot_per_tick: float | None = None
    jobs_done: int | None = None
    jobs_published: int | None = None
    collisions: int | None = None
    violations: dict[str, int] = field(default_factory=dict)
    leader_changes: int | None = None
    wall_s: float | None = None
    digest: str | None = None
    error: str | None = None
    summary: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def makespan_censored(self) -> float | None:
        """Makespan, or the ticks run (a lower bound of it) when some job was never done."""
        if self.status == "error":
            return None
        return float(self.makespan if self.finished else self.ticks)


def scenario(grid: Grid, layout: ZoneLayout, robots: int, jobs: int, seed: int, balance: bool,
             max_ticks: int) -> Scenario:
    """As ``dirac sim --paper --agents N --jobs J --job-spread skewed --seed s`` builds it."""
    rng = np.random.default_rng(seed)
    starts = random_starts(grid, robots, rng)
    specs = random_jobs(grid, layout, jobs, rng, spread=SPREAD)
    return Scenario(grid, layout, starts, specs, seed=seed, balance=balance, max_ticks=max_ticks)


def run_one(sc: Scenario, robots: int, jobs: int, seed: int) -> Record:
    rec = Record(robots, jobs, seed, sc.balance)
    try:
        t0 = time.perf_counter()
        res = FleetSim(sc).run()
        rec.wall_s = time.perf_counter() - t0
        s = res.summary
        rec.summary = s
        for k in ("finished", "ticks", "makespan", "mean_job_latency", "p95_job_latency",
                  "messages_per_robot_per_tick", "bytes_per_robot_per_tick", "jobs_done",
                  "jobs_published", "collisions", "leader_changes", "digest"):
            setattr(rec, k, s[k])
        rec.violations = {k: s[k] for k in SAFETY if s.get(k)}
        rec.status = "unsafe" if rec.violations else "ok"
    except Exception as exc:  # noqa: BLE001 - a benchmark reports, it does not stop
        rec.error = report_exception(exc)
    return rec


def progress_note(rec: Record) -> str:
    if rec.status == "error":
        return f"ERROR {rec.error}"
    done = "finished" if rec.finished else f"NOT finished in {rec.ticks} ticks"
    unsafe = f" UNSAFE {rec.violations}" if rec.violations else ""
    return (f"{done}, makespan {rec.makespan}, {rec.jobs_done}/{rec.jobs_published} jobs, "
            f"mean latency {fmt(rec.mean_job_latency, 1)}, {rec.wall_s:.1f} s{unsafe}")


# --------------------------------------------------------------------------- #
# Cells and tables
# --------------------------------------------------------------------------- #


@dataclass(frozen=True)
class Side:
    """One balance setting of one (robots, jobs) cell, over its seeds."""

    runs: int
    errors: int
    unfinished: int
    makespan: float | None  # mean of makespan_censored
    mean_latency: float | None  # mean over seeds of the mean over done jobs
    p95_latency: float | None
    ticks: float | None
    msgs: float | None
    bytes: float | None
    done: int
    published: int
    collisions: int
    unsafe: int

    def makespan_cell(self) -> str:
        """'123.4', or '>=1500.0' when a seed did not finish (its makespan is censored)."""
        return ("≥" if self.unfinished else "") + fmt(self.makespan, 1)


def side(records: Sequence[Record]) -> Side:
    ok = [r for r in records if r.status != "error"]
    return Side(
        len(records), len(records) - len(ok), sum(1 for r in ok if not r.finished),
        mean(r.makespan_censored for r in ok), mean(r.mean_job_latency for r in ok),
        mean(r.p95_job_latency for r in ok), mean(r.ticks for r in ok),
        mean(r.messages_per_robot_per_tick for r in ok), mean(r.bytes_per_robot_per_tick for r in ok),
        sum(r.jobs_done or 0 for r in ok), sum(r.jobs_published or 0 for r in ok),
        sum(r.collisions or 0 for r in ok), sum(1 for r in ok if r.violations),
    )


@dataclass(frozen=True)
class Entry:
    robots: int
    jobs: int
    on: Side
    off: Side
    bound_makespan: float | None
    bound_latency: float | None


def ratio(a: float | None, b: float | None) -> float | None:
    return a / b if a is not None and b else None


HEADERS = ["robots", "jobs", "makespan on", "off", "off/on", "bound", "on/bound",
           "mean lat on", "off", "bound", "on/bound", "p95 lat on", "off", "ticks on", "off",
           "msg/robot/tick on", "off", "done on", "off", "collisions"]


def cell_row(c: Entry) -> list[Any]:
    on, off = c.on, c.off
    r = ratio(off.makespan, on.makespan)
    # off censored: the true ratio is at least this; on censored: it is unknown
    r_txt = fmt(r, 2) if r is None else (
        ("≥" if off.unfinished and not on.unfinished else "~" if on.unfinished else "") + fmt(r, 2))
    lat_mark = lambda s: "*" if s.done < s.published else ""
    coll = on.collisions + off.collisions
    unsafe = on.unsafe + off.unsafe
    coll_txt = str(coll) if not unsafe or coll else f"0 ({unsafe} unsafe)"
    if on.errors or off.errors:
        coll_txt += f" ({on.errors + off.errors} errors)"
    return [c.robots, c.jobs, on.makespan_cell(), off.makespan_cell(), r_txt, fmt(c.bound_makespan, 1),
            ("≥" if on.unfinished and on.makespan is not None else "") + fmt(ratio(on.makespan, c.bound_makespan), 2),
            fmt(on.mean_latency, 1) + lat_mark(on), fmt(off.mean_latency, 1) + lat_mark(off),
            fmt(c.bound_latency, 1), fmt(ratio(on.mean_latency, c.bound_latency), 2),
            fmt(on.p95_latency, 1) + lat_mark(on), fmt(off.p95_latency, 1) + lat_mark(off),
            fmt(on.ticks, 0), fmt(off.ticks, 0), fmt(on.msgs, 2), fmt(off.msgs, 2),
            f"{on.done}/{on.published}", f"{off.done}/{off.published}", coll_txt]


def print_row_line(values: Sequence[Any], widths: Sequence[int]) -> None:
    cells = [("–" if v is None else str(v)).rjust(w) for v, w in zip(values, widths)]
    print("| " + " | ".join(cells) + " |", flush=True)


def build_cells(records: Sequence[Record], bounds: Sequence[Bound], robots: Sequence[int],
                jobs: Sequence[int]) -> list[Entry]:
    out = []
    for n in robots:
        for j in jobs:
            mine = [r for r in records if r.robots == n and r.jobs == j]
            if not mine:
                continue
            bs = [b for b in bounds if b.robots == n and b.jobs == j]
            out.append(Entry(n, j, side([r for r in mine if r.balance]), side([r for r in mine if not r.balance]),
                             mean(b.makespan for b in bs), mean(b.mean_latency for b in bs)))
    return out


def report(meta: dict[str, Any], seeds: Sequence[int], max_ticks: int, quick: bool, cells: Sequence[Entry],
           records: Sequence[Record], wall_s: float) -> str:
    unfinished = [r for r in records if r.status != "error" and not r.finished]
    walls = [r.wall_s for r in records if r.wall_s is not None]
    lines = [
        "# Fleet benchmark: the paper's experiment (30x30 map, 3x3 zones)", "",
        (f"seeds {format_ranges(seeds)} ({len(seeds)} per cell){', --quick' if quick else ''}; "
        f"git {meta['git']}, {meta['date']}, Python {meta['python']}, {meta['machine']}; "
        f"{len(records)} runs in {wall_s:.0f} s wall (median run {fmt_time(float(np.median(walls)) if walls else None)} s)."),
        "",
        (f"Setup: `load_paper_map()`, ZoneLayout 3x3 with overlap {OVERLAP}; per seed s, "
        "`rng = np.random.default_rng(s)`, `random_starts(grid, N, rng)` then "
        f"`random_jobs(grid, layout, J, rng, spread=\"{SPREAD}\")` (60% of the jobs in a hot zone, 25% in a "
        "warm one, all released at t=0, so each enters its zone's state at round 5, the release round "
        "`controller.release_tick(0)`, whatever the timing: our makespans and latencies include those "
        "5 rounds, the bounds below do not), as `dirac sim` builds them; the same scenario runs with "
        f"`Scenario(balance=True)` (on) and `balance=False` (off); max_ticks {max_ticks}, no faults, "
        "the simulator's default shortcuts (decode once per publication, one shared planner)."),
        "",
        ("Columns (means over the seeds): makespan = tick of the last completion (ticks numbered from 0, "
        "the first move is tick 0); `≥`: at least one seed left jobs undone at max_ticks, its makespan "
        "counted as the ticks it ran (a lower bound), so the mean is a lower bound too and the off/on "
        "ratio (`≥`) as well; `~`: balance on itself did not finish, the ratio is only indicative. "
        "Latency = completion tick - publication tick (publication precedes tick 0, so latency = done "
        "tick + 1), mean and p95 over the jobs done; `*`: some jobs were never done and are not in it. "
        "msg/robot/tick = publications (all channels, the start-up elections included) / (robots x ticks). "
        "done = jobs done / published, summed over the seeds. collisions: the world's count, summed; must "
        "be 0."),
        "",
        markdown_table(HEADERS, [cell_row(c) for c in cells]),
        "",
        "## The bound",
        "",
        ("A lower bound per scenario, averaged over the seeds like our figures, from "
        "`Distances(grid).field(job_cell)[robot_start]` (BFS distance d(r, j) from each robot's start to "
        "each job) and `scipy.optimize.linear_sum_assignment`; it assumes no congestion and instant "
        "coordination. With J > N a robot must serve several jobs, so the assignment is to slots "
        "(robot r, round k): any schedule's k-th job of robot r (k from 0) costs at least "
        "c = max(d(r, j), dmin(r) + k) moves, d(r, j) by the triangle inequality and dmin(r) + k because "
        "r's first job is at least its nearest job's distance away and every later one is on another cell, "
        "one move further at least (with J <= N this reduces, whenever one job per robot is optimal, to the "
        "plain min-sum assignment of jobs to robots)."),
        "",
        ("- latency bound: the min-sum assignment of jobs to slots, mean of max(c, 1) "
        "(latency = done tick + 1 >= moves, and >= 1);"),
        ("- makespan bound: T* - 1, T* the smallest T such that every job gets its own slot with c <= T "
        "(bottleneck assignment over the same slots, bisection with linear_sum_assignment as the "
        "feasibility test); the last job needs T* moves, done at tick T* - 1 at the earliest."),
        "",
        ("Not used as a bound: the plain one-job-per-robot min-sum assignment's max (a robot may serve two "
        "neighbouring jobs sooner than a second robot reaches one); it is in fleet.json "
        "(`one_round_*`) for reference, with the weaker nearest-robot bounds (`nearest_*`)."),
        "",
        "## Notes",
        "",
    ]
    notes = []
    if unfinished:
        offs = sum(1 for r in unfinished if not r.balance)
        notes.append(f"{len(unfinished)} of {len(records)} runs left jobs undone at max_ticks "
                     f"({offs} with balance off, {len(unfinished) - offs} with it on). Without balancing, "
                     "robots stay in the zones they start in, so jobs in a zone no robot starts in wait "
                     "for ever: " + ", ".join(
                         f"N={r.robots} J={r.jobs} seed {r.seed} {'on' if r.balance else 'off'} "
                         f"{r.jobs_done}/{r.jobs_published}" for r in unfinished[:12])
                     + (" ..." if len(unfinished) > 12 else ""))
    both = [c for c in cells if c.on.runs and c.off.runs and not c.on.unfinished and not c.off.unfinished]
    if both:
        rs = [ratio(c.off.makespan, c.on.makespan) for c in both]
        notes.append(f"where both settings finished every seed ({len(both)} of {len(cells)} cells), makespan "
                     f"off/on ranges {min(rs):.2f}-{max(rs):.2f}: "
                     + ", ".join(f"N={c.robots} J={c.jobs} {ratio(c.off.makespan, c.on.makespan):.2f}"
                                 for c in both))
    bad = [r for r in records if r.status != "ok"]
    if bad:
        notes.append("FAILED runs: " + "; ".join(
            f"N={r.robots} J={r.jobs} seed {r.seed} balance {r.balance}: {r.error or r.violations}" for r in bad))
    lines += [f"- {n}" for n in notes or ["none"]]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- #
# Plot
# --------------------------------------------------------------------------- #


def plot(path: Path, cells: Sequence[Entry], jobs: Sequence[int], max_ticks: int, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    palette = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    fig, ax = plt.subplots(1, 1, figsize=(11, 6))
    for i, j in enumerate(jobs):
        mine = sorted((c for c in cells if c.jobs == j), key=lambda c: c.robots)
        if not mine:
            continue
        color = palette[i % len(palette)]
        xs = [c.robots for c in mine]
        for label, pick_side, style, marker in (("balance on", lambda c: c.on, "-", "o"),
                                                ("balance off", lambda c: c.off, ":", "s")):
            ys = [pick_side(c).makespan for c in mine]
            ax.plot(xs, [y if y is not None else math.nan for y in ys], linestyle=style, color=color,
                    marker=marker, label=f"{j} jobs, {label}")
            cens = [(x, pick_side(c).makespan) for x, c in zip(xs, mine) if pick_side(c).unfinished]
            if cens:
                ax.scatter([x for x, _ in cens], [y for _, y in cens], s=140, facecolors="none",
                           edgecolors="red", zorder=5)
        ax.plot(xs, [c.bound_makespan for c in mine], linestyle="--", linewidth=1.0, color=color,
                label=f"{j} jobs, lower bound")
    ax.scatter([], [], s=140, facecolors="none", edgecolors="red",
               label=f"some seed unfinished at {max_ticks} ticks (censored: a lower bound)")
    ax.set_yscale("log")
    ax.set_xlabel("robots")
    ax.set_ylabel("makespan (ticks, mean over seeds; log scale)")
    ax.set_xticks(sorted({c.robots for c in cells}))
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------- #
# Command line
# --------------------------------------------------------------------------- #


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help=f"seeds {QUICK_SEEDS} only")
    ap.add_argument("--robots", default=",".join(map(str, ROBOTS)), help="comma-separated fleet sizes")
    ap.add_argument("--jobs", default=",".join(map(str, JOBS)), help="comma-separated job counts")
    ap.add_argument("--seeds", help=f"seeds, e.g. 0-2 (default {SEEDS}, {QUICK_SEEDS} with --quick)")
    ap.add_argument("--max-ticks", type=int, default=MAX_TICKS)
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output dir (default {DEFAULT_OUT})")
    args = ap.parse_args(argv)
    try:
        args.robot_list = parse_ranges(args.robots)
        args.job_list = parse_ranges(args.jobs)
        args.seed_list = parse_ranges(args.seeds or (QUICK_SEEDS if args.quick else SEEDS))
    except ValueError as exc:
        ap.error(str(exc))
    if args.max_ticks < 1:
        ap.error("--max-ticks must be at least 1")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    started = time.perf_counter()
    meta = run_meta(sys.argv if argv is None else ["fleet_bench.py", *argv])
    grid = load_paper_map()
    layout = ZoneLayout(grid.height, grid.width, *ZONES, OVERLAP)
    dist = Distances(grid)
    robots, jobs, seeds = args.robot_list, args.job_list, args.seed_list
    progress = Progress(len(robots) * len(jobs) * len(seeds) * 2)
    records: list[Record] = []
    bounds: list[Bound] = []
    widths = [max(len(h), 7) for h in HEADERS]
    print(f"fleet benchmark: paper 30x30 map, {ZONES[0]}x{ZONES[1]} zones, overlap {OVERLAP}, jobs {SPREAD}, "
          f"seeds {format_ranges(seeds)}, max_ticks {args.max_ticks} (means over seeds)", flush=True)
    print_row_line(HEADERS, widths)
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|", flush=True)
    for n in robots:
        for j in jobs:
            for seed in seeds:
                sc_on = scenario(grid, layout, n, j, seed, True, args.max_ticks)
                try:
                    d = distance_matrix(dist, sc_on.starts, [s.cell for s in sc_on.jobs])
                    bounds.append(batch_bound(d, seed))
                except Exception as exc:  # noqa: BLE001 - the runs still go on
                    warn(f"N={n} J={j} seed {seed}: bound failed: {exc!r}")
                for balance in (True, False):
                    sc = sc_on if balance else scenario(grid, layout, n, j, seed, False, args.max_ticks)
                    progress.start(f"N={n} J={j} seed {seed} balance {'on' if balance else 'off'}")
                    rec = run_one(sc, n, j, seed)
                    progress.done(progress_note(rec))
                    records.append(rec)
            for c in build_cells(records, bounds, [n], [j]):
                print_row_line(cell_row(c), widths)
    wall = time.perf_counter() - started
    cells = build_cells(records, bounds, robots, jobs)
    summary = report(meta, seeds, args.max_ticks, args.quick, cells, records, wall)
    print()
    print(summary, flush=True)
    out = args.out
    md, js, png = out / "fleet.md", out / "fleet.json", out / "fleet.png"
    write_text(md, summary)
    write_json(js, {
        "benchmark": "fleet", "meta": meta, "wall_s": wall,
        "settings": {"quick": args.quick, "robots": robots, "jobs": jobs, "seeds": seeds,
                     "zones": list(ZONES), "overlap": OVERLAP, "job_spread": SPREAD,
                     "max_ticks": args.max_ticks, "faults": "none"},
        "cells": [{"robots": c.robots, "jobs": c.jobs, "balance_on": asdict(c.on), "balance_off": asdict(c.off),
                   "bound_makespan": c.bound_makespan, "bound_mean_latency": c.bound_latency} for c in cells],
        "bounds": [asdict(b) for b in bounds],
        "records": [asdict(r) for r in records],
    })
    written = [md, js]
    try:
        plot(png, cells, jobs, args.max_ticks,
             "DiRAC fleet on the paper's 30x30 map: makespan vs robots\n(solid: balance on, dotted: off, "
             "dashed: lower bound)")
        written.append(png)
    except Exception as exc:  # noqa: BLE001 - the tables are written anyway
        warn(f"plot failed: {exc!r}")
    return report_written(written, f"fleet benchmark: {len(records)} runs, {wall:.0f} s wall", records, js)


if __name__ == "__main__":
    sys.exit(main())
