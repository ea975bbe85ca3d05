"""Lifelong MAPF: every robot takes the next task (in file order) when it
has visited every errand of its current one. League of Robot Runners
instances (a problem .json, or .agents + .tasks files) or a seeded random
stream."""

from __future__ import annotations

import argparse
import random
import time

from sim_backend.validator import validate

from .. import lifelong
from ..world.lorr import read_agents, read_problem, read_tasks
from ..world.movingai import read_map
from .common import Progress, add_planner_options, emit, planner_config, zone_layout

HELP = "lifelong MAPF (League of Robot Runners tasks, or random)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--problem", help="LoRR problem .json (names map, agents and tasks)")
    p.add_argument("--map", help="map file (with --agents-file/--tasks-file, or --agents)")
    p.add_argument("--agents-file", help="LoRR .agents file")
    p.add_argument("--tasks-file", help="LoRR .tasks file")
    p.add_argument("--agents", type=int, metavar="N", help="N robots on random cells with random tasks")
    p.add_argument("--steps", type=int, required=True, metavar="T", help="run T ticks")
    p.add_argument("--no-validate", action="store_true", help="skip the validator (it keeps the whole trajectory)")
    add_planner_options(p, lifelong=True)


def _instance(args: argparse.Namespace):
    if args.problem:
        prob = read_problem(args.problem)
        return prob.grid, list(prob.starts), iter(prob.tasks)
    if not args.map:
        raise ValueError("give --problem, or --map with --agents-file/--tasks-file or --agents")
    grid = read_map(args.map)
    if args.agents_file or args.tasks_file:
        if not (args.agents_file and args.tasks_file):
            raise ValueError("--agents-file and --tasks-file go together")
        return grid, read_agents(args.agents_file, grid), iter(read_tasks(args.tasks_file, grid))
    if not args.agents or args.agents < 1:
        raise ValueError("--agents N (N >= 1) is needed without agents and tasks files")
    rng = random.Random(args.seed)
    return grid, lifelong.random_starts(grid, args.agents, rng), lifelong.random_tasks(grid, rng)


def run(args: argparse.Namespace) -> int:
    if args.steps < 1:
        raise ValueError(f"--steps must be at least 1, got {args.steps}")
    t0 = time.perf_counter()
    grid, starts, tasks = _instance(args)
    zones = zone_layout(args, grid)
    progress = Progress(args.steps, "lifelong", enabled=not args.json)
    t1 = time.perf_counter()
    result = lifelong.run(grid, starts, tasks, zones, args.steps, planner_config(args, lifelong=True), progress)
    wall = time.perf_counter() - t1
    progress.close()
    collisions = None
    if not args.no_validate:
        collisions = validate(grid.free, result.configs, forbid_rotations=True).collisions
    out = {
        "robots": len(starts),
        "steps": result.steps,
        "errands_completed": result.errands,
        "tasks_completed": result.tasks,
        "errands_per_step": round(result.errands_per_step, 4),
        "errands_per_step_first_500": round(result.errands_per_step_over(500), 4),
        "errands_per_step_first_2000": round(result.errands_per_step_over(2000), 4),
        "ms_per_step": round(1000 * wall / result.steps, 3),
        "wall_s": round(wall, 3),
        "load_s": round(t1 - t0, 3),
        "collisions": collisions,
        "zones": args.zones,
        "digest": result.digest,
    }
    emit(out, args.json, f"dirac lifelong: {grid.name}, {len(starts)} robots, {args.steps} steps, zones {args.zones}")
    return 0 if not collisions else 1
