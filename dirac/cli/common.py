"""What the subcommands share: options, progress on stderr, output."""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from ..planning.decision import RESOLVERS, PlannerConfig
from ..world.grid import Grid
from ..world.zones import ZoneLayout, parse_zones


def add_planner_options(p: argparse.ArgumentParser, zones: str = "1x1", lifelong: bool = False) -> None:
    base = PlannerConfig.lifelong() if lifelong else PlannerConfig()
    p.add_argument("--zones", default=zones, metavar="RxC", help=f"zone layout (default {zones})")
    p.add_argument("--overlap", type=int, default=1, metavar="K", help="overlap band in cells (default 1)")
    p.add_argument("--resolver", default="pibt", choices=sorted(RESOLVERS), help="conflict resolver (default pibt; 'force' is the paper's model)")
    p.add_argument("--seed", type=int, default=0, help="seed of every random choice (default 0)")
    p.add_argument("--one-way", type=float, default=base.one_way, metavar="P", help=f"extra cost of a step against a corridor's flow (default {base.one_way}; 0: off)")
    if not lifelong:
        p.add_argument("--goal-penalty", type=float, default=base.goal_penalty, metavar="P", help=f"extra cost of entering another robot's goal (default {base.goal_penalty})")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def planner_config(args: argparse.Namespace, lifelong: bool = False) -> PlannerConfig:
    kw = dict(resolver=args.resolver, seed=args.seed, one_way=args.one_way)
    if lifelong:
        return PlannerConfig.lifelong(**kw)
    return PlannerConfig(goal_penalty=args.goal_penalty, **kw)


def zone_layout(args: argparse.Namespace, grid: Grid) -> ZoneLayout:
    rows, cols = parse_zones(args.zones)
    return ZoneLayout(grid.height, grid.width, rows, cols, args.overlap)


class Progress:
    """A progress line on stderr: rewritten in place on a terminal, a line
    every 10% otherwise (logs stay short)."""

    def __init__(self, total: int, label: str, enabled: bool = True) -> None:
        self.total, self.label, self.enabled = total, label, enabled
        self.tty = sys.stderr.isatty()
        self.start = time.perf_counter()
        self._last_decile = -1

    def __call__(self, done: int, extra: int) -> None:
        if not self.enabled:
            return
        decile = 10 * done // max(1, self.total)
        if not self.tty and decile == self._last_decile and done != self.total:
            return
        self._last_decile = decile
        elapsed = time.perf_counter() - self.start
        bar = "#" * (20 * done // max(1, self.total))
        line = f"{self.label} [{bar:<20}] {done}/{self.total} steps, {extra} done, {elapsed:.1f}s"
        print(("\r" + line) if self.tty else line, end="" if self.tty else "\n", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.enabled and self.tty:
            print(file=sys.stderr)


def emit(result: dict[str, Any], as_json: bool, title: str) -> None:
    """Print a result as JSON, or as an aligned table ending with the digest."""
    if as_json:
        print(json.dumps(result, sort_keys=True))
        return
    print(title)
    width = max(len(k) for k in result)
    for k, v in result.items():
        if k != "digest":
            print(f"  {k:<{width}}  {_fmt(v)}")
    if "digest" in result:
        print(f"digest {result['digest']}")


def _fmt(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)
