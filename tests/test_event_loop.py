"""The fleet simulator's event loop (dirac/sim/event_loop.py): the steps in
which a delivery alone is due, run without the loop's other checks, are
the steps the plain loop runs, in the same order."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dirac.jobs_stream import random_jobs
from dirac.sim.faults import parse_faults
from dirac.sim.fleet import FleetSim, Scenario, random_starts
from dirac.sim.network import LinkModel
from dirac.world.maps import load_paper_map
from dirac.world.zones import ZoneLayout

GRID = load_paper_map()
LAYOUT = ZoneLayout(GRID.height, GRID.width, 3, 3, 1)


class PlainLoop(FleetSim):
    """Every step through ``_loop`` and ``_step``; counts what each step delivered."""

    def __init__(self, sc: Scenario) -> None:
        super().__init__(sc)
        self.trace: list[tuple[float, int]] = []  # (time, seq) of every delivery, in order

    def _deliveries_alone(self, time_limit: float, steps: int) -> int:
        return 0

    def _deliver(self, now: float, touched: list[int]) -> None:
        n = len(touched)
        super()._deliver(now, touched)
        self.trace.append((now, len(touched) - n))


class FastLoop(PlainLoop):
    def _deliveries_alone(self, time_limit: float, steps: int) -> int:
        ran = FleetSim._deliveries_alone(self, time_limit, steps)
        self.alone = getattr(self, "alone", 0) + ran
        return ran


def scenario(n: int, jobs: int, seed: int, faults: str = "none", delay: tuple[float, float] | None = None) -> Scenario:
    rng = np.random.default_rng(seed)
    plan = parse_faults(faults)
    if delay is not None:
        plan = dataclasses.replace(plan, link=LinkModel(delay_ms=delay))
    return Scenario(GRID, LAYOUT, random_starts(GRID, n, rng), random_jobs(GRID, LAYOUT, jobs, rng), seed=seed,
                    faults=plan, max_ticks=150)


@pytest.mark.parametrize("n, jobs, seed, faults, delay, most", [
    (12, 10, 3, "none", None, True),
    # faults pending (no short way), then none: the short way from the restart on
    (10, 8, 5, "loss=0.1,dup=0.05,crash-leader@40,restart@60", None, False),
    (8, 6, 7, "none", (2.0, 2.0), True),  # a fixed delay: many deliveries at one time
])
def test_deliveries_alone_are_the_plain_loops_steps(n: int, jobs: int, seed: int, faults: str,
                                                    delay: tuple[float, float] | None, most: bool) -> None:
    sc = scenario(n, jobs, seed, faults, delay)
    plain, fast = PlainLoop(sc), FastLoop(sc)
    a, b = plain.run().summary, fast.run().summary
    assert fast.alone > (len(fast.trace) // 2 if most else 0)  # steps that took the short way
    assert fast.trace == plain.trace  # the same deliveries at the same times, step by step
    assert a["digest"] == b["digest"] and a["ticks"] == b["ticks"] and a["sim_ms"] == b["sim_ms"]
    assert a["collisions"] == 0 and a["jobs_lost"] == 0
