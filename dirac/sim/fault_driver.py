"""The fleet simulator's fault schedule: crashes, restarts, partitions and
loss bursts, started and healed on the fleet's tick (``FleetSim``'s part
that runs a ``FaultPlan``; split off fleet.py)."""

from __future__ import annotations

from dataclasses import replace

from .faults import FaultEvent


class FaultDriver:
    """Mixed into ``FleetSim``: it uses the simulator's nodes, network,
    world, layout and fault log, and its ``_crash`` and ``_restart``."""

    def _due(self, tick: int) -> bool:
        return self.max_tick >= tick or self.now >= tick * self.sc.step_ms * 4

    def _faults(self) -> None:
        while self.pending_faults and self._due(self.pending_faults[0].at):
            self._start_fault(self.pending_faults.pop(0))
        for ev in list(self.open_windows):
            if self._due(ev.until):
                self.open_windows.remove(ev)
                self._end_fault(ev)

    def _start_fault(self, ev: FaultEvent) -> None:
        kind = ev.kind
        if kind == "crash":
            self._crash(_robot(ev.target), "crash")
        elif kind == "crash-leader":
            r = self._leader(ev.target)
            if r is not None:
                self._crash(r, f"leader of {ev.target or 'the busiest zone'}")
        elif kind == "crash-super":
            r = self._super()
            if r is not None:
                self._crash(r, "super-leader")
        elif kind == "crash-random":
            alive = sorted(self.nodes)
            k = min(int(ev.value or 1), len(alive))
            for r in sorted(int(x) for x in self.rng.choice(alive, size=k, replace=False)):
                self._crash(r, "random")
        elif kind == "restart":
            for r in ([_robot(ev.target)] if ev.target else sorted(self.crashed)):
                self._restart(r)
        elif kind == "partition":
            group = self._group(ev.target)
            self.net.partition([group])
            self.fault_log.append(f"t={self.now:.0f}ms tick {self.max_tick}: partition {sorted(group)}")
            self.open_windows.append(ev)
        elif kind == "lossburst":
            self.net.set_link(replace(self.sc.faults.link, loss=float(ev.value)))
            self.fault_log.append(f"t={self.now:.0f}ms tick {self.max_tick}: loss {ev.value}")
            self.open_windows.append(ev)

    def _end_fault(self, ev: FaultEvent) -> None:
        if ev.kind == "partition":
            self.net.partition(None)
        elif ev.kind == "lossburst":
            self.net.set_link(self.sc.faults.link)
        self.healed_at_tick = max(self.healed_at_tick, self.max_tick)
        self.fault_log.append(f"t={self.now:.0f}ms tick {self.max_tick}: {ev.kind} healed")

    def _leader(self, target: str | None) -> int | None:
        if target is not None:
            return self.leader_of.get(_zone(target))
        pop: dict[int, int] = {}
        for r in sorted(self.nodes):
            z = self.sc.layout.owner(self.world.cell_of(r))
            pop[z] = pop.get(z, 0) + 1
        for z, _ in sorted(pop.items(), key=lambda x: (-x[1], x[0])):
            if self.leader_of.get(z, -1) in self.nodes:
                return self.leader_of[z]
        return None

    def _super(self) -> int | None:
        for r in sorted(self.nodes):
            if self.nodes[r].super is not None:
                return r
        return None

    def _group(self, target: str | None) -> set[int]:
        if target is None:
            return set()
        if target.startswith("leader="):
            r = self._leader(target[7:])
            return set() if r is None else {r}
        if target.startswith("zone"):
            z = _zone(target)
            return {r for r in range(self.n) if self.sc.layout.owner(self.world.cell_of(r)) == z}
        return {_robot(x) for x in target.split("+")}


def _robot(target: str | None) -> int:
    return int(str(target).removeprefix("robot"))


def _zone(target: str) -> int:
    return int(target.removeprefix("zone"))
