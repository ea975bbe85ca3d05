"""Shortcut: deliveries that cannot change their receiver are not queued.

The super-leader re-announces every zone's leader each fifth heartbeat to
the zone's and its neighbours' robots, for those that missed one: nearly all of an
assignment the robot already holds, which ``Node._on_leader`` drops at
once without touching any state. A stale assignment stays stale for the
same node (the terms it compares with only grow), so the simulator decides
at send time and parks the delivery instead of queueing it. A robot
restarted while parked deliveries to it are in flight is a new node that
may need them: they are queued again with their original (time, seq), so
they arrive exactly when they would have.

For the same reason each node is checked for an assignment (its zone,
leader term and super term: what the check reads) only until it is found
stale, at a send or once it has handled a copy: ``StaleMemo`` remembers it,
so a re-announcement costs numpy work over the fleet and Python work only
for the robots that may still need it (a restarted robot is a new node:
forgotten). The copies' arrival times are drawn for every subscriber all
the same (the network's random stream is unchanged).
"""

from __future__ import annotations

from collections import OrderedDict, deque
from collections.abc import Sequence
from dataclasses import dataclass

import dirac_msgs as m
import numpy as np

from ..protocol.node import Node

Event = tuple  # (time, seq, dst, channel, data, msg, rest), FleetSim's event queue entry


def stale_assignment(node: Node, a: m.leader_assignment_t) -> bool:
    """True when handling ``a`` changes nothing (``Node.ignores``)."""
    return node.ignores(a)


class StaleMemo:
    """Per assignment (zone, leader term, super term): the robots known to
    find it stale (a bool per robot id), the ``cap`` latest assignments."""

    def __init__(self, robots: int, cap: int) -> None:
        self.robots, self.cap = robots, cap
        self._known: OrderedDict[tuple[int, int, int], np.ndarray] = OrderedDict()

    def known(self, a: m.leader_assignment_t) -> np.ndarray:
        key = (a.zone, a.leader_term, a.super_term)
        arr = self._known.get(key)
        if arr is None:
            arr = self._known[key] = np.zeros(self.robots, dtype=bool)
            while len(self._known) > self.cap:
                self._known.popitem(last=False)
        return arr

    def forget(self, robot: int) -> None:
        """``robot`` restarted: a new node, that has heard nothing."""
        for arr in self._known.values():
            arr[robot] = False


@dataclass
class _Send:
    """One send's copies, ``queued`` the positions that went to the event queue."""

    latest: float
    times: np.ndarray
    dsts: np.ndarray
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

    def park(self, now: float, times: Sequence[float] | np.ndarray, dsts: Sequence[int] | np.ndarray, seq0: int,
             queued: set[int], channel: str, data: bytes, msg: object) -> None:
        """Every copy of a send but those at positions ``queued``."""
        sends = self._sends
        while sends and sends[0].latest < now:
            sends.popleft()
        if len(queued) < len(times):
            times, dsts = np.asarray(times, dtype=np.float64), np.asarray(dsts, dtype=np.int64)
            sends.append(_Send(float(times.max()), times, dsts, seq0, queued, channel, data, msg))
            self.count += len(times) - len(queued)

    def take(self, dst: int, after: tuple[float, int]) -> list[Event]:
        """Remove and return ``dst``'s parked events later than ``after`` (time, seq): not yet due."""
        out: list[Event] = []
        for s in self._sends:
            for i in np.flatnonzero(s.dsts == dst).tolist():
                t = float(s.times[i])
                if i not in s.queued and (t, s.seq0 + 1 + i) > after:
                    s.queued.add(i)
                    out.append((t, s.seq0 + 1 + i, dst, s.channel, s.data, s.msg, None))
        return out
