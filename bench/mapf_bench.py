"""One-shot MAPF benchmark of the planner against the reference solvers' results.

For every row (map, N) and every scenario, each named configuration in CONFIGS
runs ``dirac.mapf.solve`` (seeded, bounded by ``--max-steps``); the plan is
judged by the independent validator and costed by ``solution_cost`` (SoC: an
agent's last step off its goal + 1). A plan with any violation counts as
INVALID, never as solved. The summary puts our figures beside the peers'
(from ``<data>/peers/*.csv``, same instances) and the issue's targets.

    .venv/bin/python bench/mapf_bench.py            # scenarios 1-25, ~half an hour
    .venv/bin/python bench/mapf_bench.py --quick    # scenarios 1-3
    .venv/bin/python bench/mapf_bench.py --configs "dirac-pibt 3x3" --rows warehouse-1000 --scens 7

Writes bench/out/mapf.md (summary + per-instance tables), mapf.json (raw
records) and mapf.png. Exit status 1 if any run was invalid or raised.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from common import (
    exception_line,
    pick,
    DEFAULT_DATA, DEFAULT_OUT, BarPanel, PeerKey, PeerTable, Progress, fmt, fmt_time,
    format_ranges, load_peers, markdown_table, mean, parse_ranges, peer_data_checks,
    run_meta, warn, write_json, write_png, write_text, yes_no,
)
from dirac.mapf import MapfResult, solve, trajectory_digest
from dirac.world.grid import Cell, Grid
from dirac.world.movingai import read_map, read_scen
from dirac.world.zones import ZoneLayout
from sim_backend.validator import solution_cost, validate

# Named planner configurations. "zones" is (rows, cols) and "overlap" (default 1)
# the band width of the ZoneLayout; every other key is passed to solve() as is
# (e.g. planner=...). Add a line here to benchmark another configuration.
CONFIGS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("dirac-pibt 1x1", dict(resolver="pibt", zones=(1, 1))),
    ("dirac-pibt 3x3", dict(resolver="pibt", zones=(3, 3))),
    ("dirac-force 1x1", dict(resolver="force", zones=(1, 1))),
)


@dataclass(frozen=True)
class Row:
    """One row of the issue's table, with its targets."""

    map: str
    agents: int
    soc_lb_target: float  # mean SoC/LB over solved instances must not exceed it
    beat_lacam_first: bool  # mean wall time must be below LaCAM3's first solution

    @property
    def label(self) -> str:
        return f"{self.map.split('-')[0]} {self.agents}"

    @property
    def tag(self) -> str:
        return self.label.replace(" ", "-")


ROWS: tuple[Row, ...] = (
    Row("random-32-32-10", 100, 1.25, False),
    Row("random-32-32-10", 200, 1.40, False),
    Row("random-32-32-10", 400, 1.90, False),
    Row("warehouse-10-20-10-2-1", 100, 1.10, False),
    Row("warehouse-10-20-10-2-1", 500, 1.40, True),
    Row("warehouse-10-20-10-2-1", 1000, 2.00, True),
)

SEED = 0
MAX_STEPS = 1000
ALL_SCENS = "1-25"
QUICK_SCENS = "1-3"

PEER_LABELS = {
    "pibt": "PIBT (pypibt)",
    "lacam3-10s": "LaCAM3 10 s",
    "lacam3-first": "LaCAM3 first",
}


# --------------------------------------------------------------------------- #
# Instances
# --------------------------------------------------------------------------- #


@dataclass(frozen=True)
class Instance:
    row: Row
    scen: int
    grid: Grid
    starts: list[Cell]
    goals: list[Cell]

    @property
    def key(self) -> PeerKey:
        return (self.row.map, self.scen, self.row.agents)


def map_path(data: Path, map_name: str) -> Path:
    return data / "mapf" / "movingai" / "maps" / f"{map_name}.map"


def scen_path(data: Path, map_name: str, scen: int) -> Path:
    return data / "mapf" / "movingai" / "scen-random" / f"{map_name}-random-{scen}.scen"


