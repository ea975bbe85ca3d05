"""EXPERIMENT (docs/experiments/locality): the scale bench's row, or its null-round
floor, over the default link (each copy's delay uniform in 1-3 ms) or a fixed
2 ms one (every copy of a send at once, delivered in robot order).

    .venv/bin/python docs/experiments/locality/run.py ROBOTS TICKS uniform|fixed [--floor]
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "bench"))
from scale_bench import LORR_DIR, MAP_NAME, jobs_for, zones_for  # noqa: E402

from common import DEFAULT_DATA  # noqa: E402
from dirac.jobs_stream import random_jobs  # noqa: E402
from dirac.sim.faults import FaultPlan  # noqa: E402
from dirac.sim.fleet import FleetSim, Scenario, random_starts  # noqa: E402
from dirac.sim.network import LinkModel  # noqa: E402
from dirac.sim.null_round import NullFleet  # noqa: E402
from dirac.world.movingai import read_map  # noqa: E402
from dirac.world.zones import ZoneLayout  # noqa: E402


class Stamped(FleetSim):
    first: float | None = None

    def _advance(self, tick: int) -> None:
        if self.first is None:
            self.first = time.perf_counter()
        super()._advance(tick)


def main(n: int, ticks: int, link_name: str, null: bool) -> None:
    grid = read_map(next(Path(DEFAULT_DATA, *LORR_DIR).rglob(MAP_NAME)))
    rows, cols = zones_for(n, grid.height, grid.width)
    layout = ZoneLayout(grid.height, grid.width, rows, cols, 1)
    rng = np.random.default_rng(0)
    starts = random_starts(grid, n, rng)
    link = LinkModel((2.0, 2.0)) if link_name == "fixed" else LinkModel()
    sc = Scenario(grid, layout, starts, [], seed=0, max_ticks=ticks, faults=FaultPlan(link=link))
    if null:
        sim = NullFleet(sc)
        sim.run()
        us = (time.perf_counter() - sim.first_move[0]) / (sim.max_tick * n) * 1e6
        print(f"{link_name} link, null round: {n} robots, {sim.max_tick} ticks, {us:.1f} us/robot-tick")
        return
    jobs = random_jobs(grid, layout, jobs_for(n, ticks), rng, spread="uniform", window_ms=ticks * sc.step_ms)
    sim = Stamped(replace(sc, jobs=jobs))
    s = sim.run().summary
    us = (time.perf_counter() - sim.first) / (s["ticks"] * n) * 1e6
    print(f"{link_name} link: {n} robots, {s['ticks']} ticks, {us:.0f} us/robot-tick, "
          f"{s['collisions']} collisions, {s['jobs_done']} jobs done, digest {s['digest'][:16]}")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--floor"]
    main(int(args[0]), int(args[1]), args[2], "--floor" in sys.argv)
