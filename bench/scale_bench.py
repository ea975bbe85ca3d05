"""The fleet protocol at scale: 100, 1,000 and 10,000 robots on LoRR's warehouse_large.

Each row runs the whole protocol in the fleet simulator (``FleetSim``: every
robot's node, the job controller and the world, over the simulated network;
no faults, load balancing on, the simulator's default shortcuts) on the
League of Robot Runners warehouse_large map (140x500), robots on seeded
random free cells, zones sized so that a zone holds about ZONE_TARGET robots,
for a bounded number of ticks (the run stops at max_ticks).

Jobs arrive at the same rate per robot in every row: ceil(N/10 * ticks/30)
jobs on uniform random free cells, released uniformly over the first
ticks x 100 ms of simulated time (so that there is work until the end of a
run; with them all released at once, 100 robots finish their 10 jobs before
tick 40 and the run stops).

Time is measured around ``FleetSim.run()`` and at each new tick (a subclass
stamps ``_advance``): *setup* is building the FleetSim (spawning the nodes),
*start-up* the wall time until the first move (tick 0; elections happen in
the first simulated seconds), and the tick rate and per-robot cost are over
the ticks after the first move. The messages per robot per tick are counted
the same way (after the first move) and, for reference, over the whole run
as the result's summary counts them.

    .venv/bin/python bench/scale_bench.py            # ~4 min (the 10,000-robot row ~2 min, its floor ~40 s)
    .venv/bin/python bench/scale_bench.py --quick    # 30 / 10 / 5 ticks
    .venv/bin/python bench/scale_bench.py --robots 100,1000 --ticks 20 --repeat 1 --breakdown 0

A short row runs several times and counts its median run (``REPEAT``); the
100-robot row runs again after the others (the growth target divides by its
runs before and after, pooled: the machine drifts in minutes); the
1,000-robot row then runs once more with each part of the simulator's work
timed (``--breakdown``, bench/breakdown.py): where a robot-tick goes. Each
row's robots also run as null nodes (dirac/sim/null_round.py; ``--no-floor``
skips it): the zone round's messages alone through the same simulator, a
floor under the row's time.

Writes bench/out/scale.md, scale.json and scale.png. Exit status 1 if a run
raised or had a collision (or another safety violation). No timing is
asserted: the targets are printed beside the figures.
"""

from __future__ import annotations

import argparse
import math
import resource
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from breakdown import Stopwatch, stopwatch
from common import (
    report_exception,
    DEFAULT_DATA,
    DEFAULT_OUT,
    BarPanel,
    Progress,
    fmt,
    fmt_time,
    markdown_table,
    report_written,
    run_meta,
    warn,
    write_json,
    write_png,
    write_text,
)

from dirac.jobs_stream import random_jobs
from dirac.sim import arenas
from dirac.sim.fleet import FleetSim, Scenario, random_starts
from dirac.sim.null_round import Floor, floor
from dirac.world.grid import Grid
from dirac.world.movingai import read_map
from dirac.world.zones import ZoneLayout

MAP_NAME = "warehouse_large.map"
LORR_DIR = ("mapf", "lorr")
ROBOTS = (100, 1000, 10000)
TICKS = {100: 100, 1000: 60, 10000: 25}
# Why a row runs fewer ticks than the brief's 100 / 60 / 30 (printed in the notes).
TICKS_NOTES = {10000: ("25 ticks rather than 30: with 30 the row took 626 s and 710 s wall (setup and start-up "
                       "included) in two runs on this shared 2-core machine, over the ~10 min allowed")}
QUICK_TICKS = {100: 30, 1000: 10, 10000: 5}
MIN_TICKS = 5
BUDGET_S = 600.0  # per row: ticks are cut (to at least MIN_TICKS) when the estimate exceeds it
ZONE_TARGET = 75  # robots per zone
JOBS_PER_ROBOT_PER_TICK = 1 / 300  # N/10 jobs per 30 ticks
OVERLAP = 1
SEED = 0
PROGRESS_EVERY_S = 20.0

TARGET_TICKS_PER_S = 1.0  # at 10,000 robots
TARGET_GROWTH = 1.5  # per-robot cost, 10,000 robots vs 100
REPEAT = {100: 5, 1000: 3}  # runs of a short row (its median run counts: a 2 s row catches the machine's moods)
BREAKDOWN = 1000  # robots in the row run again with a stopwatch on each part (--breakdown), as many ticks
SAFETY = ("collisions", "jobs_lost", "jobs_duplicated", "digest_splits", "two_supers_in_a_term")


def zones_for(n: int, height: int, width: int, per_zone: int = ZONE_TARGET) -> tuple[int, int]:
    """RxC zones of about ``per_zone`` robots each, as square as the map allows."""
    z = max(1, round(n / per_zone))
    rows = max(1, min(height, round(math.sqrt(z * height / width))))
    cols = max(1, min(width, round(z / rows)))
    return rows, cols


def jobs_for(n: int, ticks: int) -> int:
    return max(1, math.ceil(n * ticks * JOBS_PER_ROBOT_PER_TICK))