def plan_instances(data: Path, rows: Sequence[Row], scens: Sequence[int]) -> list[tuple[Row, int]]:
    """The (row, scenario) pairs whose files exist; the others are reported and skipped."""
    plan: list[tuple[Row, int]] = []
    for row in rows:
        if not map_path(data, row.map).is_file():
            warn(f"map {map_path(data, row.map)} absent: skipping row {row.label}")
            continue
        missing = [s for s in scens if not scen_path(data, row.map, s).is_file()]
        if missing:
            warn(f"{row.label}: scenario files {format_ranges(missing)} absent: skipped")
        plan.extend((row, s) for s in scens if s not in missing)
    return plan


def load_instance(data: Path, row: Row, scen: int, grids: dict[str, Grid]) -> Instance:
    """Read one instance; ``grids`` caches the maps already read."""
    if row.map not in grids:
        grids[row.map] = read_map(map_path(data, row.map))
    grid = grids[row.map]
    entries = read_scen(scen_path(data, row.map, scen), grid, row.agents)
    return Instance(row, scen, grid, [e.start for e in entries], [e.goal for e in entries])


# --------------------------------------------------------------------------- #
# Running and judging
# --------------------------------------------------------------------------- #


def run_solver(
    grid: Grid, starts: Sequence[Cell], goals: Sequence[Cell], options: Mapping[str, Any],
    seed: int, max_steps: int,
) -> tuple[MapfResult, float]:
    """The one call of ``dirac.mapf.solve``: (result, wall seconds of solve()).

    Distance fields are computed inside solve() (no cache shared between runs),
    so the time includes them, as the peers' times include theirs.
    """
    opts = dict(options)
    rows, cols = opts.pop("zones", (1, 1))
    layout = ZoneLayout(grid.height, grid.width, rows, cols, overlap=opts.pop("overlap", 1))
    t0 = time.perf_counter()
    result = solve(grid, starts, goals, layout, seed=seed, max_steps=max_steps, **opts)
    return result, time.perf_counter() - t0


@dataclass
class Record:
    """One configuration on one instance. ``solved`` needs the planner's own verdict,
    every robot on its goal by the validator's count, and zero violations."""

    config: str
    map: str
    agents: int
    scen: int
    seed: int
    max_steps: int
    status: str  # solved | unsolved | invalid | error
    solved: bool = False
    planner_solved: bool | None = None
    valid: bool | None = None
    violations: dict[str, int] = field(default_factory=dict)
    collisions: int | None = None
    soc: int | None = None
    lb_soc: int | None = None
    soc_over_lb: float | None = None
    makespan: int | None = None
    lb_makespan: int | None = None
    at_goal: int | None = None
    steps: int | None = None
    wall_s: float | None = None
    digest: str | None = None
    error: str | None = None

    @property
    def key(self) -> PeerKey:
        return (self.map, self.scen, self.agents)


def judge(inst: Instance, config: str, result: MapfResult, wall: float, seed: int, max_steps: int) -> Record:
    report = validate(inst.grid.free, result.configs, forbid_rotations=True)
    cost = solution_cost(result.configs, result.goals) if not report.shape else None
    all_home = cost is not None and cost.all_at_goal
    solved = bool(result.solved) and report.ok and all_home
    status = "invalid" if not report.ok else ("solved" if solved else "unsolved")
    return Record(
        config, inst.row.map, inst.row.agents, inst.scen, seed, max_steps, status, solved,
        planner_solved=bool(result.solved), valid=report.ok,
        violations={k: v for k, v in report.counts.items() if v}, collisions=report.collisions,
        soc=cost.soc if cost else None, lb_soc=result.lb_soc,
        soc_over_lb=(cost.soc / result.lb_soc) if cost and result.lb_soc else None,
        makespan=cost.makespan if cost else None, lb_makespan=result.lb_makespan,
        at_goal=cost.at_goal if cost else None, steps=result.steps, wall_s=wall,
        digest=trajectory_digest(result.configs),
    )


