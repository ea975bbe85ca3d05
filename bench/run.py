"""Run every benchmark in order: ``make bench`` (or ``.venv/bin/python bench/run.py [--quick]``).

Each benchmark is a module in bench/ with ``main(argv) -> exit status``; add
one by appending its module name to BENCHMARKS (e.g. "lifelong_bench"). All
benchmarks run even if one fails; the exit status is the worst of theirs.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from typing import Sequence

BENCHMARKS: tuple[str, ...] = (
    "mapf_bench",
    "lifelong_bench",
    "fleet_bench",
    "scale_bench",
    "viz_bench",  # frame time of the dirac viz page with 1,000 robots (headless Chromium)
    "process_bench",  # robot processes in real time (root: namespaces)
    "hal_bench",  # one command -> done through each HAL link, beside the link's round trip
    "sweep_bench",  # 10,000 seeds: ~2 h on 2 cores (--quick: 500)
)


def run_benchmark(module_name: str, argv: list[str]) -> int:
    """Import bench/<module_name>.py and run its main(argv); a crash counts as status 2."""
    started = time.perf_counter()
    print(f"=== {module_name} {' '.join(argv)}".rstrip(), file=sys.stderr, flush=True)
    try:
        status = int(importlib.import_module(module_name).main(argv) or 0)
    except Exception as exc:  # noqa: BLE001 - report and carry on with the next benchmark
        print(f"=== {module_name} crashed: {exc!r}", file=sys.stderr, flush=True)
        import traceback

        traceback.print_exc()
        status = 2
    print(f"=== {module_name}: exit {status} after {time.perf_counter() - started:.0f} s", file=sys.stderr, flush=True)
    return status


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Run all DiRAC benchmarks in order.")
    ap.add_argument("--quick", action="store_true", help="passed to every benchmark: a short run")
    ap.add_argument("--only", help="comma-separated benchmark modules (default: all): " + ", ".join(BENCHMARKS))
    args = ap.parse_args(argv)
    names = [n.strip() for n in args.only.split(",")] if args.only else list(BENCHMARKS)
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        ap.error(f"unknown benchmark(s) {unknown}; choose from {list(BENCHMARKS)}")
    passthrough = ["--quick"] if args.quick else []
    return max((run_benchmark(n, passthrough) for n in names), default=0)


if __name__ == "__main__":
    sys.exit(main())