class TimedSim(FleetSim):
    """FleetSim that stamps the wall time and the network's counters when a tick is first reached."""

    def __init__(self, sc: Scenario, on_tick: Callable[[TimedSim], None] | None = None) -> None:
        super().__init__(sc, progress=self._progress)
        self.on_tick = on_tick
        self.stamps: list[float] = []  # wall time tick k was first reached
        self.first_move: tuple[float, int, int] | None = None  # (wall, messages, bytes) at tick 0
        self.heard_at_first_move = 0  # copies delivered by then
        self.first_move_cpu: float | None = None  # the process's CPU time at tick 0
        self.memberships = [0, 0]  # (zone memberships summed over the robots, robots counted) at each new tick

    def _mark(self) -> None:
        now = time.perf_counter()
        while len(self.stamps) <= self.max_tick:
            self.stamps.append(now)
        if self.first_move is None and self.max_tick >= 0:
            self.first_move = (now, self.net.stats.messages, self.net.stats.bytes)
            self.heard_at_first_move = self.net.stats.deliveries
            self.first_move_cpu = time.process_time()
        if self.first_move is not None:
            nodes = [n for n in self._node if n is not None]
            self.memberships[0] += sum(len(n.agent.memberships()) for n in nodes)
            self.memberships[1] += len(nodes)
        if self.on_tick:
            self.on_tick(self)

    def _progress(self, tick: int, done: int, total: int) -> None:  # public hook: ticks 0, 50, ...
        self._mark()

    if hasattr(FleetSim, "_advance"):  # every new tick, where the simulator has the hook
        def _advance(self, tick: int) -> None:
            super()._advance(tick)
            self._mark()


@dataclass
class Record:
    robots: int
    zones: str
    zone_count: int
    robots_per_zone: float
    robots_per_zone_max: int  # by the start cells' owning zones
    jobs: int
    ticks_planned: int
    ticks_cut: str | None = None  # why fewer ticks than planned
    status: str = "error"  # ok | unsafe | error
    ticks: int | None = None
    setup_s: float | None = None  # FleetSim() construction
    startup_s: float | None = None  # run() until tick 0
    startup_sim_ms: float | None = None
    wall_s: float | None = None  # run(), the result's wall_s
    steady_s: float | None = None  # tick 0 until the end of run()
    ticks_per_s: float | None = None  # ticks / steady_s
    us_per_robot_tick: float | None = None  # steady_s / (ticks * N)
    cpu_us_per_robot_tick: float | None = None  # the same in process CPU time (less noisy on a shared machine)
    us_per_robot_tick_whole: float | None = None  # wall_s / (ticks * N), start-up included
    us_per_robot_tick_late: float | None = None  # over the second half of the ticks only
    sim_ms_per_tick: float | None = None
    msgs_per_robot_tick: float | None = None  # after the first move
    memberships: float | None = None  # zones a robot belongs to, mean over robots and ticks (after the first move)
    heard_per_robot_tick: float | None = None  # copies delivered after the first move / (ticks x N)
    bytes_per_robot_tick: float | None = None
    msgs_per_robot_tick_whole: float | None = None  # the result's summary (start-up included)
    bytes_per_robot_tick_whole: float | None = None
    collisions: int | None = None
    violations: dict[str, int] = field(default_factory=dict)
    jobs_done: int | None = None
    jobs_published: int | None = None
    leader_changes: int | None = None
    shortcuts: str | None = None
    digest: str | None = None  # the run's outcome (trajectories and job results): the same code, the same digest
    peak_rss_mb: float | None = None  # the process's peak so far
    runs_us: list[float] = field(default_factory=list)  # us/robot-tick of every run of the row, ascending
    error: str | None = None
    floor: Floor | None = None  # the round's messages alone, the same robots and ticks (null_round.py)
    tick_wall_s: list[float] = field(default_factory=list, repr=False)  # since run() began, per tick
    summary: dict[str, Any] = field(default_factory=dict, repr=False)


class TickPrinter:
    """A progress line on stderr every PROGRESS_EVERY_S seconds of a run."""

    def __init__(self, ticks: int) -> None:
        self.ticks = ticks
        self.last = time.perf_counter()
        self.printed = False

    def __call__(self, sim: TimedSim) -> None:
        now = time.perf_counter()
        if now - self.last < PROGRESS_EVERY_S or sim.first_move is None:
            return
        self.last = now
        t = sim.max_tick
        head = "" if self.printed else "\n"
        self.printed = True
        rate = t / (now - sim.first_move[0]) if t > 0 else None
        eta = (self.ticks - t) / rate if rate else None
        print(f"{head}    tick {t}/{self.ticks}: {fmt(rate, 3)} ticks/s, eta {fmt(eta, 0)} s",
              file=sys.stderr, flush=True)


@dataclass
class Breakdown:
    record: Record
    rows: list[tuple[str, float, float]]  # (part, us per robot-tick, calls per robot-tick)


def run_breakdown(grid: Grid, n: int, ticks: int, seed: int) -> Breakdown:
    """The row of ``n`` robots again, each part of the work timed after the first move (breakdown.py)."""
    with stopwatch() as watch:
        rec = run_one(grid, n, ticks, seed, None, on_tick=lambda sim: _switch(watch, sim))
    robot_ticks = (rec.ticks or 0) * n
    return Breakdown(rec, watch.rows(rec.steady_s or 0.0, robot_ticks) if robot_ticks else [])


def _switch(watch: Stopwatch, sim: TimedSim) -> None:
    watch.on = sim.first_move is not None


