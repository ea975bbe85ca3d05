"""One-shot MAPF on a MovingAI instance: the first N start/goal pairs of a
scenario, planned by the fleet's per-zone resolver and checked by the
independent validator."""

from __future__ import annotations

import argparse
import time

from sim_backend.validator import solution_cost, validate

from ..mapf import solve, trajectory_digest
from ..world.movingai import read_map, read_scen
from .common import Progress, add_planner_options, emit, planner_config, zone_layout

HELP = "one-shot MAPF on a MovingAI map and scenario"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--map", required=True, help="MovingAI .map file")
    p.add_argument("--scen", required=True, help="MovingAI .scen file")
    p.add_argument("--agents", type=int, required=True, metavar="N", help="use the first N lines of the scenario")
    p.add_argument("--max-steps", type=int, default=1000, metavar="K", help="give up after K steps (default 1000)")
    add_planner_options(p)


def run(args: argparse.Namespace) -> int:
    if args.agents < 1:
        raise ValueError(f"--agents must be at least 1, got {args.agents}")
    if args.max_steps < 1:
        raise ValueError(f"--max-steps must be at least 1, got {args.max_steps}")
    grid = read_map(args.map)
    entries = read_scen(args.scen, grid, args.agents)
    starts, goals = [e.start for e in entries], [e.goal for e in entries]
    zones = zone_layout(args, grid)
    progress = Progress(args.max_steps, "mapf", enabled=not args.json)
    t0 = time.perf_counter()
    result = solve(grid, starts, goals, zones, planner_config(args), max_steps=args.max_steps, progress=progress)
    wall = time.perf_counter() - t0
    progress.close()
    report = validate(grid.free, result.configs, forbid_rotations=True)
    cost = solution_cost(result.configs, goals)
    out = {
        "solved": bool(result.solved and report.ok and cost.at_goal == len(goals)),
        "agents": len(goals),
        "at_goal": cost.at_goal,
        "makespan": cost.makespan,
        "soc": cost.soc,
        "lb_soc": result.lb_soc,
        "lb_makespan": result.lb_makespan,
        "collisions": report.collisions,
        "violations": report.total,
        "steps": result.steps,
        "wall_s": round(wall, 4),
        "ms_per_step": round(1000 * wall / max(1, result.steps), 3),
        "zones": args.zones,
        "resolver": args.resolver,
        "digest": trajectory_digest(result.configs),
    }
    emit(out, args.json, f"dirac mapf: {grid.name}, {len(goals)} agents, zones {args.zones}, resolver {args.resolver}")
    return 0 if report.ok else 1
