"""Where a robot-tick goes: one scale row run again with a stopwatch around
each part of the simulator's work.

Every handler a node runs (``Node.handle_msg`` by topic, ``on_timer``,
``on_move_done``, each with its bookkeeping: ``Node._after``), the
simulator's publishing (``FleetSim._apply``: the decode once per
publication, the network's copies and queueing, the world's commands), its
rescheduling (``FleetSim._reschedule``: a node's next deadline and the
timer queue), the job controller and the world's polls are timed with
``time.perf_counter``; the rest of the wall time is the event loop itself
(popping, dispatching). Wrapping costs two clock reads per call: the
instrumented row is slower than the timed one, and the table says by how
much.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

from sim_backend.world import World

from dirac.controller import JobController
from dirac.protocol.node import Node
from dirac.protocol.wire import parse_channel
from dirac.sim.fleet import FleetSim

LOOP = "the event loop (the rest)"


@dataclass
class Stopwatch:
    seconds: Counter = field(default_factory=Counter)  # part -> wall s
    calls: Counter = field(default_factory=Counter)
    on: bool = False

    def rows(self, total_s: float, robot_ticks: int) -> list[tuple[str, float, float]]:
        """(part, us per robot-tick, calls per robot-tick), largest first, the loop's remainder last."""
        rt = max(1, robot_ticks)
        rows = [(k, v / rt * 1e6, self.calls[k] / rt) for k, v in self.seconds.most_common()]
        rest = total_s - sum(self.seconds.values())
        return rows + [(LOOP, rest / rt * 1e6, float("nan"))]


def _timed(watch: Stopwatch, fn: Callable, part: Callable[..., str]) -> Callable:
    clock = time.perf_counter

    def wrapper(*args):
        if not watch.on:
            return fn(*args)
        t0 = clock()
        try:
            return fn(*args)
        finally:
            k = part(*args)
            watch.seconds[k] += clock() - t0
            watch.calls[k] += 1
    return wrapper


def _topic(_node, channel, _msg, _now) -> str:
    return f"handle {parse_channel(channel)[1]}"


def _named(name: str) -> Callable[..., str]:
    return lambda *_: name


PARTS: tuple[tuple[type, str, Callable[..., str]], ...] = (
    (Node, "handle_msg", _topic),
    (Node, "on_timer", _named("node timers (Node.on_timer)")),
    (Node, "on_move_done", _named("move done (Node.on_move_done)")),
    (FleetSim, "_apply", _named("publishing (FleetSim._apply: decode once, copies, queueing; world commands)")),
    (FleetSim, "_reschedule", _named("rescheduling (next deadline, timer queue)")),
    (JobController, "handle", _named("job controller")),
    (JobController, "on_timer", _named("job controller")),
    (World, "poll", _named("world polls")),
)


@contextmanager
def stopwatch() -> Iterator[Stopwatch]:
    """The parts wrapped (class attributes) while inside; switch ``on`` to time."""
    watch = Stopwatch()
    saved = [(cls, name, cls.__dict__[name]) for cls, name, _ in PARTS]
    try:
        for cls, name, part in PARTS:
            setattr(cls, name, _timed(watch, cls.__dict__[name], part))
        yield watch
    finally:
        for cls, name, fn in saved:
            setattr(cls, name, fn)