def breakdown_lines(b: Breakdown, records: Sequence[Record]) -> list[str]:
    r = b.record
    if r.status == "error" or not b.rows:
        return [f"The {r.robots}-robot row with a stopwatch failed: {r.error or 'no ticks'}."]
    timed = next((x.us_per_robot_tick for x in records if x.robots == r.robots and x.ticks == r.ticks), None)
    budget = 1e6 / (TARGET_TICKS_PER_S * 10000)
    rows = [[part, fmt(us, 1), fmt(100 * us / r.us_per_robot_tick, 1), fmt(calls, 2) if calls == calls else None,
             fmt(us / calls, 1) if calls == calls and calls else None] for part, us, calls in b.rows]
    rows.append(["total (instrumented)", fmt(r.us_per_robot_tick, 1), "100.0", None, None])
    same = ("the same digest as the timed row" if any(x.digest == r.digest for x in records)
            else f"digest {(r.digest or '')[:16]}")
    return [
        (f"The {r.robots}-robot row again ({r.ticks} ticks, {same}), the wall time after the first move split "
         "by what the simulator was doing (bench/breakdown.py: a clock read around each call; the loop's share "
         "is what is left). `handle X` = a node handling a delivery on topic X, with its bookkeeping after each "
         "input (stable storage, subscriptions). Instrumented: "
         f"{fmt(r.us_per_robot_tick, 0)} us/robot-tick"
         + (f", timed row {fmt(timed, 0)}" if timed else "")
         + f". The target of 1 tick/s with 10,000 robots on one core leaves {budget:.0f} us per robot-tick "
         "for all of it."),
        "",
        markdown_table(["part", "us/robot-tick", "share %", "calls/robot-tick", "us/call"], rows),
    ]


def fleet_of(grid: Grid, n: int, seed: int) -> tuple[ZoneLayout, np.random.Generator, list[int]]:
    """A row's zones, its generator (the jobs are drawn from it next) and its robots' start cells."""
    rows, cols = zones_for(n, grid.height, grid.width)
    rng = np.random.default_rng(seed)
    return ZoneLayout(grid.height, grid.width, rows, cols, OVERLAP), rng, random_starts(grid, n, rng)


def run_floor(grid: Grid, n: int, ticks: int, seed: int) -> Floor:
    """The row's robots (the same start cells and zones) as null nodes: the
    zone round's messages alone through the same simulator (dirac/sim/null_round.py)."""
    layout, _, starts = fleet_of(grid, n, seed)
    return floor(Scenario(grid, layout, starts, [], seed=seed, max_ticks=ticks))


def floor_table(records: Sequence[Record]) -> str:
    headers = ["robots", "ticks", "us/robot-tick", "floor us/robot-tick", "floor share %", "the rest (the roles)",
               "floor ticks/s", "target", "msg/robot/tick", "floor", "heard/robot/tick", "floor",
               "floor collisions"]
    body = []
    for r in records:
        f = r.floor
        if f is None:
            continue
        body.append([r.robots, f.ticks, fmt(r.us_per_robot_tick, 0), fmt(f.us_per_robot_tick, 0),
                     fmt(100 * ratio(f.us_per_robot_tick, r.us_per_robot_tick), 0) if r.us_per_robot_tick else None,
                     fmt(r.us_per_robot_tick - f.us_per_robot_tick, 0) if r.us_per_robot_tick else None,
                     fmt(1e6 / (f.us_per_robot_tick * r.robots), 3),
                     f">= {TARGET_TICKS_PER_S:g}" if r.robots >= 10000 else None,
                     fmt(r.msgs_per_robot_tick, 2), fmt(f.msgs_per_robot_tick, 2),
                     fmt(r.heard_per_robot_tick, 2), fmt(f.heard_per_robot_tick, 2), f.collisions])
    return markdown_table(headers, body)


def floor_lines(records: Sequence[Record]) -> list[str]:
    big = next((r for r in records if r.robots == 10000 and r.floor is not None), None)
    budget = 1e6 / (TARGET_TICKS_PER_S * 10000)
    text = ("Each row's robots again (the same start cells and zones, as many ticks), every node a `NullNode` "
            "(dirac/sim/null_round.py): the zone round of DESIGN §3 and nothing else (tick, agent_state, sealed "
            "snapshot, state_ack, a wait in place, tick_ack, the super-leader's heartbeat), through the same "
            "`FleetSim`: the same network, event loop, world, LCM types encoded and decoded. No election, jobs, "
            "planner or balancing. Its time is what the simulator and the wire cost for the protocol's message "
            "pattern with the roles' own work taken out: a floor under the row (it omits the rounds' done "
            "messages, leader namings, summaries and moves: the world's waits are cheaper). `the rest` = the "
            "row minus the floor: the roles' own work.")
    out = [text, "", floor_table(records)]
    if big is not None:
        f = big.floor
        out += ["", (f"At 10,000 robots the round's messages alone cost {f.us_per_robot_tick:.0f} us per robot-tick "
                     f"({1e6 / (f.us_per_robot_tick * big.robots):.2f} ticks/s); the target leaves {budget:.0f}. "
                     + ("No work on the roles alone reaches it: the simulator's cost per message must come "
                        "down as well." if f.us_per_robot_tick >= budget else
                        f"The roles' own work has {budget - f.us_per_robot_tick:.0f} us left."))]
    return out


