"""Lifelong MAPF benchmark on the League of Robot Runners (LoRR) warehouses.

Each row is a LoRR problem: robot i starts on task i and takes the next task
in file order whenever it finishes one (``dirac.lifelong.run``). Every named
configuration runs a fixed number of steps; the trajectory is judged by the
independent validator (a run with any violation is INVALID) and the errands
are re-counted from the trajectory, independently of the runner's own count.
The summary puts errands/step and ms/step beside three reference figures:
the Python PIBT peer (``<data>/peers/lifelong-pibt.csv``, greedy/wrap rows,
which hand out tasks in our order), the congestion-free bound computed in the
same run (robots / mean BFS distance per errand, see ``congestion_free_bound``),
and, for warehouse_large, the published best (PUBLISHED_BEST).

    .venv/bin/python bench/lifelong_bench.py           # ~15 min: warehouse_large 2000 steps
    .venv/bin/python bench/lifelong_bench.py --quick   # ~5 min: 500 steps, no warehouse_small 800
    .venv/bin/python bench/lifelong_bench.py --rows small-100,small-200 --configs "dirac 1x1"

Writes bench/out/lifelong.md (summary), lifelong.json (raw per-run records:
per-step errand counts and step times, setup, digest, validator counts) and
lifelong.png. Exit status 1 if any run was invalid or raised.
"""

from __future__ import annotations

import argparse
import csv
import math
import random
import statistics
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from common import (
    report_exception,
    pick,
    DEFAULT_DATA, DEFAULT_OUT, BarPanel, LinePanel, Progress, fmt, fmt_time, markdown_table,
    run_meta, warn, write_json, write_png, write_text,
)
from dirac import lifelong
from dirac.planning.decision import PlannerConfig
from dirac.world.distance import Distances
from dirac.world.lorr import LorrProblem, read_problem
from dirac.world.zones import ZoneLayout
from sim_backend.validator import validate

# Named planner configurations. "zones" is (rows, cols) and "overlap" (default 1)
# the band width of the ZoneLayout; every other key overrides
# PlannerConfig.lifelong(). pibt-plain is the ablation: no one-way guidance.
CONFIGS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("dirac 1x1", dict(zones=(1, 1))),
    ("dirac 3x3", dict(zones=(3, 3), overlap=1)),
    ("pibt-plain 1x1", dict(zones=(1, 1), one_way=0.0)),
)

# Best published throughput on LoRR 2023 main round warehouse_large (MR23-I-10,
# 10,000 robots), errands/step: centralised C++ planners with the rotate/forward
# action model and up to 1 s of planning per step (figure given with this
# benchmark's specification; not re-derived here). LoRR scores the tasks done
# within the instance's simulation time (5000 steps for I-10 in
# 2023-main-round/simulation_time.json), so it is an average over a longer
# horizon than our 2000 steps.
PUBLISHED_BEST = 38.9

SEED = 0
BOUND_SAMPLE = 2000  # tasks sampled for the congestion-free bound
PROGRESS_EVERY_S = 20.0  # seconds between progress lines during a run
PEER_FILE = "lifelong-pibt.csv"
PEER_ASSIGN = "greedy/wrap"  # the peer's task order that matches ours
PEER_LABEL = "PIBT peer (pypibt)"
LORR_DIR = ("mapf", "lorr")


@dataclass(frozen=True)
class Row:
    """One LoRR problem, how long to run it and which configurations."""

    tag: str
    label: str
    json: str  # relative to <data>/mapf/lorr
    peer: str  # the peer CSV's label
    steps: int
    quick_steps: int | None  # None: skipped with --quick
    large: bool = False
    configs: tuple[str, ...] | None = None  # None: all
    windows: tuple[int, ...] = ()  # also report errands/step over the first k steps

    def steps_for(self, quick: bool) -> int | None:
        return self.quick_steps if quick else self.steps


SMALL = "2023-example/warehouse.domain/EI23-warehouse_small_{n}.json"
ROWS: tuple[Row, ...] = (
    *(Row(f"small-{n}", f"warehouse_small {n}", SMALL.format(n=n), f"EI23-warehouse_small_{n}",
          1000, 1000 if n != 800 else None) for n in (100, 200, 400, 800)),
    Row("large", "warehouse_large 10000", "2023-main-round/warehouse.domain/MR23-I-10.json",
        "MR23-I-10-warehouse_large", 2000, 500, large=True,
        configs=("dirac 1x1", "dirac 3x3"), windows=(500, 2000)),
)


