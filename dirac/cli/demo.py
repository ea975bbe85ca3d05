"""The paper's experiment as real processes (the default): 30 robot
processes on the paper's 30x30 map with 3x3 zones and 50 jobs, over LCM
udpm multicast inside a private network namespace (``dirac launch
--isolate``); prints the results table and the digest and writes a picture
of the run.

``--planner``: the planner alone on the same map: 30 robots with seeded
random starts and goals, solved by DiRAC's default resolver and by the
paper's force model, checked by the independent validator."""

from __future__ import annotations

import argparse
import random
import sys
import time
from pathlib import Path

from sim_backend.validator import solution_cost, validate

from ..mapf import solve, trajectory_digest
from ..planning.decision import PlannerConfig
from ..viz.paths import render_paths
from ..world.maps import load_paper_map
from ..world.zones import ZoneLayout

HELP = "the paper's experiment as real processes (--planner: the planner demo)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--planner", action="store_true", help="the planner demo (one process, no protocol)")
    p.add_argument("--jobs", type=int, default=50, metavar="J", help="jobs (default 50; not --planner)")
    p.add_argument("--time-limit", type=float, default=100.0, metavar="S", help="wall seconds (default 100)")
    p.add_argument("--agents", type=int, default=30, metavar="N", help="robots (default 30)")
    p.add_argument("--seed", type=int, default=0, help="seed of starts, goals and the planner (default 0)")
    p.add_argument("--max-steps", type=int, default=300, metavar="K")
    p.add_argument("--out", default="out", help="folder for the picture (default out/)")


def run(args: argparse.Namespace) -> int:
    return run_planner(args) if args.planner else run_launch(args)


def run_launch(args: argparse.Namespace) -> int:
    from . import build_parser, launch

    png = Path(args.out) / "demo-launch.png"
    largs = build_parser().parse_args([
        "launch", "--paper", "--agents", str(args.agents), "--jobs", str(args.jobs), "--zones", "3x3",
        "--job-spread", "skewed", "--seed", str(args.seed), "--isolate", "--time-limit", str(args.time_limit),
        "--png", str(png), "--compare-sim", "--record", str(Path(args.out) / "demo-launch.log")])
    print(f"DiRAC demo: the paper's experiment as {args.agents} robot processes + world + job controller, "
          f"{args.jobs} jobs spread unevenly, 3x3 zones, LCM udpm in a private network namespace", flush=True)
    status = launch.run(largs)
    from . import render  # the recorded traffic, animated (dirac viz --replay plays the same log)

    try:
        render.run(build_parser().parse_args(["render", largs.record, "--out", str(Path(args.out) / "demo-launch.gif"),
                                              "--title", "dirac demo (recorded LCM traffic)"]))
        print(f"replay in a browser: dirac viz --replay {largs.record}")
    except ValueError as e:  # the run's own status stands; say why there is no animation
        print(f"dirac demo: no animation of the recorded log: {e}", file=sys.stderr)
    return status


def run_planner(args: argparse.Namespace) -> int:
    grid = load_paper_map()
    zones = ZoneLayout(grid.height, grid.width, 3, 3, 1)
    rng = random.Random(args.seed)
    free = grid.free_cells().tolist()
    if not 1 <= args.agents <= len(free) // 2:
        raise ValueError(f"--agents must be between 1 and {len(free) // 2}")
    starts = rng.sample(free, args.agents)
    goals = rng.sample(free, args.agents)
    print(f"DiRAC planner demo: {args.agents} robots on {grid.name} ({grid.height}x{grid.width}), 3x3 zones, seed {args.seed}")
    print(f"{'resolver':<10} {'solved':>6} {'at goal':>8} {'steps':>6} {'SoC':>6} {'SoC/LB':>7} {'collisions':>10} {'wall s':>7}")
    best = None
    ok = True
    for name in ("pibt", "force"):
        t0 = time.perf_counter()
        r = solve(grid, starts, goals, zones, PlannerConfig(resolver=name, seed=args.seed), max_steps=args.max_steps)
        wall = time.perf_counter() - t0
        rep = validate(grid.free, r.configs, forbid_rotations=True)
        cost = solution_cost(r.configs, goals)
        ok &= rep.ok
        print(f"{name:<10} {str(r.solved):>6} {cost.at_goal:>8} {r.steps:>6} {cost.soc:>6} {cost.soc / r.lb_soc:>7.3f} {rep.collisions:>10} {wall:>7.2f}")
        if best is None:
            best = r
    assert best is not None
    png = render_paths(grid, zones, best.configs, goals, Path(args.out) / "demo-planner.png",
                       f"DiRAC (pibt): {args.agents} robots, {best.steps} steps")
    print(f"lower bound: SoC {best.lb_soc}, makespan {best.lb_makespan}")
    print(f"picture: {png}")
    print(f"digest {trajectory_digest(best.configs)}")
    return 0 if ok else 1