def run_one(grid: Grid, n: int, ticks: int, seed: int, cut: str | None,
            on_tick: Callable[[TimedSim], None] | None = None) -> Record:
    layout, rng, starts = fleet_of(grid, n, seed)
    owners = np.bincount([layout.owner(c) for c in starts], minlength=len(layout))
    j = jobs_for(n, ticks)
    rec = Record(n, f"{layout.rows}x{layout.cols}", len(layout), n / len(layout), int(owners.max()), j, ticks, cut)
    try:
        sc0 = Scenario(grid, layout, starts, [], seed=seed, balance=True, max_ticks=ticks)
        jobs = random_jobs(grid, layout, j, rng, spread="uniform", window_ms=ticks * sc0.step_ms)
        sc = replace(sc0, jobs=jobs)
        printer = TickPrinter(ticks)
        t0 = time.perf_counter()
        sim = TimedSim(sc, printer if on_tick is None else (lambda sim: (printer(sim), on_tick(sim))))
        t1 = time.perf_counter()
        res = sim.run()
        t2, cpu2 = time.perf_counter(), time.process_time()
        s = res.summary
        rec.summary = s
        rec.setup_s = t1 - t0
        rec.wall_s = s["wall_s"]
        rec.ticks = s["ticks"]
        rec.tick_wall_s = [round(x - t1, 4) for x in sim.stamps]
        rec.msgs_per_robot_tick_whole = s["messages_per_robot_per_tick"]
        rec.bytes_per_robot_tick_whole = s["bytes_per_robot_per_tick"]
        if rec.ticks:
            rec.us_per_robot_tick_whole = rec.wall_s / (rec.ticks * n) * 1e6
        if sim.first_move is not None and rec.ticks:
            w0, m0, b0 = sim.first_move
            rec.startup_s = w0 - t1
            rec.startup_sim_ms = sim.tick_times[0] if sim.tick_times else None
            rec.steady_s = t2 - w0
            rec.ticks_per_s = rec.ticks / rec.steady_s
            rec.us_per_robot_tick = rec.steady_s / (rec.ticks * n) * 1e6
            rec.cpu_us_per_robot_tick = (cpu2 - sim.first_move_cpu) / (rec.ticks * n) * 1e6
            st = sim.stamps
            if len(st) >= 3:
                h = len(st) // 2
                rec.us_per_robot_tick_late = (st[-1] - st[h]) / ((len(st) - 1 - h) * n) * 1e6
            stats = sim.net.stats
            rec.msgs_per_robot_tick = (stats.messages - m0) / (rec.ticks * n)
            rec.heard_per_robot_tick = (stats.deliveries - sim.heard_at_first_move) / (rec.ticks * n)
            if sim.memberships[1]:
                rec.memberships = sim.memberships[0] / sim.memberships[1]
            rec.bytes_per_robot_tick = (stats.bytes - b0) / (rec.ticks * n)
            if sim.tick_times:
                rec.sim_ms_per_tick = (s["sim_ms"] - sim.tick_times[0]) / rec.ticks
        rec.collisions = s["collisions"]
        rec.jobs_done, rec.jobs_published = s["jobs_done"], s["jobs_published"]
        rec.leader_changes = s["leader_changes"]
        rec.shortcuts = s.get("shortcuts")
        rec.digest = s.get("digest")
        rec.violations = {k: s[k] for k in SAFETY if s.get(k)}
        rec.status = "unsafe" if rec.violations else "ok"
        del sim, res
    except Exception as exc:  # noqa: BLE001 - a benchmark reports, it does not stop
        rec.error = report_exception(exc)
    rec.peak_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return rec