# --------------------------------------------------------------------------- #
# Reference figures
# --------------------------------------------------------------------------- #


@dataclass(frozen=True)
class PeerRow:
    label: str
    agents: int
    steps: int
    stop: str
    errands: int
    errands_per_step: float
    plan_ms_median: float | None
    loop_ms_median: float | None
    setup_s: float | None
    conflicts: int  # vertex + swap + illegal moves, as the peer's own check counted


def load_peer(path: Path, assign: str = PEER_ASSIGN) -> dict[str, PeerRow]:
    """The peer CSV's ``assign`` rows keyed by label; a repeated (label, assign) is an error."""
    if not path.is_file():
        warn(f"peer results {path} absent: the PIBT peer columns stay empty")
        return {}

    def num(row: Mapping[str, str], key: str) -> float | None:
        return float(row[key]) if row.get(key) not in (None, "") else None

    out: dict[str, PeerRow] = {}
    seen: set[tuple[str, str]] = set()
    with path.open(newline="") as f:
        for row in csv.DictReader(f):
            key = (row["label"].strip(), row["assign"].strip())
            if key in seen:
                raise ValueError(f"{path}: (label, assign) {key} appears twice")
            seen.add(key)
            if key[1] != assign:
                continue
            out[key[0]] = PeerRow(
                key[0], int(row["agents"]), int(row["steps"]), row["stop"].strip(),
                int(row["errands_completed"]), float(row["errands_per_step"]),
                num(row, "plan_ms_median"), num(row, "loop_ms_median"), num(row, "setup_s"),
                sum(int(row[k] or 0) for k in ("vertex_conflicts", "swap_conflicts", "illegal_moves")),
            )
    return out


@dataclass(frozen=True)
class Bound:
    """The congestion-free bound: robots / mean BFS distance per errand."""

    robots: int
    sample: int  # tasks sampled
    of_tasks: int  # tasks in the file
    seed: int
    mean_dist: float  # steps per errand
    stderr_dist: float
    unreachable: int  # sampled tasks dropped (an errand unreachable)
    zero_legs: int  # legs of length 0, counted as 1 step (an errand takes at least one tick)
    fields: int  # BFS fields computed
    seconds: float
    # errands/step over steps 1..W if no robot were ever in another's way, the
    # start-up transient included (every robot starts a whole leg from its first
    # errand): a seeded simulation of N robots taking sampled tasks in a row
    windows: dict[str, float] = field(default_factory=dict)
    curve: list[int] = field(default_factory=list, repr=False)  # same simulation: errands by step 1, 2, ...

    @property
    def errands_per_step(self) -> float:
        return self.robots / self.mean_dist

    @property
    def range95(self) -> tuple[float, float]:
        lo, hi = self.mean_dist - 1.96 * self.stderr_dist, self.mean_dist + 1.96 * self.stderr_dist
        return self.robots / hi, (self.robots / lo if lo > 0 else math.inf)

    def describe(self) -> str:
        lo, hi = self.range95
        return (
            f"{self.robots} robots / {self.mean_dist:.2f} steps per errand = "
            f"{self.errands_per_step:.2f} errands/step (95% range {lo:.2f}-{hi:.2f}); "
            f"mean over {self.sample} of {self.of_tasks} tasks sampled with seed {self.seed}: "
            f"task k's legs are last errand of task k-N (robot k's start for k < N) -> first "
            f"errand -> its next errands, BFS distances summed and divided by its errand count; "
            f"{self.zero_legs} zero-length legs counted as 1 step, {self.unreachable} tasks "
            f"unreachable and dropped; {self.fields} BFS fields, {self.seconds:.1f} s"
            + ("; with the start-up transient (simulated): "
               + ", ".join(f"{v:.2f} over steps 1-{w}" for w, v in self.windows.items())
               if self.windows else "")
        )


