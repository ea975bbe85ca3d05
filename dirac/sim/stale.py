"""Shortcut: deliveries that cannot change their receiver are not queued.

The super-leader re-announces every zone's leader each fifth heartbeat to
every robot, for those that missed one: Z x N deliveries, nearly all of an
assignment the robot already holds, which ``Node._on_leader`` drops at
once without touching any state. A stale assignment stays stale for the
same node (the terms it compares with only grow), so the simulator decides
at send time and parks the delivery instead of queueing it. A robot
restarted while parked deliveries to it are in flight is a new node that
may need them: they are queued again with their original (time, seq), so
they arrive exactly when they would have.
"""

from __future__ import annotations

from collections import deque

import dirac_msgs as m

from ..protocol.node import Node

Event = tuple  # (time, seq, dst, channel, data, msg), FleetSim's event queue entry


def stale_assignment(node: Node, a: m.leader_assignment_t) -> bool:
    """``Node._on_leader``'s guard: True when handling ``a`` changes nothing."""
    return a.super_term < node.super_term_seen or a.leader_term <= node.terms.get(a.zone, -1)


class Parked:
    """Deliveries held back per send, kept while one may still be due."""

    def __init__(self) -> None:
        self._sends: deque[tuple[float, list[Event]]] = deque()  # (latest arrival, events)
        self.count = 0

    def park(self, events: list[Event], now: float) -> None:
        sends = self._sends
        while sends and sends[0][0] < now:
            sends.popleft()
        if events:
            sends.append((max(e[0] for e in events), events))
            self.count += len(events)

    def take(self, dst: int, after: tuple[float, int]) -> list[Event]:
        """Remove and return ``dst``'s parked events later than ``after`` (time, seq): not yet due."""
        out: list[Event] = []
        for _, evs in self._sends:
            mine = [e for e in evs if e[2] == dst and (e[0], e[1]) > after]
            if mine:
                out += mine
                evs[:] = [e for e in evs if not (e[2] == dst and (e[0], e[1]) > after)]
        return out
