"""The fleet simulator's event loop (dirac/sim/event_loop.py): the steps in
which a delivery alone is due, run without the loop's other checks, are
the steps the plain loop runs, in the same order; and a send queued as one
stream (FleetSim._enqueue) is delivered copy by copy as an entry per copy is."""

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
    (10, 8, 5, "loss=0.1,dup=0.05,crash-leader@40,restart@50", None, False),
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


class Traced(FleetSim):
    """Records every delivery a node or the controller handles: (time, seq, receiver, channel)."""

    def __init__(self, sc: Scenario) -> None:
        self.delivered: list[tuple[float, int, int, str]] = []
        super().__init__(sc)
        handle = self.controller.handle

        def controller_handle(channel, data, now):
            self.delivered.append((*self.last_event, -1, channel))
            return handle(channel, data, now)

        self.controller.handle = controller_handle

    def _spawn(self, r: int) -> None:
        super()._spawn(r)
        node = self._node[r]
        handle, handle_msg = node.handle, node.handle_msg

        def traced(channel, data, now):
            self.delivered.append((*self.last_event, r, channel))
            return handle(channel, data, now)

        def traced_msg(channel, msg, now):
            self.delivered.append((*self.last_event, r, channel))
            return handle_msg(channel, msg, now)

        node.handle, node.handle_msg = traced, traced_msg


class PerCopy(Traced):
    fanout = 1 << 30  # every copy its own entry in the queue


class AllStreams(Traced):
    fanout = 0  # every send one stream


@pytest.mark.parametrize("n, jobs, seed, faults, delay", [
    (12, 10, 3, "none", None),
    (10, 8, 5, "loss=0.1,dup=0.05,reorder=0.2,crash-leader@40,restart@60", None),  # copies out of order
    (8, 6, 7, "none", (2.0, 2.0)),  # a fixed delay: a send's copies all at one time, in seq order
])
def test_a_send_queued_as_a_stream_is_delivered_as_an_entry_per_copy(n: int, jobs: int, seed: int, faults: str,
                                                                     delay: tuple[float, float] | None) -> None:
    sc = scenario(n, jobs, seed, faults, delay)
    runs = [cls(sc) for cls in (PerCopy, AllStreams, Traced)]
    results = [r.run().summary for r in runs]
    per_copy = runs[0].delivered
    assert len(per_copy) > 1000 and len({(t, s) for t, s, _, _ in per_copy}) == len(per_copy)
    assert per_copy == sorted(per_copy)  # (time, seq) order
    for r, res in zip(runs[1:], results[1:]):
        assert r.delivered == per_copy
        assert res["digest"] == results[0]["digest"] and res["ticks"] == results[0]["ticks"]
