"""Lifelong MAPF: robots take the next task when they finish one (sans-I/O).

A task is a sequence of errand cells (League of Robot Runners). Robot i
starts on task i; whenever a robot has visited every errand of its task it
takes the next task in file order (a greedy queue, as the LoRR start kit's
default). With no tasks left it holds its cell. The planner is the same
per-zone resolver and grant rule as everywhere else.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field, replace
from typing import Callable, Iterator, Sequence

from .mapf import Bookkeeping, trajectory_digest
from .planning.decision import FleetStep, PlannerConfig, make_resolver
from .planning.state import NO_GOAL, RobotState
from .world.distance import Distances
from .world.grid import Cell, Config, Grid
from .world.zones import ZoneLayout

Task = tuple[Cell, ...]
Progress = Callable[[int, int], None]  # (step, errands done so far)


@dataclass
class LifelongResult:
    steps: int
    errands: int  # errands completed
    tasks: int  # tasks completed
    per_step: list[int]  # errands completed at each step
    configs: list[Config] = field(repr=False)
    digest: str = ""

    @property
    def errands_per_step(self) -> float:
        return self.errands / self.steps if self.steps else 0.0

    def errands_per_step_over(self, steps: int) -> float:
        window = self.per_step[:steps]
        return sum(window) / len(window) if window else 0.0


class TaskQueue:
    """Tasks in file order; each robot walks its task's errands in order."""

    def __init__(self, tasks: Iterator[Task], robots: int) -> None:
        self._tasks = tasks
        self.current: list[list[Cell]] = [list(self._next() or ()) for _ in range(robots)]
        self.done_tasks = 0

    def _next(self) -> Task | None:
        return next(self._tasks, None)

    def goal(self, robot: int) -> Cell:
        errands = self.current[robot]
        return errands[0] if errands else NO_GOAL

    def reached(self, robot: int) -> None:
        """The robot stands on its errand: tick it off, maybe take a new task."""
        errands = self.current[robot]
        errands.pop(0)
        if not errands:
            self.done_tasks += 1
            self.current[robot] = list(self._next() or ())


def random_tasks(grid: Grid, rng: random.Random) -> Iterator[Task]:
    """An endless seeded stream of one-errand tasks on free cells."""
    free = grid.free_cells().tolist()
    while True:
        yield (rng.choice(free),)


def random_starts(grid: Grid, n: int, rng: random.Random) -> list[Cell]:
    free = grid.free_cells().tolist()
    if n > len(free):
        raise ValueError(f"{n} robots do not fit the {len(free)} free cells of {grid.name or 'the map'}")
    return sorted(rng.sample(free, n))


def run(
    grid: Grid,
    starts: Sequence[Cell],
    tasks: Iterator[Task],
    zones: ZoneLayout,
    steps: int,
    config: PlannerConfig = PlannerConfig.lifelong(),
    progress: Progress | None = None,
) -> LifelongResult:
    """Run ``steps`` ticks of lifelong MAPF."""
    if len(set(starts)) != len(starts):
        raise ValueError("two robots share a start cell")
    for i, c in enumerate(starts):
        grid.check_free(c, f"robot {i}'s start")
    config = replace(config, goal_penalty=0.0)  # goals change: no static goal set to avoid
    queue = TaskQueue(tasks, len(starts))
    planner, fields = make_resolver(config, grid, zones, Distances(grid))
    step = FleetStep(grid, zones, planner)
    states = [RobotState(i, c, queue.goal(i)) for i, c in enumerate(starts)]
    states = [s._replace(goal=s.cell) if s.goal == NO_GOAL else s for s in states]
    fields.prefetch(s.goal for s in states)
    book = Bookkeeping(states, fields)
    configs: list[Config] = [list(starts)]
    per_step: list[int] = []
    for tick in range(steps):
        states = book.advance(states, step(states, tick))
        configs.append([s.cell for s in states])
        states, done = _hand_out(states, queue, book)
        per_step.append(done)
        if progress:
            progress(tick + 1, sum(per_step))
    result = LifelongResult(steps, sum(per_step), queue.done_tasks, per_step, configs)
    result.digest = trajectory_digest(configs, per_step)
    return result


def _hand_out(
    states: list[RobotState], queue: TaskQueue, book: Bookkeeping
) -> tuple[list[RobotState], int]:
    """Tick off reached errands and give those robots their next goal."""
    done = 0
    out = []
    for s in states:
        if s.goal == s.cell and queue.goal(s.robot) == s.cell:
            queue.reached(s.robot)
            done += 1
            goal = queue.goal(s.robot)
            s = s._replace(goal=s.cell if goal == NO_GOAL else goal, waiting=0, stuck=0, route=())
            book.best[s.robot] = book.fields(s.goal)[s.cell]
        out.append(s)
    return out, done