def run_one(inst: Instance, config: str, options: Mapping[str, Any], seed: int, max_steps: int) -> Record:
    """Solve and judge; an exception becomes an 'error' record (the run goes on)."""
    try:
        result, wall = run_solver(inst.grid, inst.starts, inst.goals, options, seed, max_steps)
    except Exception as exc:  # noqa: BLE001 - a benchmark reports, it does not stop
        last = exception_line(exc)
        return Record(config, inst.row.map, inst.row.agents, inst.scen, seed, max_steps, "error", error=last)
    return judge(inst, config, result, wall, seed, max_steps)


def progress_note(rec: Record) -> str:
    if rec.status == "solved":
        return f"solved, SoC/LB {fmt(rec.soc_over_lb)}, {fmt_time(rec.wall_s)} s"
    if rec.status == "unsolved":
        return f"unsolved ({rec.at_goal}/{rec.agents} at goal), {fmt_time(rec.wall_s)} s"
    if rec.status == "invalid":
        return f"INVALID {rec.violations}"
    return f"ERROR {rec.error}"


def run_all(
    data: Path, plan: Sequence[tuple[Row, int]], configs: Sequence[tuple[str, dict[str, Any]]],
    seed: int, max_steps: int,
) -> list[Record]:
    progress = Progress(len(plan) * len(configs))
    grids: dict[str, Grid] = {}
    records: list[Record] = []
    for row, scen in plan:
        inst = load_instance(data, row, scen, grids)
        for name, options in configs:
            progress.start(f"{row.label} scen {scen} {name}")
            rec = run_one(inst, name, options, seed, max_steps)
            progress.done(progress_note(rec))
            records.append(rec)
    return records


# --------------------------------------------------------------------------- #
# Summaries
# --------------------------------------------------------------------------- #


@dataclass(frozen=True)
class Line:
    """One solver's figures on one row: ours (a configuration) or a peer's."""

    solver: str
    ours: bool
    runs: int  # instances with a result
    solved: int
    invalid: int | None  # ours only: runs with violations or errors
    soc_lb: float | None  # mean over this solver's solved instances
    wall_s: float | None  # mean over all its instances
    vs_lacam_first: float | None  # wall_s / LaCAM3 first solution's mean time

    def targets(self, row: Row, expected: int) -> tuple[bool, bool, bool | None]:
        """(all solved, SoC/LB target, wall-time target or None where there is none)."""
        all_solved = self.runs == expected and self.solved == expected and expected > 0
        soc_ok = self.soc_lb is not None and self.soc_lb <= row.soc_lb_target
        time_ok = None
        if row.beat_lacam_first:
            time_ok = self.vs_lacam_first is not None and self.vs_lacam_first < 1.0
        return all_solved, soc_ok, time_ok


def ratio(a: float | None, b: float | None) -> float | None:
    return a / b if a is not None and b else None


def lacam_first_time(peers: Mapping[str, PeerTable], keys: Sequence[PeerKey]) -> float | None:
    table = peers.get("lacam3-first", {})
    return mean(table[k].time_s for k in keys if k in table)


def our_line(name: str, records: Sequence[Record], lacam_t: float | None) -> Line:
    wall = mean(r.wall_s for r in records)
    return Line(
        name, True, len(records), sum(r.solved for r in records),
        sum(r.status in ("invalid", "error") for r in records),
        mean(r.soc_over_lb for r in records if r.solved), wall, ratio(wall, lacam_t),
    )


def peer_line(name: str, table: PeerTable, keys: Sequence[PeerKey], lacam_t: float | None) -> Line:
    results = [table[k] for k in keys if k in table]
    wall = mean(p.time_s for p in results)
    return Line(
        PEER_LABELS.get(name, name), False, len(results), sum(p.solved for p in results), None,
        mean(p.soc_over_lb for p in results), wall, ratio(wall, lacam_t),
    )


def row_lines(
    row: Row, records: Sequence[Record], configs: Sequence[str], peers: Mapping[str, PeerTable]
) -> tuple[list[Line], list[PeerKey]]:
    """Our configurations then the peers, over the instances we ran for ``row``."""
    mine = [r for r in records if (r.map, r.agents) == (row.map, row.agents)]
    keys = sorted({r.key for r in mine})
    lacam_t = lacam_first_time(peers, keys)
    lines = [our_line(c, [r for r in mine if r.config == c], lacam_t) for c in configs]
    lines += [peer_line(name, table, keys, lacam_t) for name, table in peers.items()]
    return lines, keys


