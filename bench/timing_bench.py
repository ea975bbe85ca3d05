"""What timing decides: each seed run twice in dirac sim, once as is (1 ms
deliveries) and once with slow, reordered deliveries and nothing lost
(``delay=1-40,reorder=0.2,reorder-ms=100``: what processes on a loaded machine
or a DDS bus see). The run's outcome should not change unless the run says
what timing decided (``timing``: a timeout fired, a message came after its
round). A seed is

* *same*: one digest;
* *timed*: two digests, and the runs say timing decided something;
* *silent*: two digests and neither run says so — a timing dependence the
  report misses (the figure to drive to 0).

    .venv/bin/python bench/timing_bench.py                  # 1,000 seeds, 8 robots, 2x2 zones
    .venv/bin/python bench/timing_bench.py --seeds 200 --agents 16 --jobs 20

Writes bench/out/timing.md and timing.json; exit status 1 if any seed is silent.
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import time
from pathlib import Path
from typing import Any, Sequence

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import markdown_table, run_meta, write_json, write_text  # noqa: E402

from dirac.cli import build_parser  # noqa: E402
from dirac.cli.sim import scenario  # noqa: E402
from dirac.sim.faults import parse_faults  # noqa: E402
from dirac.sim.fleet import FleetSim  # noqa: E402

SLOW = "delay=1-40,reorder=0.2,reorder-ms=100"
OUT = Path(__file__).resolve().parent / "out"


def one(job: tuple[int, list[str], str]) -> dict[str, Any]:
    seed, base, slow = job
    args = build_parser().parse_args(["sim", *base, "--seed", str(seed)])
    runs = [FleetSim(scenario(args, seed, f)).run().summary for f in (None, parse_faults(slow))]
    fired = [{k: v for k, v in s["timing"].items() if v} for s in runs]
    same = runs[0]["digest"] == runs[1]["digest"]
    kind = "same" if same else ("timed" if any(fired) else "silent")
    return {"seed": seed, "kind": kind, "fired": fired, "finished": [s["finished"] for s in runs],
            "clean": all(not s["collisions"] and not s["jobs_lost"] and not s["jobs_duplicated"] for s in runs)}


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="timing_bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=1000)
    p.add_argument("--start", type=int, default=1)
    p.add_argument("--agents", type=int, default=8)
    p.add_argument("--jobs", type=int, default=10)
    p.add_argument("--zones", default="2x2")
    p.add_argument("--slow", default=SLOW, help="the second run's delivery faults (no loss)")
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args(argv)
    base = ["--agents", str(a.agents), "--jobs", str(a.jobs), "--zones", a.zones]
    jobs = [(s, base, a.slow) for s in range(a.start, a.start + a.seeds)]
    t0, rows = time.perf_counter(), []
    with multiprocessing.Pool(a.workers) as pool:
        for i, r in enumerate(pool.imap(one, jobs), 1):
            rows.append(r)
            if r["kind"] == "silent" or i % 100 == 0:
                print(f"[{i}/{len(jobs)}] seed {r['seed']}: {r['kind']}", file=sys.stderr, flush=True)
    wall = time.perf_counter() - t0
    count = {k: sum(r["kind"] == k for r in rows) for k in ("same", "timed", "silent")}
    unclean = [r["seed"] for r in rows if not r["clean"]]
    table = markdown_table(["seeds", "same", "timed", "silent", "unclean", "wall s"],
                           [[len(rows), count["same"], count["timed"], count["silent"], len(unclean), f"{wall:.0f}"]])
    silent = [r["seed"] for r in rows if r["kind"] == "silent"]
    text = (f"# What timing decides: {a.agents} robots, {a.jobs} jobs, {a.zones} zones, second run `{a.slow}`\n\n"
            f"{table}\n\nsilent seeds: {silent or 'none'}\n")
    print(text)
    write_text(OUT / "timing.md", text)
    write_json(OUT / "timing.json", {"meta": run_meta(sys.argv), "count": count, "silent": silent,
                                     "unclean": unclean, "rows": rows})
    return 1 if silent or unclean else 0


if __name__ == "__main__":
    sys.exit(main())
