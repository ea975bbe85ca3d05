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
from collections.abc import Sequence
from dataclasses import dataclass

import dirac_msgs as m

from ..protocol.node import Node

Event = tuple  # (time, seq, dst, channel, data, msg), FleetSim's event queue entry


def stale_assignment(node: Node, a: m.leader_assignment_t) -> bool:
    """True when handling ``a`` changes nothing (``Node.ignores``)."""
    return node.ignores(a)


@dataclass
class _Send:
    """One send's copies, ``queued`` the positions that went to the event queue."""

    latest: float
    times: list[float]
    dsts: Sequence[int]
    seq0: int  # copy i has seq seq0 + 1 + i
    queued: set[int]
    channel: str
    data: bytes
    msg: object


class Parked:
    """Deliveries held back, per send, kept while one may still be due."""

    def __init__(self) -> None:
        self._sends: deque[_Send] = deque()
        self.count = 0  # copies parked in all

    def park(self, now: float, times: list[float], dsts: Sequence[int], seq0: int, queued: set[int],
             channel: str, data: bytes, msg: object) -> None:
        """Every copy of a send but those at positions ``queued``."""
        sends = self._sends
        while sends and sends[0].latest < now:
            sends.popleft()
        if len(queued) < len(times):
            sends.append(_Send(max(times), times, dsts, seq0, queued, channel, data, msg))
            self.count += len(times) - len(queued)

    def take(self, dst: int, after: tuple[float, int]) -> list[Event]:
        """Remove and return ``dst``'s parked events later than ``after`` (time, seq): not yet due."""
        out: list[Event] = []
        for s in self._sends:
            for i, d in enumerate(s.dsts):
                if d == dst and i not in s.queued and (s.times[i], s.seq0 + 1 + i) > after:
                    s.queued.add(i)
                    out.append((s.times[i], s.seq0 + 1 + i, d, s.channel, s.data, s.msg))
        return out