def row_table(row: Row, lines: Sequence[Line], expected: int) -> str:
    t_time = "wall < LaCAM3 first" if row.beat_lacam_first else "wall target"
    headers = ["solver", "solved", "invalid", "SoC/LB", "wall s", "x LaCAM3 first",
               f"solved {expected}/{expected}", f"SoC/LB <= {row.soc_lb_target:.2f}", t_time]
    body: list[list[Any]] = []
    for ln in lines:
        all_ok, soc_ok, time_ok = ln.targets(row, expected)
        body.append([
            ln.solver, f"{ln.solved}/{ln.runs}", ln.invalid, fmt(ln.soc_lb), fmt_time(ln.wall_s),
            fmt(ln.vs_lacam_first, 2), yes_no(all_ok), yes_no(soc_ok), yes_no(time_ok),
        ])
    body.append(["target", f"{expected}/{expected}", 0, f"<= {row.soc_lb_target:.2f}", None,
                 "< 1" if row.beat_lacam_first else None, None, None, None])
    return markdown_table(headers, body)


def targets_table(rows: Sequence[Row], lines_by_row: Mapping[Row, list[Line]], expected: Mapping[Row, int]) -> str:
    headers = ["row", "configuration", "solved", "SoC/LB", "SoC/LB target", "x LaCAM3 first", "targets met"]
    body = []
    for row in rows:
        for ln in (x for x in lines_by_row[row] if x.ours):
            checks = [c for c in ln.targets(row, expected[row]) if c is not None]
            body.append([
                row.label, ln.solver, f"{ln.solved}/{ln.runs}", fmt(ln.soc_lb), f"<= {row.soc_lb_target:.2f}",
                fmt(ln.vs_lacam_first, 2) + (" (< 1)" if row.beat_lacam_first else ""),
                f"{sum(checks)}/{len(checks)}" + (" all" if all(checks) else ""),
            ])
    return markdown_table(headers, body)


# --------------------------------------------------------------------------- #
# Per-instance table
# --------------------------------------------------------------------------- #


def our_cell(rec: Record | None) -> str:
    if rec is None:
        return "–"
    if rec.status == "solved":
        return fmt(rec.soc_over_lb)
    if rec.status == "unsolved":
        return f"x {rec.at_goal}/{rec.agents}"
    if rec.status == "invalid":
        return f"INVALID ({rec.collisions} coll.)"
    return "ERROR"


def peer_cell(table: PeerTable | None, key: PeerKey) -> str:
    if table is None or key not in table:
        return "–"
    p = table[key]
    if p.solved:
        return fmt(p.soc_over_lb)
    return f"x {p.at_goal}/{key[2]}" if p.at_goal is not None else "x"


def peer_time(table: PeerTable | None, key: PeerKey) -> str:
    return fmt_time(table[key].time_s) if table and key in table else "–"


def instance_table(row: Row, records: Sequence[Record], configs: Sequence[str], peers: Mapping[str, PeerTable]) -> str:
    """SoC/LB per scenario (x k/N: unsolved, k robots on goal), ours beside each peer."""
    mine = {(r.scen, r.config): r for r in records if (r.map, r.agents) == (row.map, row.agents)}
    scens = sorted({s for s, _ in mine})
    headers = ["scen", "lb_soc"]
    for c in configs:
        headers += [c, "s"]
    headers += ["PIBT", "PIBT s", "LaCAM3 10 s", "LaCAM3 first", "first s"]
    pibt, ten, first = peers.get("pibt"), peers.get("lacam3-10s"), peers.get("lacam3-first")
    body = []
    for s in scens:
        key = (row.map, s, row.agents)
        lb = next((r.lb_soc for (sc, _), r in mine.items() if sc == s and r.lb_soc is not None), None)
        line: list[Any] = [s, lb]
        for c in configs:
            rec = mine.get((s, c))
            line += [our_cell(rec), fmt_time(rec.wall_s) if rec else "–"]
        line += [peer_cell(pibt, key), peer_time(pibt, key), peer_cell(ten, key),
                 peer_cell(first, key), peer_time(first, key)]
        body.append(line)
    return markdown_table(headers, body)