def congestion_free_bound(problem: LorrProblem, sample: int, seed: int, windows: Sequence[int] = ()) -> Bound:
    """Throughput if no robot were ever in another's way.

    Each robot needs, per errand, at least the BFS distance from where it
    stands to the errand. The robot that takes task k most likely finished
    task k-N last (N robots, tasks handed out in file order), so task k costs
    dist(last errand of task k-N, its first errand) plus the distances between
    its consecutive errands; divided by its errand count, averaged over a
    seeded sample of tasks, it is the mean distance d per errand, and N / d
    errands/step the bound. A zero-length leg still costs a tick (an errand is
    ticked off after a move), so legs count at least 1.

    N / d is a steady-state rate. For each window W in ``windows`` the same
    sample also gives the congestion-free rate over steps 1..W: N simulated
    robots each draw sampled tasks one after another (seeded per robot), and the errands
    whose legs add up to at most W are counted (``curve``: the cumulative count
    by step, up to the largest window).
    """
    t0 = time.perf_counter()
    dist = Distances(problem.grid)
    tasks, starts, n = problem.tasks, problem.starts, len(problem.starts)
    ks = sorted(random.Random(seed).sample(range(len(tasks)), min(sample, len(tasks))))
    per_errand: list[float] = []
    task_legs: list[list[int]] = []
    unreachable = zero = 0
    for k in ks:
        here = starts[k] if k < n else tasks[k - n][-1]
        legs: list[int] = []
        for e in tasks[k]:
            d = dist.dist(here, e)
            if d == dist.unreachable:
                break
            zero += d == 0
            legs.append(max(d, 1))
            here = e
        if len(legs) < len(tasks[k]):
            unreachable += 1
            continue
        per_errand.append(sum(legs) / len(legs))
        task_legs.append(legs)
    if not per_errand:
        raise ValueError(f"{problem.path}: no sampled task is reachable")
    m = statistics.fmean(per_errand)
    se = statistics.stdev(per_errand) / math.sqrt(len(per_errand)) if len(per_errand) > 1 else 0.0
    horizon = max(windows, default=0)
    at = [0] * (horizon + 1)  # errands completed at step t
    for i in range(n):
        sim = random.Random(seed * 1_000_003 + i + 1)  # per robot: a window's figure ignores the horizon
        t = 0
        while t <= horizon:
            for leg in sim.choice(task_legs):
                t += leg
                if t <= horizon:
                    at[t] += 1
    curve = np.cumsum(at[1:]).tolist() if horizon else []
    rates = {str(w): curve[w - 1] / w for w in windows}
    return Bound(n, len(ks), len(tasks), seed, m, se, unreachable, zero, dist.computed,
                 time.perf_counter() - t0, rates, curve)


# --------------------------------------------------------------------------- #
# Running and judging
# --------------------------------------------------------------------------- #