def repeated(runs: Sequence[Record]) -> Record:
    """The median run of a row run several times (by us/robot-tick), with
    every run's figure; an error if the runs disagree on the digest."""
    ok = sorted((r for r in runs if r.status != "error" and r.us_per_robot_tick), key=lambda r: r.us_per_robot_tick)
    if not ok:
        return runs[0]
    mid = replace(ok[(len(ok) - 1) // 2], runs_us=[r.us_per_robot_tick for r in ok])
    digests = {r.digest for r in runs}
    if len(ok) < len(runs):
        mid.status, mid.error = "error", (f"{len(runs) - len(ok)} of {len(runs)} runs failed: "
                                      f"{next((r.error for r in runs if r.error), 'no ticks')}")
    elif len(digests) > 1:
        mid.status, mid.error = "error", f"{len(runs)} runs of one row disagree: digests {sorted(map(str, digests))}"
    return mid


def plan_ticks(n: int, wanted: int, previous: Sequence[Record], budget: float) -> tuple[int, str | None]:
    """``wanted``, or fewer (at least MIN_TICKS) if the last row's per-robot cost says it would
    not fit the budget; the reason when cut."""
    prev = next((r for r in reversed(previous) if r.us_per_robot_tick and r.startup_s is not None), None)
    if prev is None:
        return wanted, None
    grow = n / prev.robots
    per_tick = prev.us_per_robot_tick * 1e-6 * n * 1.25  # a margin for growth
    startup = (prev.setup_s or 0) * grow + prev.startup_s * grow
    est = startup + per_tick * wanted
    if est <= budget:
        return wanted, None
    ticks = max(MIN_TICKS, int((budget - startup) // per_tick))
    if ticks >= wanted:
        return wanted, None
    return ticks, (f"cut from {wanted} to {ticks} ticks: {wanted} would take ~{est:.0f} s (estimated from the "
                   f"{prev.robots}-robot row: {prev.us_per_robot_tick:.0f} us per robot-tick x 1.25, start-up "
                   f"scaled by {grow:g}), over the {budget:.0f} s budget")


# --------------------------------------------------------------------------- #
# Tables
# --------------------------------------------------------------------------- #


def ratio(a: float | None, b: float | None) -> float | None:
    return a / b if a is not None and b else None


def timing_table(records: Sequence[Record]) -> str:
    base = next((r for r in records if r.robots == 100 and r.us_per_robot_tick), None)
    headers = ["robots", "zones", "robots/zone (max)", "jobs", "ticks", "setup s", "start-up s",
               "start-up sim ms", "wall s", "ticks/s", "target", "us/robot-tick", "x 100 row", "target",
               "runs: us/robot-tick", "us/robot-tick 2nd half", "x 100 row", "CPU us/robot-tick", "x 100 row",
               "us/robot-tick whole run",
               "sim ms/tick", "peak RSS MB"]
    body = []
    for r in records:
        big = r.robots >= 10000
        body.append([r.robots, r.zones, f"{r.robots_per_zone:.0f} ({r.robots_per_zone_max})", r.jobs,
                     (r.ticks if r.ticks is not None else "–") if not r.ticks_cut else f"{r.ticks}*",
                     fmt_time(r.setup_s), fmt_time(r.startup_s), fmt(r.startup_sim_ms, 0), fmt_time(r.wall_s),
                     fmt(r.ticks_per_s, 3), f">= {TARGET_TICKS_PER_S:g}" if big else None,
                     fmt(r.us_per_robot_tick, 0),
                     fmt(ratio(r.us_per_robot_tick, base.us_per_robot_tick if base else None), 2),
                     f"<= {TARGET_GROWTH:g}" if big else None,
                     (f"{len(r.runs_us)}: {r.runs_us[0]:.0f}-{r.runs_us[-1]:.0f}" if len(r.runs_us) > 1 else "1"),
                     fmt(r.us_per_robot_tick_late, 0),
                     fmt(ratio(r.us_per_robot_tick_late, base.us_per_robot_tick_late if base else None), 2),
                     fmt(r.cpu_us_per_robot_tick, 0),
                     fmt(ratio(r.cpu_us_per_robot_tick, base.cpu_us_per_robot_tick if base else None), 2),
                     fmt(r.us_per_robot_tick_whole, 0), fmt(r.sim_ms_per_tick, 1), fmt(r.peak_rss_mb, 0)])
    return markdown_table(headers, body)


def per_membership(r: Record) -> float | None:
    """Publications per zone membership per tick: a robot's messages are per zone it belongs to."""
    return ratio(r.msgs_per_robot_tick, r.memberships)


def traffic_table(records: Sequence[Record]) -> str:
    base = next((r for r in records if r.robots == 100 and r.msgs_per_robot_tick), None)
    headers = ["robots", "msg/robot/tick", "x 100 row", "target", "zones/robot", "msg/zone membership/tick",
               "x 100 row", "heard/robot/tick", "x 100 row", "bytes/robot/tick",
               "msg/robot/tick whole run", "bytes/robot/tick whole run", "collisions", "jobs done/published",
               "leader changes", "digest", "status"]
    body = []
    for r in records:
        status = {"ok": "ok", "unsafe": f"UNSAFE {r.violations}", "error": f"ERROR {r.error}"}[r.status]
        body.append([r.robots, fmt(r.msgs_per_robot_tick, 2),
                     fmt(ratio(r.msgs_per_robot_tick, base.msgs_per_robot_tick if base else None), 2),
                     "constant (1.00)" if r.robots != 100 else None, fmt(r.memberships, 3),
                     fmt(per_membership(r), 2), fmt(ratio(per_membership(r), per_membership(base) if base else None), 2),
                     fmt(r.heard_per_robot_tick, 2),
                     fmt(ratio(r.heard_per_robot_tick, base.heard_per_robot_tick if base else None), 2),
                     fmt(r.bytes_per_robot_tick, 0),
                     fmt(r.msgs_per_robot_tick_whole, 2), fmt(r.bytes_per_robot_tick_whole, 0),
                     r.collisions, f"{r.jobs_done}/{r.jobs_published}" if r.jobs_done is not None else None,
                     r.leader_changes, (r.digest or "–")[:16], status])
    return markdown_table(headers, body)


def pooled(before: Record, after: Record | None) -> float | None:
    """The median us/robot-tick of the 100-robot row's runs before and after the others together."""
    runs = sorted([*(before.runs_us or [before.us_per_robot_tick]),
                   *((after.runs_us or [after.us_per_robot_tick]) if after is not None else [])])
    runs = [r for r in runs if r]
    return (runs[(len(runs) - 1) // 2] + runs[len(runs) // 2]) / 2 if runs else None


def target_lines(records: Sequence[Record], after: Record | None = None) -> list[str]:
    """Each target beside the figure it is about, with met / NOT met. ``after``:
    the 100-robot row run again after the others (the machine's speed drifts
    over a run of minutes: the growth is given against both, and judged
    against their runs pooled)."""
    def row(n: int) -> Record | None:
        return next((r for r in records if r.robots == n and r.status != "error"), None)

    base, big = row(100), row(10000)
    out = []
    if big and big.ticks_per_s is not None:
        met = big.ticks_per_s >= TARGET_TICKS_PER_S
        out.append(f">= {TARGET_TICKS_PER_S:g} tick/s at 10,000 robots: {big.ticks_per_s:.3f} ticks/s "
                   f"({'met' if met else f'NOT met, {TARGET_TICKS_PER_S / big.ticks_per_s:.0f}x short'})")
    else:
        out.append("ticks/s at 10,000 robots: not measured (no 10,000-robot row)")
    if base and big and base.us_per_robot_tick and big.us_per_robot_tick and (after is None or after.us_per_robot_tick):
        p = pooled(base, after) if after is not None else base.us_per_robot_tick
        g = big.us_per_robot_tick / p
        again = "" if after is None else (
            f" (the 100-robot row's {len(base.runs_us or [0]) + len(after.runs_us or [0])} runs before and after the "
            f"others pooled; before: {base.us_per_robot_tick:.0f} us = {big.us_per_robot_tick / base.us_per_robot_tick:.2f}x, "
            f"after: {after.us_per_robot_tick:.0f} us = {big.us_per_robot_tick / after.us_per_robot_tick:.2f}x)")
        out.append(f"per-robot cost growth 100 -> 10,000 robots <= {TARGET_GROWTH:g}x: "
                   f"{p:.0f} -> {big.us_per_robot_tick:.0f} us/robot-tick = {g:.2f}x{again} "
                   f"({'met' if g <= TARGET_GROWTH else 'NOT met'})")
    if base and big and base.us_per_robot_tick_late and big.us_per_robot_tick_late:
        g = big.us_per_robot_tick_late / base.us_per_robot_tick_late
        out.append(f"the same over the second half of the ticks: {base.us_per_robot_tick_late:.0f} -> "
                   f"{big.us_per_robot_tick_late:.0f} us/robot-tick = {g:.2f}x "
                   f"({'met' if g <= TARGET_GROWTH else 'NOT met'})")
    if base and base.msgs_per_robot_tick:
        vals = [(r.robots, r.msgs_per_robot_tick) for r in records if r.msgs_per_robot_tick]
        spread = max(v for _, v in vals) / min(v for _, v in vals)
        out.append("messages per robot per tick constant: " + ", ".join(f"{n}: {v:.2f}" for n, v in vals)
                   + f" (max/min {spread:.2f}; {'constant within 10%' if spread <= 1.1 else 'NOT constant'}"
                   + (", falling with the fleet size" if vals == sorted(vals, key=lambda x: -x[1]) and spread > 1.1
                      else "") + ")")
    per = [(r.robots, per_membership(r), r.memberships) for r in records if per_membership(r)]
    if len(per) > 1:
        spread = max(v for _, v, _ in per) / min(v for _, v, _ in per)
        out.append("the same per zone membership (a robot in a zones' overlap belongs to, and talks to, each; "
                   "smaller zones on the same map have more of their robots in overlaps): "
                   + ", ".join(f"{n}: {v:.2f} ({z:.3f} zones/robot)" for n, v, z in per)
                   + f" (max/min {spread:.2f}; {'constant within 10%' if spread <= 1.1 else 'NOT constant'})")
    starts = [(r.robots, r.startup_s) for r in records if r.startup_s is not None]
    if len(starts) > 1:
        out.append("start-up (not a target; wall s until the first move): "
                   + ", ".join(f"{n}: {fmt_time(v)} s" for n, v in starts))
    return out


def report(meta: dict[str, Any], map_path: Path, grid: Grid, records: Sequence[Record], seed: int,
           quick: bool, wall: float, extra_notes: Sequence[str] = (), breakdown: Breakdown | None = None,
           huge: str = "off", after: Record | None = None) -> str:
    shortcuts = sorted({r.shortcuts for r in records if r.shortcuts})
    lines = [
        "# Scale benchmark: the fleet protocol on LoRR warehouse_large", "",
        (f"seed {seed}{', --quick' if quick else ''}; git {meta['git']}, {meta['date']}, Python {meta['python']}, "
        f"{meta['machine']}; {wall:.0f} s wall in all."),
        "",
        (f"Map `{map_path}` ({grid.height}x{grid.width}, {len(grid.free_cells())} free cells). Per row: "
        f"`FleetSim` (no faults, balance on, overlap {OVERLAP}), N robots on `random_starts` "
        f"(np.random.default_rng({seed})), RxC zones of about {ZONE_TARGET} robots "
        "(robots/zone: mean, and the most any zone's core holds at the start), "
        f"ceil(N/10 x ticks/30) uniform jobs released uniformly over the first ticks x 100 ms "
        "(the same arrival rate per robot in every row), the run stopped at max_ticks. "
        f"Simulator shortcuts on: {'; '.join(shortcuts) or 'unknown'}. "
        f"Python's object arenas and glibc's malloc on huge pages (dirac/sim/arenas.py: where objects live, "
        f"never what a run does; `--no-huge-arenas` keeps both on 4 KiB pages): {huge}."),
        "",
        ("Times are wall clock on a shared 2-core machine, measured around `FleetSim()` (setup: spawning the "
        "nodes) and `run()`, with a stamp when each tick is first reached: start-up = run() until the first "
        "move (tick 0; the elections), ticks/s and us/robot-tick = over the ticks after the first move "
        "(timed, not from sim_ms); `CPU` = the same in the process's CPU time (other processes on the machine "
        "inflate wall time more than CPU time); `2nd half` = over the second half of those ticks only (the first ticks "
        "after the first move carry one-off work, such as the guidance distance field of every robot's first "
        "goal, one full-map BFS each); `whole run` = the result's wall_s / (ticks x N), start-up included. "
        "A short row runs several times (" + ", ".join(f"{n} robots {k}x" for n, k in REPEAT.items())
        + "; `runs`: how many, and their us/robot-tick, min-max) and its median run is the row: a 2-second "
        "row catches this shared machine's fast and slow moments; the 100-robot row runs again after the "
        "others (the machine drifts over minutes), and the growth target divides by the median of its runs "
        "before and after; every run of a row must give the same digest. "
        "msg/robot/tick = publications after the first move / (ticks x N); `whole run` = the result's summary "
        "(start-up included); zones/robot = the zones a robot belongs to (mean over robots, sampled at each "
        "tick), and msg/zone membership/tick = msg/robot/tick / zones/robot; heard/robot/tick = copies "
        "delivered after the first move / (ticks x N) (re-announced leader assignments parked by the simulator "
        "included). Targets: >= 1 tick/s at 10,000 robots, per-robot cost growth <= 1.5x from 100 to "
        "10,000 robots, messages per robot per tick constant."),
        "",
        "## Time", "", timing_table(records), "",
        "## Traffic and safety", "", traffic_table(records), "",
        "## Targets (printed, not asserted)", "",
        *[f"- {t}" for t in target_lines(records, after)], "",
        *(["## The floor: the round's messages alone", "", *floor_lines(records), ""]
          if any(r.floor for r in records) else []),
        *(["## Where a robot-tick goes", "", *breakdown_lines(breakdown, records), ""] if breakdown else []),
        "## Notes", "",
    ]
    notes = list(extra_notes) + [f"{r.robots} robots: {r.ticks_cut}" for r in records if r.ticks_cut]
    if any(r.ticks_cut for r in records):
        notes.append("`*`: fewer ticks than planned (see above).")
    notes += [f"{r.robots} robots: ERROR {r.error}" for r in records if r.status == "error"]
    notes += [f"{r.robots} robots: UNSAFE {r.violations}" for r in records if r.status == "unsafe"]
    lines += [f"- {n}" for n in notes or ["none"]]
    return "\n".join(lines) + "\n"


def plot(path: Path, records: Sequence[Record], after: Record | None = None) -> None:
    ok = [r for r in records if r.status != "error"]
    if not ok:
        return
    groups = [f"{r.robots} robots ({r.zones})" for r in ok]
    first = next((r for r in ok if r.robots == 100 and r.us_per_robot_tick), None)
    base = None if first is None else pooled(first, after) if after is not None else first.us_per_robot_tick
    base_msgs = next((r.msgs_per_robot_tick for r in ok if r.robots == 100 and r.msgs_per_robot_tick), None)
    panels = [
        BarPanel("wall time per robot per tick, after the first move (target: <= 1.5x the 100-robot row)",
                 "microseconds", groups, {"us / robot-tick": [r.us_per_robot_tick for r in ok],
                                          "second half of the ticks": [r.us_per_robot_tick_late for r in ok],
                                          "whole run (start-up included)": [r.us_per_robot_tick_whole for r in ok],
                                          "the round's messages alone (floor)":
                                              [r.floor.us_per_robot_tick if r.floor else None for r in ok]},
                 [base * TARGET_GROWTH if base else None for _ in ok],
                 "1.5x the 100-robot row" + (" (its runs before\nand after the others)" if after is not None else "")),
        BarPanel("ticks per second after the first move (target: >= 1 at 10,000 robots)", "ticks / s", groups,
                 {"ticks/s": [r.ticks_per_s for r in ok],
                  "the round's messages alone (floor)":
                      [1e6 / (r.floor.us_per_robot_tick * r.robots) if r.floor else None for r in ok]},
                 [TARGET_TICKS_PER_S if r.robots >= 10000 else None for r in ok], "target", log=True),
        BarPanel("messages per robot per tick (target: constant)", "publications / robot / tick", groups,
                 {"after the first move": [r.msgs_per_robot_tick for r in ok],
                  "whole run": [r.msgs_per_robot_tick_whole for r in ok]},
                 [base_msgs for _ in ok], "the 100-robot row"),
    ]
    write_png(path, panels, "DiRAC fleet protocol at scale (LoRR warehouse_large, FleetSim)")


# --------------------------------------------------------------------------- #
# Command line
# --------------------------------------------------------------------------- #


def find_map(data: Path) -> Path | None:
    lorr = data.joinpath(*LORR_DIR)
    if not lorr.is_dir():
        return None
    found = sorted(lorr.rglob(MAP_NAME))
    return found[0] if found else None


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="ticks " + ", ".join(
        f"{n}: {t}" for n, t in QUICK_TICKS.items()))
    ap.add_argument("--robots", default=",".join(map(str, ROBOTS)), help="comma-separated fleet sizes")
    ap.add_argument("--ticks", type=int, help="max_ticks for every row (default: " + ", ".join(
        f"{n}: {t}" for n, t in TICKS.items()) + ")")
    ap.add_argument("--budget", type=float, default=BUDGET_S,
                    help=f"seconds per row before its ticks are cut, to at least {MIN_TICKS} (default {BUDGET_S:g})")
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--repeat", type=int, metavar="K", help="runs of every row, the median counted (default: "
                    + ", ".join(f"{n}: {k}" for n, k in REPEAT.items()) + ", others 1)")
    ap.add_argument("--breakdown", type=int, default=BREAKDOWN, metavar="N",
                    help=f"run the N-robot row again with a stopwatch on each part (default {BREAKDOWN}; 0: not)")
    ap.add_argument("--no-floor", dest="floor", action="store_false",
                    help="do not run each row's robots again as null nodes (the round's messages alone)")
    ap.add_argument("--map", type=Path, help=f"the map (default: {MAP_NAME} under <data>/mapf/lorr)")
    ap.add_argument("--no-huge-arenas", action="store_true",
                    help="keep Python's object arenas and glibc's malloc on 4 KiB pages (dirac/sim/arenas.py), "
                         "for an A/B")
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help=f"shared data dir (default {DEFAULT_DATA})")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output dir (default {DEFAULT_OUT})")
    args = ap.parse_args(argv)
    try:
        args.robot_list = [int(x) for x in args.robots.split(",") if x.strip()]
    except ValueError:
        ap.error(f"bad --robots {args.robots!r}")
    if not args.robot_list or min(args.robot_list) < 1:
        ap.error("--robots needs positive fleet sizes")
    if args.repeat is not None and args.repeat < 1:
        ap.error("--repeat must be at least 1")
    if args.breakdown < 0:
        ap.error("--breakdown must be a fleet size, or 0 for none")
    if args.ticks is not None and args.ticks < 1:
        ap.error("--ticks must be at least 1")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    if argv is None and not args.no_huge_arenas:
        arenas.restart_with_huge_malloc()  # (only a process started so has glibc's malloc on huge pages)
    started = time.perf_counter()
    map_path = args.map or find_map(args.data)
    if map_path is None or not map_path.is_file():
        where = args.map or args.data.joinpath(*LORR_DIR)
        print(f"scale benchmark skipped: no {MAP_NAME} found at {where} "
              "(the League of Robot Runners data is not installed)", flush=True)
        return 0
    meta = run_meta(sys.argv if argv is None else ["scale_bench.py", *argv])
    huge = "off (--no-huge-arenas)" if args.no_huge_arenas else \
        f"arenas {arenas.install()}, malloc {arenas.huge_malloc()}"
    grid = read_map(map_path)
    print(f"scale benchmark: {map_path} ({grid.height}x{grid.width}, {len(grid.free_cells())} free cells), "
          f"seed {args.seed}, budget {args.budget:.0f} s per row, huge pages: {huge}", flush=True)
    again = 1 if len(args.robot_list) > 1 and args.robot_list[0] == 100 else 0  # the 100-robot row again, last
    progress = Progress(len(args.robot_list) + again + (1 if args.breakdown else 0))
    records: list[Record] = []
    for n in args.robot_list:
        wanted = args.ticks or (QUICK_TICKS if args.quick else TICKS).get(n, 30)
        ticks, cut = plan_ticks(n, wanted, records, args.budget)
        if cut:
            print(f"{n} robots: {cut}", flush=True)
        rows, cols = zones_for(n, grid.height, grid.width)
        reps = args.repeat or REPEAT.get(n, 1)
        progress.start(f"{n} robots, zones {rows}x{cols} ({n / (rows * cols):.0f} robots/zone), "
                       f"{jobs_for(n, ticks)} jobs, {ticks} ticks" + (f", {reps} runs" if reps > 1 else ""))
        rec = repeated([run_one(grid, n, ticks, args.seed, cut) for _ in range(reps)])
        records.append(rec)
        if args.floor and rec.ticks:
            try:
                rec.floor = run_floor(grid, n, rec.ticks, args.seed)
            except Exception as exc:  # noqa: BLE001 - a benchmark reports, it does not stop
                warn(f"{n} robots: the floor run failed: {report_exception(exc)}")
        if rec.status == "error":
            progress.done(f"ERROR {rec.error}")
        else:
            progress.done(f"{rec.ticks} ticks, setup {fmt_time(rec.setup_s)} s, start-up {fmt_time(rec.startup_s)} s, "
                          f"{fmt(rec.ticks_per_s, 3)} ticks/s, {fmt(rec.us_per_robot_tick, 0)} us/robot-tick, "
                          f"{fmt(rec.msgs_per_robot_tick, 2)} msg/robot/tick, {rec.collisions} collisions, "
                          f"digest {(rec.digest or '–')[:16]}"
                          + (f" UNSAFE {rec.violations}" if rec.violations else "")
                          + (f"; floor (the round's messages alone) {rec.floor.us_per_robot_tick:.0f} us/robot-tick"
                             if rec.floor else ""))
        if rec.shortcuts:
            print(f"    simulator shortcuts: {rec.shortcuts}", file=sys.stderr, flush=True)
    after = None
    first = records[0] if records else None
    if first is not None and first.robots == 100 and len(records) > 1 and first.status != "error":
        reps = args.repeat or REPEAT.get(100, 1)
        progress.start(f"100 robots again, {first.ticks} ticks, {reps} runs (the machine's drift since)")
        after = repeated([run_one(grid, 100, first.ticks, args.seed, None) for _ in range(reps)])
        progress.done(f"{fmt(after.us_per_robot_tick, 0)} us/robot-tick (before the others: "
                      f"{fmt(first.us_per_robot_tick, 0)}), digest {(after.digest or '–')[:16]}"
                      + ("" if after.digest == first.digest else " NOT THE SAME"))
    breakdown = None
    if args.breakdown:
        bt = args.ticks or (QUICK_TICKS if args.quick else TICKS).get(args.breakdown, 30)
        progress.start(f"{args.breakdown} robots again, {bt} ticks, each part timed")
        breakdown = run_breakdown(grid, args.breakdown, bt, args.seed)
        progress.done(f"{fmt(breakdown.record.us_per_robot_tick, 0)} us/robot-tick instrumented")
    wall = time.perf_counter() - started
    extra = [] if args.quick or args.ticks else [
        f"{r.robots} robots: {TICKS_NOTES[r.robots]}" for r in records if r.robots in TICKS_NOTES]
    if not args.no_huge_arenas:
        huge += f", {arenas.huge_kb() / 1024:.0f} MB of the process on 2 MiB pages at the end"
    summary = report(meta, map_path, grid, records, args.seed, args.quick, wall, extra, breakdown, huge, after)
    print()
    print(summary, flush=True)
    md, js, png = args.out / "scale.md", args.out / "scale.json", args.out / "scale.png"
    write_text(md, summary)
    write_json(js, {
        "benchmark": "scale", "meta": meta, "wall_s": wall, "huge_arenas": huge,
        "settings": {"quick": args.quick, "robots": args.robot_list, "seed": args.seed, "map": str(map_path),
                     "budget_s": args.budget, "zone_target": ZONE_TARGET, "overlap": OVERLAP,
                     "jobs_per_robot_per_tick": JOBS_PER_ROBOT_PER_TICK, "faults": "none", "balance": True},
        "targets": {"ticks_per_s_at_10000": TARGET_TICKS_PER_S, "per_robot_growth_100_to_10000": TARGET_GROWTH,
                    "messages_per_robot_per_tick": "constant"},
        "records": [asdict(r) for r in records],
        "first_row_again": None if after is None else asdict(after),
        "breakdown": None if breakdown is None else {
            "robots": breakdown.record.robots, "ticks": breakdown.record.ticks,
            "us_per_robot_tick": breakdown.record.us_per_robot_tick, "digest": breakdown.record.digest,
            "parts": [{"part": p, "us_per_robot_tick": us, "calls_per_robot_tick": c if c == c else None}
                      for p, us, c in breakdown.rows]},
    })
    written = [md, js]
    try:
        plot(png, records, after)
        if png.is_file():
            written.append(png)
    except Exception as exc:  # noqa: BLE001 - the tables are written anyway
        warn(f"plot failed: {exc!r}")
    return report_written(written, f"scale benchmark: {len(records)} rows, {wall:.0f} s wall", records, js, "row")


if __name__ == "__main__":
    sys.exit(main())
