"""``dirac launch --faults``: the ``dirac sim`` fault language applied to
real processes. A fault starts when the fleet's highest tick (the world's
count) reaches its tick; a window also ends by wall time (``window_s``)
when the fleet stalls.

    crash=robot7@100, crash-leader[=zone2]@200, crash-super@400   kill -9
    restart[=robot7]@600                                           start it again (its state dir kept)
    loss=0.1                            nftables: drop 10% of LCM datagrams on input, whole run
    lossburst=0.5@100-200               the same, in a window
    partition=zone4@300-500, partition=robot3+robot5@..., partition=leader=zone4@...
                                        the chosen robots cut off from the other robots and the
                                        controller (mesh.py: per-process namespaces on a bridge);
                                        the world is never cut (a robot's HAL is its own hardware)

Not between processes (refused): dup, reorder, delay, crash-random.
"""

from __future__ import annotations

import time
from typing import Callable

from ..sim.faults import FaultEvent, FaultPlan
from ..sim.network import LinkModel

SUPPORTED = ("crash", "crash-leader", "crash-super", "restart", "lossburst", "partition")


def makes_loss(plan: FaultPlan) -> bool:
    """The plan drops datagrams (nftables in the run's namespace)."""
    return plan.link.loss > 0 or any(e.kind == "lossburst" for e in plan.events)


def check_plan(plan: FaultPlan, isolated: bool) -> None:
    base = LinkModel()
    for name in ("dup", "reorder"):
        if getattr(plan.link, name) != getattr(base, name):
            raise ValueError(f"--faults: {name} cannot be made between processes (loss and lossburst can)")
    if plan.link.delay_ms != base.delay_ms:
        raise ValueError("--faults: delay cannot be made between processes (no netem in this kernel)")
    for ev in plan.events:
        if ev.kind == "partition" and not isolated:
            raise ValueError("--faults: a partition is made with nftables between namespaces: add --isolate")
        if ev.kind not in SUPPORTED:
            raise ValueError(f"--faults: {ev.kind} is not supported by dirac launch (supported: "
                             f"{', '.join(SUPPORTED)}, loss)")
    if makes_loss(plan) and not isolated:
        raise ValueError("--faults: loss is made with nftables inside the run's namespace: add --isolate")


class ProcessFaults:
    """Applies a plan's events to a launch (``crash(r)``, ``restart(r)``,
    ``set_loss(p)``), looked up against the world's status."""

    def __init__(self, plan: FaultPlan, crash: Callable[[int, str], None], restart: Callable[[int], None],
                 set_loss: Callable[[float], None], home_zone: Callable[[int], int], window_s: float = 20.0,
                 partition: Callable[[set[int]], None] = lambda robots: None,
                 heal: Callable[[], int] = lambda: 0) -> None:
        self.partition, self.heal = partition, heal
        self.plan = plan
        self.pending = list(plan.events)
        self.crash_, self.restart_, self.set_loss, self.home_zone = crash, restart, set_loss, home_zone
        self.window_s = window_s
        self.open: list[tuple[FaultEvent, float]] = []
        self.crashed: set[int] = set()
        self.log: list[str] = []

    def start(self) -> None:
        if self.plan.link.loss > 0:
            self.set_loss(self.plan.link.loss)
            self.log.append(f"loss {self.plan.link.loss:g} on every LCM datagram (nftables, input hook)")

    def step(self, tick: int, status: dict) -> None:
        while self.pending and self.pending[0].at <= tick:
            ev = self.pending.pop(0)
            self._begin(ev, tick, status)
        for ev, t0 in list(self.open):
            if tick >= ev.until or time.monotonic() - t0 > self.window_s:
                self.open.remove((ev, t0))
                note = ""
                if ev.kind == "partition":
                    note = f" ({self.heal()} datagrams dropped at the cut)"
                else:
                    self.set_loss(self.plan.link.loss)
                self.log.append(f"tick {tick}: end {ev}{note}")

    def _begin(self, ev: FaultEvent, tick: int, status: dict) -> None:
        if ev.kind == "lossburst":
            self.set_loss(ev.value or 0.0)
            self.open.append((ev, time.monotonic()))
            self.log.append(f"tick {tick}: {ev}")
            return
        if ev.kind == "partition":
            robots = self._cut_off(ev.target, status)
            self.partition(robots)
            self.open.append((ev, time.monotonic()))
            self.log.append(f"tick {tick}: {ev}: robots {sorted(robots)} cut off")
            return
        if ev.kind == "restart":
            who = sorted(self.crashed) if ev.target is None else [int(ev.target[5:])]
            for r in who:
                if r in self.crashed:
                    self.crashed.discard(r)
                    self.restart_(r)
                    self.log.append(f"tick {tick}: restart robot {r}")
            return
        r = self._victim(ev, status)
        if r is None or r in self.crashed:
            self.log.append(f"tick {tick}: {ev}: no victim")
            return
        self.crashed.add(r)
        self.crash_(r, str(ev))
        self.log.append(f"tick {tick}: kill -9 robot {r} ({ev})")

    def _cut_off(self, target: str, status: dict) -> set[int]:
        if target.startswith("leader="):
            r = status.get("leader_of", {}).get(target[len("leader=zone"):])
            return {r} if r is not None and r >= 0 else set()
        if target.startswith("zone"):
            z = int(target[4:])
            return {r for r, cell in enumerate(status.get("positions", [])) if self.home_zone(cell) == z}
        return {int(x[5:]) for x in target.split("+")}

    def _victim(self, ev: FaultEvent, status: dict) -> int | None:
        if ev.kind == "crash":
            return int(ev.target[5:])
        if ev.kind == "crash-super":
            return status.get("super")
        leaders = {int(z): r for z, r in status.get("leader_of", {}).items() if r >= 0}
        if ev.target is not None:
            return leaders.get(int(ev.target[4:]))
        if not leaders:
            return None
        pop: dict[int, int] = {}
        for cell in status.get("positions", []):
            z = self.home_zone(cell)
            pop[z] = pop.get(z, 0) + 1
        z = max(sorted(leaders), key=lambda z: pop.get(z, 0))  # the busiest zone (lowest id on a tie)
        return leaders[z]
