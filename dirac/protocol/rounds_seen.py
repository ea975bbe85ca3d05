"""What a robot knows of a zone's clock: the latest round it heard of, and when.

A leader opens its rounds at least ``round_ms`` apart (``ZoneLeader._try_open``),
so from "zone z was at round r at time t" follows a bound on the rounds anyone
can have opened in z by a later time: that is where a leader named for a zone
nobody else knows must start, or it would run rounds again that a leader cut
off ran unheard (10,000-sweep seed 7630).
"""

from __future__ import annotations

import math


class RoundsSeen:
    """zone -> (latest round heard of, when it was heard)."""

    def __init__(self, round_ms: float) -> None:
        self.round_ms = round_ms
        self.seen: dict[int, tuple[int, float]] = {}

    def saw(self, zone: int, tick: int, now: float) -> None:
        if tick > self.seen.get(zone, (-1, 0.0))[0]:
            self.seen[zone] = (tick, now)

    def latest(self, zone: int) -> int:
        """The latest round heard of in ``zone`` (-1: none)."""
        return self.seen.get(zone, (-1, 0.0))[0]

    def bound(self, zone: int, now: float) -> int:
        """The latest round ``zone`` can have opened by ``now`` (-1: never heard
        of it). Round r was open by the time it was heard, each later one opened
        round_ms after the one before; one more for a change of leader."""
        if zone not in self.seen:
            return -1
        tick, at = self.seen[zone]
        return tick + math.ceil(max(0.0, now - at) / self.round_ms) + 1