@dataclass
class Record:
    """One configuration on one row. ``status``: valid | invalid | error."""

    row: str
    config: str
    options: dict[str, Any]
    agents: int
    steps: int
    seed: int
    status: str
    valid: bool | None = None  # the validator's verdict alone
    violations: dict[str, int] = field(default_factory=dict)
    collisions: int | None = None
    errands: int | None = None
    tasks: int | None = None
    errands_per_step: float | None = None
    windows: dict[str, float] = field(default_factory=dict)  # "500" -> errands/step over steps 1-500
    recount_ok: bool | None = None  # trajectory starts on the starts, has steps+1 configurations, and
    # the errands re-counted from it alone match per_step
    recount_errands: int | None = None
    ms_step_median: float | None = None  # steps 2..T (step 1 is inseparable from the setup)
    ms_step_mean: float | None = None
    ms_step_p95: float | None = None
    ms_step_max: float | None = None
    setup_s: float | None = None
    finish_s: float | None = None  # after the last step until run() returned (digest)
    wall_s: float | None = None  # the whole run() call
    validate_s: float | None = None
    digest: str | None = None
    error: str | None = None
    per_step: list[int] = field(default_factory=list, repr=False)
    step_ms: list[float] = field(default_factory=list, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "valid"


class StepClock:
    """The run() progress callback: a timestamp per step, a line on stderr now and then."""

    def __init__(self, steps: int, every_s: float = PROGRESS_EVERY_S) -> None:
        self.steps = steps
        self.every_s = every_s
        self.stamps: list[float] = []
        self.started = time.perf_counter()
        self.last_print = self.started
        self.printed = False

    def __call__(self, step: int, errands: int) -> None:
        now = time.perf_counter()
        self.stamps.append(now)
        if now - self.last_print < self.every_s or step == self.steps:
            return
        self.last_print = now
        head = "" if self.printed else "\n"
        self.printed = True
        if len(self.stamps) < 2:
            print(f"{head}    set up and step 1 done after {now - self.started:.1f} s",
                  file=sys.stderr, flush=True)
            return
        ms = (now - self.stamps[0]) / (len(self.stamps) - 1) * 1000
        print(f"{head}    step {step}/{self.steps}: {errands} errands ({errands / step:.2f}/step), "
              f"{ms:.0f} ms/step, eta {ms * (self.steps - step) / 1000:.0f} s", file=sys.stderr, flush=True)


def recount(configs: Sequence[Sequence[int]], starts: Sequence[int], tasks: Sequence[Sequence[int]],
            steps: int) -> list[int]:
    """Errands completed per step, replayed from the trajectory alone.

    Robot i starts on task i; at every step t >= 1 a robot standing on its
    current errand ticks it off (one per step) and, after the last errand of a
    task, takes the next task in file order (robots in id order, as run()).
    """
    n = len(starts)
    arr = np.asarray(configs, dtype=np.int64)
    task_of = list(range(n))
    errand_of = [0] * n
    nxt = n
    goals = np.array([tasks[i][0] if i < len(tasks) else -1 for i in range(n)], dtype=np.int64)
    counts: list[int] = []
    for t in range(1, min(steps, arr.shape[0] - 1) + 1):
        hits = np.flatnonzero(arr[t] == goals)
        for i in hits.tolist():
            errand_of[i] += 1
            if errand_of[i] == len(tasks[task_of[i]]):
                task_of[i], errand_of[i] = nxt, 0
                nxt += 1
            goals[i] = tasks[task_of[i]][errand_of[i]] if task_of[i] < len(tasks) else -1
        counts.append(len(hits))
    return counts


def run_one(problem: LorrProblem, row: Row, name: str, options: Mapping[str, Any], steps: int,
            seed: int, clock: StepClock) -> Record:
    """One lifelong run, judged; an exception becomes an 'error' record (the benchmark goes on)."""
    opts = dict(options)
    zr, zc = opts.pop("zones", (1, 1))
    overlap = opts.pop("overlap", 1)
    rec = Record(row.tag, name, dict(options), len(problem.starts), steps, seed, "error")
    try:
        config = PlannerConfig.lifelong(seed=seed, **opts)
        grid = problem.grid
        layout = ZoneLayout(grid.height, grid.width, zr, zc, overlap)
        t0 = time.perf_counter()
        result = lifelong.run(grid, problem.starts, iter(problem.tasks), layout, steps, config, clock)
        t_end = time.perf_counter()
        stamps = clock.stamps
        gaps = [(b - a) * 1000 for a, b in zip(stamps, stamps[1:])]
        med = statistics.median(gaps) if gaps else None
        rec.wall_s = t_end - t0
        rec.setup_s = (stamps[0] - t0) - (med or 0) / 1000 if stamps else None
        rec.finish_s = t_end - stamps[-1] if stamps else None
        if gaps:
            srt = sorted(gaps)
            rec.ms_step_median, rec.ms_step_mean = med, statistics.fmean(gaps)
            rec.ms_step_p95, rec.ms_step_max = srt[min(len(srt) - 1, int(0.95 * len(srt)))], srt[-1]
        rec.step_ms = [round(g, 3) for g in gaps]
        rec.errands, rec.tasks, rec.per_step = result.errands, result.tasks, list(result.per_step)
        rec.errands_per_step = result.errands_per_step
        wins = sorted({w for w in row.windows if w <= steps} | ({steps} if row.windows else set()))
        rec.windows = {str(w): result.errands_per_step_over(w) for w in wins}
        rec.digest = result.digest
        t1 = time.perf_counter()
        report = validate(grid.free, result.configs, forbid_rotations=True)
        rec.validate_s = time.perf_counter() - t1
        rec.valid = report.ok
        rec.violations = {k: v for k, v in report.counts.items() if v}
        rec.collisions = report.collisions
        replayed = recount(result.configs, problem.starts, problem.tasks, steps)
        rec.recount_errands = sum(replayed)
        rec.recount_ok = (replayed == rec.per_step and len(result.configs) == steps + 1
                          and list(result.configs[0]) == list(problem.starts))
        rec.status = "valid" if report.ok and rec.recount_ok else "invalid"
        del result
    except Exception as exc:  # noqa: BLE001 - a benchmark reports, it does not stop
        rec.error = report_exception(exc)
    return rec


def progress_note(rec: Record) -> str:
    if rec.status == "error":
        return f"ERROR {rec.error}"
    core = (f"{rec.errands} errands, {fmt(rec.errands_per_step, 2)}/step, "
            f"{fmt(rec.ms_step_median, 1)} ms/step, setup {fmt_time(rec.setup_s)} s")
    if rec.status == "invalid":
        why = [f"violations {rec.violations}"] if rec.violations else []
        if not rec.recount_ok:
            why.append(f"errand recount {rec.recount_errands} != {rec.errands}")
        return f"INVALID ({'; '.join(why)}), {core}"
    return f"valid, {core}"


# --------------------------------------------------------------------------- #
# Summaries
# --------------------------------------------------------------------------- #


def ratio(a: float | None, b: float | None) -> float | None:
    return a / b if a is not None and b else None


def valid_cell(rec: Record) -> str:
    if rec.status == "error":
        return "ERROR"
    if rec.status == "invalid":
        return f"INVALID ({rec.collisions} coll.)" if rec.violations else "INVALID (recount)"
    return "yes"


def small_table(rows: Sequence[Row], records: Sequence[Record], configs: Sequence[str],
                peers: Mapping[str, PeerRow], bounds: Mapping[str, Bound]) -> str:
    headers = ["robots", "solver", "steps", "errands", "errands/step", "ms/step med", "ms/step mean",
               "setup s", "valid", "x PIBT", "x bound"]
    body: list[list[Any]] = []
    for row in rows:
        mine = {r.config: r for r in records if r.row == row.tag}
        peer, bound = peers.get(row.peer), bounds.get(row.tag)
        if not mine:
            continue
        n = next(iter(mine.values())).agents
        for c in configs:
            r = mine.get(c)
            if r is None:
                continue
            eps = r.errands_per_step if r.status != "error" else None
            body.append([n, c, r.steps, r.errands, fmt(eps, 3), fmt(r.ms_step_median, 2),
                         fmt(r.ms_step_mean, 2), fmt_time(r.setup_s), valid_cell(r),
                         fmt(ratio(eps, peer.errands_per_step if peer else None), 2),
                         fmt(ratio(eps, bound.errands_per_step if bound else None), 3)])
        if peer:
            body.append([n, f"{PEER_LABEL}, plan ms", peer.steps, peer.errands, fmt(peer.errands_per_step, 3),
                         fmt(peer.plan_ms_median, 2), None, fmt_time(peer.setup_s),
                         "yes" if peer.conflicts == 0 else f"{peer.conflicts} conflicts", "1.00",
                         fmt(ratio(peer.errands_per_step, bound.errands_per_step if bound else None), 3)])
        if bound:
            body.append([n, "congestion-free bound", None, None, fmt(bound.errands_per_step, 3),
                         None, None, None, None, None, "1.000"])
    return markdown_table(headers, body)


def ablation_table(rows: Sequence[Row], records: Sequence[Record]) -> str | None:
    """What the one-way guidance buys: dirac 1x1 against pibt-plain 1x1."""
    body = []
    for row in rows:
        mine = {r.config: r for r in records if r.row == row.tag and r.status != "error"}
        a, b = mine.get("dirac 1x1"), mine.get("pibt-plain 1x1")
        if a and b:
            body.append([row.label, fmt(a.errands_per_step, 3), fmt(b.errands_per_step, 3),
                         fmt(ratio(a.errands_per_step, b.errands_per_step), 3),
                         fmt(a.ms_step_median, 2), fmt(b.ms_step_median, 2)])
    if not body:
        return None
    return markdown_table(["row", "dirac 1x1 errands/step", "pibt-plain 1x1", "x (guidance gain)",
                           "dirac ms/step", "plain ms/step"], body)


def row_windows(row: Row, records: Sequence[Record]) -> list[int]:
    """The row's windows, plus the length of any run that stopped short of or between them."""
    return sorted(set(row.windows) | {r.steps for r in records if r.row == row.tag})


def large_table(row: Row, records: Sequence[Record], configs: Sequence[str], peer: PeerRow | None,
                bound: Bound | None) -> str:
    wins = row_windows(row, records)
    headers = ["solver", "steps", "errands"] + [f"errands/step 1-{w}" for w in wins] + [
        "ms/step med", "ms/step mean", "setup s", "valid", "x PIBT", "x bound", f"x {PUBLISHED_BEST}"]
    body: list[list[Any]] = []
    for c in configs:
        r = next((x for x in records if x.row == row.tag and x.config == c), None)
        if r is None:
            continue
        ok = r.status != "error"
        ws = [r.windows.get(str(w)) if ok else None for w in wins]
        best = headline(r)
        mark = "" if r.steps >= max(wins, default=0) else "*"
        body.append([c, r.steps, r.errands] + [fmt(w, 2) for w in ws] + [
            fmt(r.ms_step_median, 0), fmt(r.ms_step_mean, 0), fmt_time(r.setup_s), valid_cell(r),
            fmt(ratio(best, peer.errands_per_step if peer else None), 2) + mark,
            fmt(ratio(best, bound.errands_per_step if bound else None), 3) + mark,
            fmt(ratio(best, PUBLISHED_BEST), 2) + mark])
    if peer:
        peer_ws = [fmt(peer.errands_per_step, 2) if abs(w - peer.steps) <= 5 else None for w in wins]
        body.append([f"{PEER_LABEL}, plan ms", peer.steps, peer.errands] + peer_ws + [
            fmt(peer.plan_ms_median, 0), None, fmt_time(peer.setup_s),
            "yes" if peer.conflicts == 0 else f"{peer.conflicts} conflicts", "1.00",
            fmt(ratio(peer.errands_per_step, bound.errands_per_step if bound else None), 3),
            fmt(ratio(peer.errands_per_step, PUBLISHED_BEST), 2)])
    if bound:
        body.append(["congestion-free bound", None, None] + [fmt(bound.errands_per_step, 2)] * len(wins) + [
            None, None, None, None, None, "1.000", fmt(ratio(bound.errands_per_step, PUBLISHED_BEST), 2)])
        body.append(["bound incl. start-up transient", None, None]
                    + [fmt(bound.windows.get(str(w)), 2) for w in wins] + [None] * 7)
    body.append(["published best (C++, rotations, <= 1 s/step)", None, None]
                + [None] * (len(wins) - 1) + [fmt(PUBLISHED_BEST, 2)]
                + [None, None, None, None, None, None, "1.00"])
    return markdown_table(headers, body)


def headline(rec: Record) -> float | None:
    """The figure ratios use: errands/step over the longest window run (all steps otherwise)."""
    if rec.status == "error":
        return None
    if rec.windows:
        return rec.windows[max(rec.windows, key=int)]
    return rec.errands_per_step


def report_header(meta: Mapping[str, Any], seed: int, quick: bool) -> str:
    return "\n".join([
        f"seed {seed}{', --quick' if quick else ''}; git {meta['git']}, {meta['date']}, "
        f"Python {meta['python']}, {meta['machine']}",
        "Tasks in file order: robot i starts on task i, a robot that finishes a task takes the next one "
        f"(the peer's `{PEER_ASSIGN}` rows do the same). ms/step: wall time of one step of "
        "dirac.lifelong.run() (planning + bookkeeping + hand-out), median and mean over steps 2..T; "
        "setup s: from the run() call to the end of step 1, minus one median step (distance fields of the "
        "first goals, planner set-up). The peer's figures are its CSV's (plan ms median; another run on a "
        "shared 2-core machine), so time ratios are indicative.",
        "valid: the validator (vertex, swap, rotation, obstacle, non-neighbour moves) finds nothing AND the "
        "errands re-counted from the trajectory alone match the runner's per-step counts; anything else "
        "is INVALID and never counted.",
    ])


def summary_text(header: str, rows: Sequence[Row], records: Sequence[Record], configs: Sequence[str],
                 peers: Mapping[str, PeerRow], bounds: Mapping[str, Bound], notes: Sequence[str]) -> str:
    parts = ["# Lifelong MAPF benchmark (LoRR warehouses)", "", header, ""]
    small = [r for r in rows if not r.large]
    if small:
        parts += ["## warehouse_small (LoRR 2023 example), errands/step over the whole run", "",
                  small_table(small, records, configs, peers, bounds), ""]
        abl = ablation_table(small, records)
        if abl:
            parts += ["### One-way guidance ablation", "", abl, ""]
    for row in (r for r in rows if r.large):
        peer, bound = peers.get(row.peer), bounds.get(row.tag)
        ran = [c for c in configs if c in (row.configs or configs)]
        parts += [f"## {row.label} (LoRR 2023 main round MR23-I-10)", "",
                  large_table(row, records, ran, peer, bound), ""]
        short = [r for r in records if r.row == row.tag and r.steps < max(row.windows, default=0)]
        if short:
            parts += [f"`*`: ratios use errands/step over this run's {short[0].steps} steps "
                      f"(the peer's figure is over its first {peer.steps if peer else '?'} steps, the "
                      "published best over the full simulation time).", ""]
    parts += ["## Congestion-free bound (estimated in this run)", ""]
    parts += [f"- {next(r.label for r in rows if r.tag == tag)}: {b.describe()}" for tag, b in bounds.items()]
    parts += ["", "## Notes", ""] + [f"- {n}" for n in notes or ["none"]] + [""]
    return "\n".join(parts)


def data_notes(rows: Sequence[Row], peers: Mapping[str, PeerRow], problems: Mapping[str, LorrProblem],
               steps: Mapping[str, int]) -> list[str]:
    notes = []
    for row in rows:
        peer = peers.get(row.peer)
        if row.tag not in problems:
            continue
        if peer is None:
            notes.append(f"{row.label}: no `{PEER_ASSIGN}` row labelled {row.peer} in {PEER_FILE}")
            continue
        if peer.agents != len(problems[row.tag].starts):
            notes.append(f"{row.label}: the peer ran {peer.agents} robots, we run {len(problems[row.tag].starts)}")
        if peer.steps != steps[row.tag] or peer.stop != "steps":
            notes.append(f"{row.label}: the peer ran {peer.steps} steps (stop: {peer.stop}), we run "
                         f"{steps[row.tag]}; its errands/step is over its own {peer.steps} steps")
    return notes


# --------------------------------------------------------------------------- #
# Plot and files
# --------------------------------------------------------------------------- #


def plot(path: Path, rows: Sequence[Row], records: Sequence[Record], configs: Sequence[str],
         peers: Mapping[str, PeerRow], bounds: Mapping[str, Bound], title: str) -> None:
    panels: list[BarPanel | LinePanel] = []

    def eps(tag: str, config: str) -> float | None:
        r = next((x for x in records if x.row == tag and x.config == config and x.ok), None)
        return r.errands_per_step if r else None

    small = [r for r in rows if not r.large]
    if small:
        series = {c: [eps(r.tag, c) for r in small] for c in configs}
        series[PEER_LABEL] = [peers[r.peer].errands_per_step if r.peer in peers else None for r in small]
        panels.append(BarPanel(
            "warehouse_small: errands/step (n/a: not run, invalid or no figure)", "errands / step",
            [r.label for r in small], series,
            [bounds[r.tag].errands_per_step if r.tag in bounds else None for r in small],
            "congestion-free bound"))
    for row in (r for r in rows if r.large):
        mine = [x for x in records if x.row == row.tag and x.ok]
        if not mine:
            continue
        wins = row_windows(row, records)  # all of them: the references show where we did not run
        peer = peers.get(row.peer)
        series = {x.config: [x.windows.get(str(w)) for w in wins] for x in mine}
        series[PEER_LABEL] = [peer.errands_per_step if peer and abs(w - peer.steps) <= 5 else None for w in wins]
        series["published best"] = [PUBLISHED_BEST if w == max(row.windows) else None for w in wins]
        bound = bounds.get(row.tag)
        panels.append(BarPanel(
            f"{row.label}: errands/step over the first k steps", "errands / step",
            [f"steps 1-{w}" for w in wins], series,
            [bound.errands_per_step if bound else None] * len(wins), "congestion-free bound"))
        lines: dict[str, tuple[Sequence[float], Sequence[float]]] = {}
        for x in mine:
            lines[x.config] = (list(range(1, len(x.per_step) + 1)), np.cumsum(x.per_step).tolist())
        horizon = max(len(x.per_step) for x in mine)
        refs = [("published best", PUBLISHED_BEST)]
        if peer:
            refs.append((PEER_LABEL, peer.errands_per_step))
        for label, rate in refs:
            lines[label] = ([0, horizon], [0, rate * horizon])
        dashed = [lbl for lbl, _ in refs]
        if bound and bound.curve:
            lines["congestion-free (simulated)"] = (list(range(1, len(bound.curve) + 1)), bound.curve)
            dashed.append("congestion-free (simulated)")
        panels.append(LinePanel(f"{row.label}: cumulative errands (dashed: references, straight lines at "
                                "their average rate)", "step", "errands completed", lines, dashed=dashed))
    if panels:
        write_png(path, panels, title)


def write_outputs(out: Path, summary: str, payload: dict[str, Any], rows: Sequence[Row],
                  records: Sequence[Record], configs: Sequence[str], peers: Mapping[str, PeerRow],
                  bounds: Mapping[str, Bound]) -> list[Path]:
    md, js, png = out / "lifelong.md", out / "lifelong.json", out / "lifelong.png"
    write_text(md, summary)
    payload["peers"] = {k: asdict(v) for k, v in peers.items()}
    payload["bounds"] = {k: {**asdict(b), "errands_per_step": b.errands_per_step} for k, b in bounds.items()}
    payload["published_best"] = PUBLISHED_BEST
    payload["records"] = [asdict(r) for r in records]
    write_json(js, payload)
    written = [md, js]
    plot(png, rows, records, configs, peers, bounds, "DiRAC lifelong MAPF benchmark (LoRR warehouses)")
    if png.is_file():
        written.append(png)
    return written


# --------------------------------------------------------------------------- #
# Command line
# --------------------------------------------------------------------------- #


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="warehouse_large for 500 steps, warehouse_small 800 skipped")
    ap.add_argument("--rows", help="comma-separated rows (default: all): " + ", ".join(r.tag for r in ROWS))
    ap.add_argument("--configs", help="comma-separated configuration names (default: all): "
                    + ", ".join(n for n, _ in CONFIGS))
    ap.add_argument("--steps", type=int, help="override every row's step count")
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--bound-sample", type=int, default=BOUND_SAMPLE,
                    help=f"tasks sampled for the congestion-free bound (default {BOUND_SAMPLE})")
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help=f"shared data dir (default {DEFAULT_DATA})")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output dir (default {DEFAULT_OUT})")
    args = ap.parse_args(argv)
    if args.steps is not None and args.steps < 1:
        ap.error("--steps must be at least 1")
    if args.bound_sample < 1:
        ap.error("--bound-sample must be at least 1")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    configs = pick(args.configs, CONFIGS, lambda c: c[0], "configuration")
    rows = pick(args.rows, ROWS, lambda r: r.tag, "row")
    lorr = args.data.joinpath(*LORR_DIR)
    if not lorr.is_dir():
        warn(f"LoRR data not found at {lorr}: skipping the lifelong benchmark")
        return 0
    plan: list[tuple[Row, int]] = []
    for row in rows:
        steps = args.steps or row.steps_for(args.quick)
        if steps is None:
            warn(f"{row.label}: skipped with --quick")
        elif not (lorr / row.json).is_file():
            warn(f"{lorr / row.json} absent: skipping row {row.label}")
        else:
            plan.append((row, steps))
    if not plan:
        warn("no LoRR problem found: nothing to run")
        return 0
    peers = load_peer(args.data / "peers" / PEER_FILE)
    meta = run_meta(sys.argv if argv is None else ["lifelong_bench.py", *argv])
    runs = [(row, steps, name, opts) for row, steps in plan for name, opts in configs
            if row.configs is None or name in row.configs]
    progress = Progress(len(runs))
    problems: dict[str, LorrProblem] = {}
    bounds: dict[str, Bound] = {}
    records: list[Record] = []
    for row, steps in plan:
        t0 = time.perf_counter()
        problem = read_problem(lorr / row.json)
        problems[row.tag] = problem
        print(f"{row.label}: read {lorr / row.json} in {time.perf_counter() - t0:.1f} s "
              f"({len(problem.starts)} robots, {len(problem.tasks)} tasks, "
              f"{problem.grid.height}x{problem.grid.width})", file=sys.stderr, flush=True)
        try:
            wins = sorted({w for w in row.windows if w <= steps} | {steps})
            bounds[row.tag] = congestion_free_bound(problem, args.bound_sample, args.seed, wins)
            print(f"  congestion-free bound: {bounds[row.tag].describe()}", file=sys.stderr, flush=True)
        except Exception as exc:  # noqa: BLE001 - the runs still go on
            warn(f"{row.label}: congestion-free bound failed: {exc!r}")
        for r, s, name, opts in runs:
            if r is not row:
                continue
            progress.start(f"{row.label} {name}, {s} steps")
            clock = StepClock(s)
            rec = run_one(problem, row, name, opts, s, args.seed, clock)
            progress.done(("   -> " if clock.printed else "") + progress_note(rec))
            records.append(rec)
    names = [n for n, _ in configs]
    ran_rows = [row for row, _ in plan]
    notes = data_notes(ran_rows, peers, problems, {row.tag: s for row, s in plan})
    header = report_header(meta, args.seed, args.quick)
    summary = summary_text(header, ran_rows, records, names, peers, bounds, notes)
    print(summary, flush=True)
    payload: dict[str, Any] = {"benchmark": "lifelong", "meta": meta, "settings": {
        "quick": args.quick, "seed": args.seed, "bound_sample": args.bound_sample,
        "rows": [{**asdict(row), "steps_run": s} for row, s in plan],
        "configs": [{"name": n, "options": o} for n, o in configs],
    }}
    for path in write_outputs(args.out, summary, payload, ran_rows, records, names, peers, bounds):
        print(f"wrote {path}")
    bad = [r for r in records if not r.ok]
    if bad:
        warn(f"{len(bad)} run(s) invalid or failed: see the 'valid' column and {args.out / 'lifelong.json'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
