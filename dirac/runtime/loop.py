"""The real-time loop: a sans-I/O machine driven over a Transport (and a HAL).

Each pass: wait (``select``) until a datagram, HAL news or the earliest
deadline; hand every datagram to ``machine.handle``, every HAL outcome to
``machine.on_move_done``, and call ``machine.on_timer`` once its deadline
has come. Outputs are applied in order, as the simulator's ``_apply`` does:
``Publish`` to the bus, ``Move`` to the HAL, ``Persist`` to stable storage
(before anything after it), ``Subscribe``/``Unsubscribe`` to the bus.
SIGINT/SIGTERM end the loop cleanly.
"""

from __future__ import annotations

import json
import os
import select
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Protocol

from ..protocol.io import Move, Persist, Publish, Subscribe, Unsubscribe
from ..transport import Transport
from .clock import Clock
from .store import StateDir, replace_atomically

MAX_WAIT_S = 0.1  # a pass at least this often: signals, status, stop conditions
SPIN_LIMIT = 1000  # on_timer calls in a row whose deadline does not move: back off 1 ms


class Machine(Protocol):
    def handle(self, channel: str, data: bytes, now: float) -> list: ...
    def on_timer(self, now: float) -> list: ...
    def next_deadline(self) -> float: ...


@dataclass
class Counters:
    handled: int = 0
    timers: int = 0
    moves: int = 0
    outcomes: int = 0
    persists: int = 0
    passes: int = 0


class Runtime:
    def __init__(self, name: str, machine: Machine, bus: Transport, clock: Clock, *, hal=None,
                 store: StateDir | None = None, status_path: Path | None = None,
                 status_every_s: float = 1.0, describe: Callable[[], dict] | None = None,
                 status_in_place: bool = False) -> None:
        self.name, self.machine, self.bus, self.clock = name, machine, bus, clock
        self.hal, self.store = hal, store
        self.status_path, self.status_every_s = status_path, status_every_s
        self.status_file = InPlace(status_path) if status_path is not None and status_in_place else None
        self.describe = describe or (lambda: {})
        self.n = Counters()
        self.stopping = False
        self.started = time.monotonic()
        self._next_status = 0.0

    # ----------------------------------------------------------- outputs
    def apply(self, outputs) -> None:
        """Subscriptions first: a socket opened after the batch's messages
        went out could miss their answers (a robot's tick ack lets a zone it
        just entered open the round whose tick it must hear)."""
        bus = self.bus
        subs = [o for o in outputs if type(o) is Subscribe]
        for o in subs:
            bus.subscribe(o.channel)
        for o in outputs if not subs else [o for o in outputs if type(o) is not Subscribe]:
            t = type(o)
            if t is Publish:
                bus.publish(o.channel, o.data)
            elif t is Move:
                self.n.moves += 1
                self.hal.command(o.tick, o.cell, self.clock.now())
            elif t is Persist:
                self.n.persists += 1
                if self.store is not None:
                    self.store.write(o.key, o.value)
            elif t is Unsubscribe:
                bus.unsubscribe(o.channel)

    # ----------------------------------------------------------- the loop
    def install_signals(self) -> None:
        def stop(signum, frame):
            self.stopping = True
        signal.signal(signal.SIGTERM, stop)
        signal.signal(signal.SIGINT, stop)

    def run(self, until: Callable[[], bool] = lambda: False, max_s: float | None = None) -> None:
        """Until a signal, ``until()`` or ``max_s`` seconds of wall time."""
        end = None if max_s is None else time.monotonic() + max_s
        if not hasattr(self, "cpu0"):
            self.cpu0 = sum(os.times()[:2])  # the machine's CPU from here (start-up excluded)
        fds = [self.bus.fileno()]
        if self.hal is not None and self.hal.fileno() is not None:
            fds.append(self.hal.fileno())
        spins = 0
        while not self.stopping and not until() and (end is None or time.monotonic() < end):
            self.n.passes += 1
            now = self.clock.now()
            due = self._deadline()
            wait = min(MAX_WAIT_S, max(0.0, (due - now) / 1000.0))
            if wait > 0:
                try:
                    select.select(fds, [], [], wait)
                except (OSError, ValueError):
                    pass
            spins = self._pass(spins)
            self._status()
        self._status(force=True)

    def _deadline(self) -> float:
        d = self.machine.next_deadline()
        if self.hal is not None:
            d = min(d, self.hal.next_deadline())
        return d

    def _pass(self, spins: int) -> int:
        m, now = self.machine, self.clock.now()
        for r in self.bus.receive(0.0):
            self.n.handled += 1
            self.apply(m.handle(r.channel, r.data, now))
        if self.hal is not None:
            for res in self.hal.poll(now):
                self.n.outcomes += 1
                self.apply(m.on_move_done(res.tick, res.cell, res.ok, now))
            self.hal.on_timer(self.clock.now())
        now = self.clock.now()
        if m.next_deadline() <= now:
            self.n.timers += 1
            self.apply(m.on_timer(now))
            if m.next_deadline() <= now:
                spins += 1
                if spins >= SPIN_LIMIT:  # a deadline that does not move: a bug, never a hot loop
                    time.sleep(0.001)
                return spins
        return 0

    # ----------------------------------------------------------- status
    def status(self) -> dict:
        st = self.bus.stats
        return {"name": self.name, "pid": os.getpid(), "t_ms": round(self.clock.now(), 1),
                "up_s": round(time.monotonic() - self.started, 2), "cpu_s": round(sum(os.times()[:2]), 3),
                "cpu_run_s": round(sum(os.times()[:2]) - getattr(self, "cpu0", 0.0), 3),
                "in": st.received, "out": st.published,
                "dropped": dict(st.dropped), **vars(self.n), **self.describe()}

    def _status(self, force: bool = False) -> None:
        t = time.monotonic()
        if not force and t < self._next_status:
            return
        self._next_status = t + self.status_every_s
        s = self.status()
        line = " ".join(f"{k}={v}" for k, v in s.items() if k not in ("name", "pid"))
        print(f"[{self.name}] {line}", file=sys.stderr, flush=True)
        if self.status_file is not None:
            self.status_file.write(json.dumps(s, default=str).encode())
        elif self.status_path is not None:
            write_json(self.status_path, s)


class InPlace:
    """A file rewritten in place: one ``pwrite`` at offset 0, padded with
    spaces to the longest text before it (JSON allows them), so no
    truncate or rename: a robot's status each second, which as a temp file
    and rename cost a sixth of a plain robot's CPU at 100 robot processes
    on one disk. A reader may see a torn text, and reads again (the launcher
    decides on the world's and the controller's status, which stay atomic)."""

    def __init__(self, path: Path) -> None:
        self.fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
        self.size = 0

    def write(self, data: bytes) -> None:
        pad = self.size - len(data)
        os.pwrite(self.fd, data + b" " * pad if pad > 0 else data, 0)
        self.size = max(self.size, len(data))


def write_json(path: Path, obj: dict) -> None:
    replace_atomically(path, json.dumps(obj, default=str).encode(), fsync=False)
