"""The deterministic-simulation sweep at scale: 10,000 seeds of random faults.

Each seed is exactly the run ``dirac sim --sweep`` and ``tests/test_fleet_sweep.py``
make for it: 3 robots and 3 random jobs on the paper map (3x3 zones), the fault
plan ``random_faults(default_rng([seed, 1]), 3, 9, 150)`` (base loss up to 0.3,
duplication, reordering, up to three crashes each restarted, partitions, loss
bursts, all healed before tick 105), at most 150 rounds (``--max-ticks``: a
leader's skip of round numbers counts one). A run *violates* if the
world or the controller saw a collision, a lost or duplicated job, two digests
for one zone round or two super-leaders in a term; it is *unfinished* if jobs
were left after those rounds. Every unfinished seed is run again with 1,000:
*slow* if it then finishes, *stuck* if not.

    .venv/bin/python bench/sweep_bench.py                 # 10,000 seeds (~45 min on 2 cores)
    .venv/bin/python bench/sweep_bench.py --quick         # 500 seeds
    .venv/bin/python bench/sweep_bench.py --seeds 2000 --start 500 --workers 2

Prints the table and every failing seed's replay command; writes
bench/out/sweep.md, sweep.json and sweep.png (ticks each run took). Exit
status 1 if any seed violated an invariant.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any, Sequence

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import markdown_table, run_meta, warn, write_json, write_text  # noqa: E402

from dirac.cli import build_parser  # noqa: E402
from dirac.cli.sim import scenario as cli_scenario  # noqa: E402
from dirac.sim.faults import random_faults  # noqa: E402
from dirac.sim.fleet import FleetSim  # noqa: E402

AGENTS, JOBS, MAX_TICKS, ZONES, LONG_TICKS = 3, 3, 150, 9, 1000
OUT = Path(__file__).resolve().parent / "out"


def argv(seed: int, max_ticks: int = MAX_TICKS) -> list[str]:
    return ["sim", "--agents", str(AGENTS), "--jobs", str(JOBS), "--max-ticks", str(max_ticks), "--seed", str(seed)]


def run_seed(seed: int, max_ticks: int = MAX_TICKS) -> dict[str, Any]:
    plan = random_faults(np.random.default_rng([seed, 1]), AGENTS, ZONES, MAX_TICKS)
    res = FleetSim(cli_scenario(build_parser().parse_args(argv(seed, max_ticks)), seed, plan)).run()
    s = res.summary
    return {"seed": seed, "faults": str(plan), "violations": dict(res.violations), "finished": bool(s["finished"]),
            "ticks": int(s["ticks"]), "jobs_done": int(s["jobs_done"]),
            "replay": f"dirac {' '.join(argv(seed, max_ticks))} --faults '{plan}'"}


def run_long(seed: int) -> dict[str, Any]:
    return run_seed(seed, LONG_TICKS)


def sweep(seeds: list[int], workers: int) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    started, step = time.perf_counter(), max(1, len(seeds) // 50)
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(workers) as pool:
        for r in pool.imap(run_seed, seeds, chunksize=8):
            out.append(r)
            if len(out) % step == 0 or len(out) == len(seeds):
                bad = sum(1 for x in out if x["violations"] or not x["finished"])
                el = time.perf_counter() - started
                print(f"[{len(out)}/{len(seeds)}] {bad} failing so far  (elapsed {el:.0f} s, "
                      f"eta {el / len(out) * (len(seeds) - len(out)):.0f} s)", file=sys.stderr, flush=True)
        slow = [r["seed"] for r in out if not r["violations"] and not r["finished"]]
        longer = {r["seed"]: r for r in pool.imap(run_long, slow)}
    for r in out:
        if r["seed"] in longer:
            r["long"] = {k: longer[r["seed"]][k] for k in ("finished", "ticks", "violations")}
    return out


def summarise(rows: list[dict[str, Any]], wall: float) -> tuple[list[list[Any]], Counter]:
    kinds: Counter = Counter()
    for r in rows:
        kinds.update(k for k, v in r["violations"].items() if v)
    violated = sum(1 for r in rows if r["violations"])
    unfinished = [r for r in rows if not r["violations"] and not r["finished"]]
    slow = sum(1 for r in unfinished if r.get("long", {}).get("finished"))
    table = [
        ["seeds run", len(rows), "-"],
        ["with a violation", violated, "0"],
        ["unfinished in 150 rounds", len(unfinished), "-"],
        ["  of them finished within 1,000 rounds (slow)", slow, "-"],
        ["  of them still unfinished (stuck)", len(unfinished) - slow, "0"],
        ["finished in 150 rounds", sum(1 for r in rows if r["finished"] and not r["violations"]), "-"],
        ["wall s", f"{wall:.0f}", "-"],
        ["seeds / s", f"{len(rows) / wall:.2f}" if wall > 0 else "-", "-"],
    ]
    return table, kinds


def compact(meta: dict, table: list, kinds: Counter, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """sweep.json: every failing seed in full (faults, replay, the longer
    run), the others as [seed, ticks] (10,000 full rows were 3 MB)."""
    failing = [r for r in rows if r["violations"] or not r["finished"]]
    return {"meta": meta, "table": table, "violations_by_kind": dict(kinds), "failing": failing,
            "finished": [[r["seed"], r["ticks"]] for r in rows if not (r["violations"] or not r["finished"])]}


def write_png(path: Path, rows: list[dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fin = [r["ticks"] for r in rows if r["finished"] and not r["violations"]]
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.hist(fin, bins=range(0, MAX_TICKS + 6, 5), color="#4c72b0")
    ax.set_xlabel("ticks until every job was done")
    ax.set_ylabel("seeds")
    ax.set_title(f"fleet sweep: {len(rows)} seeds, {len(rows) - len(fin)} not finished in {MAX_TICKS} rounds")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv_: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10_000)
    ap.add_argument("--start", type=int, default=0)
    ap.add_argument("--workers", type=int, default=len(os.sched_getaffinity(0)))
    ap.add_argument("--quick", action="store_true", help="500 seeds")
    args = ap.parse_args(argv_)
    n = 500 if args.quick else args.seeds
    if n <= 0 or args.start < 0 or args.workers <= 0:
        ap.error("--seeds and --workers must be > 0, --start >= 0")
    seeds = list(range(args.start, args.start + n))
    t0 = time.perf_counter()
    rows = sweep(seeds, args.workers)
    wall = time.perf_counter() - t0
    table, kinds = summarise(rows, wall)
    failing = [r for r in rows if r["violations"] or not r["finished"]]
    meta = run_meta(sys.argv if argv_ is None else list(argv_))
    md = [f"# Fleet sweep\n\nseeds {seeds[0]}-{seeds[-1]}; git {meta['git']}, {meta['date']}, {meta['machine']}\n",
          markdown_table(["", "count", "target"], table), ""]
    if kinds:
        md.append("violations by kind: " + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())) + "\n")
    md += ["## Failing seeds (replay with the command)\n"] + [
        f"- seed {r['seed']}: {r['violations'] or 'unfinished'}"
        f"{'' if 'long' not in r else (' (finishes at round %d given 1,000 rounds)' % r['long']['ticks'] if r['long']['finished'] else ' (stuck after 1,000 rounds)')}"
        f": `{r['replay']}`" for r in failing]
    write_text(OUT / "sweep.md", "\n".join(md) + "\n")
    write_json(OUT / "sweep.json", compact(meta, table, kinds, rows))
    write_png(OUT / "sweep.png", rows)
    print(markdown_table(["", "count", "target"], table))
    for r in failing:
        print(f"seed {r['seed']}: {r['violations'] or 'unfinished'}  replay: {r['replay']}")
    print(f"wrote {OUT / 'sweep.md'}, {OUT / 'sweep.json'}, {OUT / 'sweep.png'}")
    violated = sum(1 for r in rows if r["violations"])
    if violated:
        warn(f"{violated} seed(s) violated an invariant")
    return 1 if violated else 0


if __name__ == "__main__":
    sys.exit(main())