# --------------------------------------------------------------------------- #
# Checks, plot, report
# --------------------------------------------------------------------------- #


def lb_checks(records: Sequence[Record], peers: Mapping[str, PeerTable]) -> list[str]:
    """Our lower bound against each peer's, per instance."""
    notes = []
    seen: dict[PeerKey, int] = {}
    for r in records:
        if r.lb_soc is not None:
            seen.setdefault(r.key, r.lb_soc)
    for key, lb in sorted(seen.items()):
        theirs = {n: t[key].lb_soc for n, t in peers.items() if key in t and t[key].lb_soc not in (None, lb)}
        if theirs:
            notes.append(f"{key}: our lb_soc {lb}, peers {theirs}")
    return notes


def plot(path: Path, rows: Sequence[Row], lines_by_row: Mapping[Row, list[Line]], title: str) -> None:
    groups = [r.label for r in rows]
    solvers = [ln.solver for ln in lines_by_row[rows[0]]]

    def series(attr: str, skip: Sequence[str] = ()) -> dict[str, list[float | None]]:
        return {
            s: [next((getattr(ln, attr) for ln in lines_by_row[r] if ln.solver == s), None) for r in rows]
            for s in solvers if s not in skip
        }

    first = PEER_LABELS["lacam3-first"]
    time_targets = [
        next((ln.wall_s for ln in lines_by_row[r] if ln.solver == first), None) if r.beat_lacam_first else None
        for r in rows
    ]
    write_png(path, [
        BarPanel("mean SoC / LB over solved instances (n/a: none solved)", "SoC / LB", groups,
                 series("soc_lb"), [r.soc_lb_target for r in rows], "target (at most)"),
        BarPanel("mean wall time per instance (LaCAM3 10 s is a fixed budget, not shown)", "seconds",
                 groups, series("wall_s", skip=[PEER_LABELS["lacam3-10s"]]), time_targets,
                 "target: below LaCAM3 first", log=True),
    ], title)


def report_header(meta: Mapping[str, Any], scens: Sequence[int], seed: int, max_steps: int) -> str:
    return "\n".join([
        f"scenarios {format_ranges(scens)} (scen-random), seed {seed}, at most {max_steps} steps; "
        f"git {meta['git']}, {meta['date']}, Python {meta['python']}, {meta['machine']}",
        "SoC/LB: mean over each solver's own solved instances (SoC = last step off goal + 1). "
        "wall s: mean over all instances; ours = dirac.mapf.solve() on this machine now, "
        "peers' = their CSVs (another run on a shared 2-core machine), so 'x LaCAM3 first' is indicative.",
        "solved (ours): planner says solved, validator: every robot on its goal and no violation "
        "(vertex, swap, rotation, ...). invalid = runs with violations or errors; never counted as solved.",
    ])


@dataclass
class Report:
    rows: list[Row]
    lines: dict[Row, list[Line]]
    expected: dict[Row, int]
    checks: list[str]


def build_report(rows: Sequence[Row], records: Sequence[Record], configs: Sequence[str],
                 peers: Mapping[str, PeerTable]) -> Report:
    ran = [r for r in rows if any((x.map, x.agents) == (r.map, r.agents) for x in records)]
    lines: dict[Row, list[Line]] = {}
    expected: dict[Row, int] = {}
    keys: set[PeerKey] = set()
    for row in ran:
        lines[row], row_keys = row_lines(row, records, configs, peers)
        expected[row] = len(row_keys)
        keys.update(row_keys)
    checks = peer_data_checks(peers, keys) + lb_checks(records, peers)
    return Report(ran, lines, expected, checks)


def summary_text(rep: Report, header: str) -> str:
    parts = ["# MAPF benchmark", "", header, ""]
    for row in rep.rows:
        parts += [f"## {row.map}, N = {row.agents}", "", row_table(row, rep.lines[row], rep.expected[row]), ""]
    parts += ["## Targets", "", targets_table(rep.rows, rep.lines, rep.expected), ""]
    parts += ["## Data checks", ""] + [f"- {c}" for c in rep.checks or ["none"]] + [""]
    return "\n".join(parts)


