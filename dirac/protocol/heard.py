"""The robots a super-leader heard lately, kept incrementally.

``SuperLeader.confident`` asks, for every summary, whether more than half
of the roster was heard within ``confidence_ms``: through the home robots
of its zones' fresh summaries, or their own election reports. Rebuilding
that set costs the whole fleet per summary (zones x robots per round);
``Heard`` keeps a count per robot of the sources naming it instead, and
moves only what changed: a zone whose live summary changed, reports
that came or aged out. The answer is exactly the rebuilt set's size,
given that ``now`` never decreases from one call to the next.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Mapping
from typing import Any


class Heard:
    def __init__(self) -> None:
        self._count: dict[int, int] = {}  # robot -> live sources naming it
        self._zones: dict[int, tuple[Any, tuple[int, ...]]] = {}  # zone -> (its live summary, its home robots)
        self._reports: deque[tuple[float, int]] = deque()  # (time, robot), in arrival order
        self._reported: dict[int, float] = {}  # robot -> its latest report's time, while live

    def report(self, robot: int, now: float) -> None:
        """An election report from ``robot`` (live until ``window`` old)."""
        self._reports.append((now, robot))
        if robot not in self._reported:
            self._add((robot,))
        self._reported[robot] = now

    def size(self, now: float, window: float, live: Mapping[int, Any]) -> int:
        """Distinct robots in the reports at most ``window`` old at ``now``
        and in the ``home_robots`` of the ``live`` summaries (zone -> summary)."""
        q, reported = self._reports, self._reported
        while q and now - q[0][0] > window:
            t, r = q.popleft()
            if reported.get(r) == t:
                del reported[r]
                self._remove((r,))
        zones = self._zones
        for z in [z for z, (s, _) in zones.items() if live.get(z) is not s]:
            self._remove(zones.pop(z)[1])
        for z, s in live.items():
            if z not in zones:
                robots = tuple(s.home_robots)
                zones[z] = (s, robots)
                self._add(robots)
        return len(self._count)

    def _add(self, robots: Iterable[int]) -> None:
        count = self._count
        for r in robots:
            count[r] = count.get(r, 0) + 1

    def _remove(self, robots: Iterable[int]) -> None:
        count = self._count
        for r in robots:
            c = count[r] - 1
            if c:
                count[r] = c
            else:
                del count[r]
