"""Job costs, bids and the leader's assignment rule (pure functions).

A member bids its cost for the open jobs of each zone it belongs to; the
leader of the job's zone gives each job, highest priority first, to the
cheapest idle bidder (ties: lower robot id). The cost function is
pluggable; the default is the shortest-path length on the map.
"""

from __future__ import annotations

from typing import Callable, Iterable, Mapping, Sequence

import dirac_msgs as m

from ..world.distance import Distances
from ..world.grid import Cell

CostFn = Callable[[Cell, Cell], int]  # (robot's cell, job's cell) -> cost
UNREACHABLE = 1 << 30


def path_cost(distances: Distances) -> CostFn:
    """Shortest 4-connected path length (the paper's cost)."""
    def cost(cell: Cell, goal: Cell) -> int:
        d = int(distances.field(goal)[cell])
        return d if d < distances.unreachable else UNREACHABLE
    return cost


def job_order(job: m.job_t) -> tuple[int, int]:
    return (-job.priority, job.job_id)


def choose_bids(cell: Cell, open_jobs: Iterable[m.job_t], cost: CostFn, k: int) -> list[tuple[int, int]]:
    """(job id, cost) of the k jobs a robot at ``cell`` bids for: highest
    priority first, then cheapest; unreachable jobs are not bid for."""
    scored = []
    for j in open_jobs:
        c = cost(cell, j.cell)
        if c < UNREACHABLE:
            scored.append((-j.priority, c, j.job_id))
    scored.sort()
    return [(job_id, c) for _, c, job_id in scored[:k]]


def assign(
    open_jobs: Sequence[m.job_t], idle: Iterable[int], bids: Mapping[int, Mapping[int, int]]
) -> list[tuple[int, int, int]]:
    """(job id, robot, cost): each job, highest priority first, to its
    cheapest idle bidder; a robot takes at most one job."""
    free = set(idle)
    out = []
    for job in sorted(open_jobs, key=job_order):
        best = None
        for robot in free:
            c = bids.get(robot, {}).get(job.job_id)
            if c is not None and (best is None or (c, robot) < best):
                best = (c, robot)
        if best is not None:
            free.discard(best[1])
            out.append((job.job_id, best[1], best[0]))
    return out