def instances_text(rep: Report, records: Sequence[Record], configs: Sequence[str],
                   peers: Mapping[str, PeerTable]) -> str:
    parts = ["# Per instance", "", "SoC/LB where solved; `x k/N`: unsolved with k robots on goal at the end.", ""]
    for row in rep.rows:
        parts += [f"## {row.map}, N = {row.agents}", "", instance_table(row, records, configs, peers), ""]
    return "\n".join(parts)


def write_outputs(out: Path, rep: Report, summary: str, records: Sequence[Record], configs: Sequence[str],
                  peers: Mapping[str, PeerTable], payload: dict[str, Any]) -> list[Path]:
    md, js, png = out / "mapf.md", out / "mapf.json", out / "mapf.png"
    write_text(md, summary + "\n" + instances_text(rep, records, configs, peers))
    payload["summary"] = [
        {"row": row.label, "map": row.map, "agents": row.agents, **asdict(ln),
         "targets": dict(zip(("all_solved", "soc_lb", "wall"), ln.targets(row, rep.expected[row])))}
        for row in rep.rows for ln in rep.lines[row]
    ]
    payload["data_checks"] = rep.checks
    payload["records"] = [asdict(r) for r in records]
    write_json(js, payload)
    plot(png, rep.rows, rep.lines, f"DiRAC MAPF benchmark, scenarios {payload['settings']['scens']}")
    return [md, js, png]


# --------------------------------------------------------------------------- #
# Command line
# --------------------------------------------------------------------------- #


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scens", default=ALL_SCENS, help=f"scenario numbers, e.g. 1-25 or 1,4,7 (default {ALL_SCENS})")
    ap.add_argument("--quick", action="store_true", help=f"scenarios {QUICK_SCENS} only (overrides --scens)")
    ap.add_argument("--configs", help="comma-separated configuration names (default: all): "
                    + ", ".join(n for n, _ in CONFIGS))
    ap.add_argument("--rows", help="comma-separated rows (default: all): " + ", ".join(r.tag for r in ROWS))
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--max-steps", type=int, default=MAX_STEPS)
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help=f"shared data dir (default {DEFAULT_DATA})")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output dir (default {DEFAULT_OUT})")
    args = ap.parse_args(argv)
    if args.quick:
        args.scens = QUICK_SCENS
    try:
        args.scen_list = parse_ranges(args.scens)
    except ValueError as exc:
        ap.error(str(exc))
    if args.max_steps < 1:
        ap.error("--max-steps must be at least 1")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    configs = pick(args.configs, CONFIGS, lambda c: c[0], "configuration")
    rows = pick(args.rows, ROWS, lambda r: r.tag, "row")
    if not (args.data / "mapf").is_dir():
        warn(f"MAPF data not found at {args.data / 'mapf'}: skipping the MAPF benchmark")
        return 0
    plan = plan_instances(args.data, rows, args.scen_list)
    if not plan:
        warn("no MAPF instance found: nothing to run")
        return 0
    peers = load_peers(args.data / "peers")
    meta = run_meta(sys.argv if argv is None else ["mapf_bench.py", *argv])
    scens_run = sorted({s for _, s in plan})
    records = run_all(args.data, plan, configs, args.seed, args.max_steps)
    names = [n for n, _ in configs]
    rep = build_report(rows, records, names, peers)
    summary = summary_text(rep, report_header(meta, scens_run, args.seed, args.max_steps))
    print(summary, flush=True)
    payload: dict[str, Any] = {"benchmark": "mapf", "meta": meta, "settings": {
        "scens": format_ranges(scens_run), "seed": args.seed, "max_steps": args.max_steps,
        "configs": [{"name": n, "options": o} for n, o in configs],
        "rows": [asdict(r) for r in rows],
    }}
    for path in write_outputs(args.out, rep, summary, records, names, peers, payload):
        print(f"wrote {path}")
    bad = [r for r in records if r.status in ("invalid", "error")]
    if bad:
        warn(f"{len(bad)} run(s) invalid or failed: see the 'invalid' column and {args.out / 'mapf.json'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
