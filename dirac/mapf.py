"""One-shot and lifelong MAPF runs of the planner, in process (sans-I/O).

These drive the same per-zone resolver and grant rule the protocol runs,
with every robot's state updated as its agent would: waiting time (ticks
since it was last on its goal) and the stuck counter.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, Sequence

from dataclasses import replace

from .planning.decision import FleetStep, PlannerConfig, Tick, make_resolver
from .planning.guidance import FieldMemo, Guidance
from .planning.state import RobotState
from .world.distance import Distances, lower_bound
from .world.grid import Cell, Config, Grid
from .world.zones import ZoneLayout

Progress = Callable[[int, int], None]  # (step, robots on goal)


@dataclass
class MapfResult:
    configs: list[Config]
    goals: list[Cell]
    solved: bool
    steps: int
    distances: Distances = field(repr=False)

    @property
    def at_goal(self) -> int:
        return sum(c == g for c, g in zip(self.configs[-1], self.goals))

    @cached_property
    def lower_bound(self) -> tuple[int, int]:
        """(SoC, makespan) bounds; computed on demand, it is not planning work."""
        return lower_bound(self.distances, self.configs[0], self.goals)

    @property
    def lb_soc(self) -> int:
        return self.lower_bound[0]

    @property
    def lb_makespan(self) -> int:
        return self.lower_bound[1]


def trajectory_digest(configs: Sequence[Sequence[int]], *extra: Sequence[int]) -> str:
    """SHA-256 of the trajectories (one line per step, cells comma-separated),
    then of any further integer sequences (e.g. job results)."""
    h = hashlib.sha256()
    for q in (*configs, *extra):
        h.update(",".join(map(str, q)).encode())
        h.update(b"\n")
    return h.hexdigest()


class Bookkeeping:
    """What each robot's agent tracks between ticks: waiting time, and the
    stuck counter s = ticks since it last came closer to its goal than ever
    before (reaching the goal the first time counts; shuttling on and off
    it, or back and forth, does not)."""

    def __init__(self, states: Sequence[RobotState], fields: Distances | Guidance):
        self.fields = FieldMemo(fields)
        self.best = [self.fields(s.goal)[s.cell] for s in states]

    def advance(self, states: Sequence[RobotState], tick: Tick) -> list[RobotState]:
        moves, evictions, routes = tick
        fields, best = self.fields, self.best
        memo = fields.memo  # a plain dict read first: this loop runs for every robot every tick
        out = []
        for k, (s, m) in enumerate(zip(states, moves)):
            field = memo.get(s.goal)
            d = (field if field is not None else fields(s.goal))[m]
            if d < best[k]:
                best[k], stuck = d, 0
            else:
                stuck = s.stuck + 1
            ev = evictions.get(s.robot) if m == s.cell and evictions else None  # dropped once it moved
            route = routes.get(s.robot, s.route) if routes else s.route
            if route:
                route = route[1:] if route[0] == m else ()  # off its route: dropped
            out.append(RobotState(
                s.robot, m, s.goal, s.job_priority, 0 if m == s.goal else s.waiting + 1,
                stuck, ev, route, s.rank,
            ))
        return out


def solve(
    grid: Grid,
    starts: Sequence[Cell],
    goals: Sequence[Cell],
    zones: ZoneLayout,
    config: PlannerConfig = PlannerConfig(),
    *,
    resolver: str | None = None,
    seed: int | None = None,
    max_steps: int = 1000,
    distances: Distances | None = None,
    progress: Progress | None = None,
) -> MapfResult:
    """Run until every robot stands on its goal or ``max_steps`` ticks.
    ``resolver`` and ``seed`` override the config's."""
    if resolver is not None:
        config = replace(config, resolver=resolver)
    if seed is not None:
        config = replace(config, seed=seed)
    _check_instance(grid, starts, goals)
    distances = distances or Distances(grid)
    planner, fields = make_resolver(config, grid, zones, distances, goal_cells=goals)
    step = FleetStep(grid, zones, planner)
    states = [RobotState(i, s, g) for i, (s, g) in enumerate(zip(starts, goals))]
    fields.prefetch(goals)
    for i, (s, g) in enumerate(zip(starts, goals)):
        if fields.field(g)[s] == fields.unreachable:
            raise ValueError(f"robot {i}: goal {g} is unreachable from {s}")
    if config.rank_by_distance:  # PIBT's tie-break: the farther robot first
        states = [s._replace(rank=fields.field(s.goal)[s.cell]) for s in states]
    book = Bookkeeping(states, fields)
    configs: list[Config] = [list(starts)]
    goals = list(goals)
    for tick in range(max_steps):
        if configs[-1] == goals:
            break
        outcome = step(states, tick)
        moves = outcome.moves
        states = book.advance(states, outcome)
        configs.append(moves)
        if progress:
            progress(tick + 1, sum(m == g for m, g in zip(moves, goals)))
    return MapfResult(
        configs, goals, configs[-1] == goals, len(configs) - 1, distances
    )


def _check_instance(grid: Grid, starts: Sequence[Cell], goals: Sequence[Cell]) -> None:
    if len(starts) != len(goals):
        raise ValueError(f"{len(starts)} starts but {len(goals)} goals")
    for what, cells in (("start", starts), ("goal", goals)):
        for i, c in enumerate(cells):
            grid.check_free(c, f"robot {i}'s {what}")
        if len(set(cells)) != len(cells):
            dup = next(c for c in cells if list(cells).count(c) > 1)
            raise ValueError(f"two robots share {what} cell {dup}")
