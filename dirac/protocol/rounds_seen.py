"""What a robot knows of a zone's clock: the latest round it heard of, and when.

A leader opens its rounds at least ``round_ms`` apart (``ZoneLeader._try_open``),
so from "zone z was at round r at time t" follows a bound on the rounds anyone
can have opened in z by a later time: that is where a leader named for a zone
nobody else knows must start, or it would run rounds again that a leader cut
off ran unheard (10,000-sweep seed 7630).

The bound holds only if round r was the zone's latest at time t. A round
decided (its snapshot) was: a leader decides only under its lease, and one
zone has one lease at a time. A round only opened (its tick) may be a cut-off
leader's, opened without a lease while another led the zone on: it would
bring the bound down (zone-scoped sweep seed 5151: a leader's own tick for
round 84, opened 5 s after round 83, gave 87 where another had run 91). So
the bound is the larger of the two, from the latest round decided and the
latest opened.
"""

from __future__ import annotations

import math

Seen = tuple[int, float]  # (round, when it was first heard of)
NONE: Seen = (-1, 0.0)
Kept = tuple[tuple[int, int, float, int, float], ...]  # (zone, round, when, round decided, when), by zone


class RoundsSeen:
    """zone -> (latest round heard of, when), and the same for rounds decided."""

    def __init__(self, round_ms: float) -> None:
        self.round_ms = round_ms
        self.seen: dict[int, Seen] = {}
        self.decided: dict[int, Seen] = {}

    def saw(self, zone: int, tick: int, now: float, decided: bool = False) -> None:
        """Round ``tick`` of ``zone`` heard of: opened (its tick) or ``decided`` (its snapshot)."""
        if tick > self.seen.get(zone, NONE)[0]:
            self.seen[zone] = (tick, now)
        if decided and tick > self.decided.get(zone, NONE)[0]:
            self.decided[zone] = (tick, now)

    def kept(self) -> Kept:
        """What a robot writes to disk (Agent.disk): a restarted robot still
        knows where each zone's clock was, and when, so the bound covers every
        round run while it was down (10,000-sweep seed 26314: a robot restarted
        and named leader of a zone whose only other member had run rounds 51
        and 52 and died; knowing nothing, it ran round 51 again)."""
        return tuple((z, *self.seen[z], *self.decided.get(z, NONE)) for z in sorted(self.seen))

    def restore(self, kept: Kept) -> None:
        for z, tick, at, done, done_at in kept:
            self.saw(z, tick, at)
            if done >= 0:
                self.saw(z, done, done_at, decided=True)

    def latest(self, zone: int) -> int:
        """The latest round heard of in ``zone`` (-1: none)."""
        return self.seen.get(zone, NONE)[0]

    def bound(self, zone: int, now: float) -> int:
        """The latest round ``zone`` can have opened by ``now`` (-1: never heard
        of it). Round r was open by the time it was heard, each later one opened
        round_ms after the one before; one more for a change of leader."""
        if zone not in self.seen:
            return -1
        return max(self._bound(self.seen[zone], now), self._bound(self.decided.get(zone, NONE), now))

    def _bound(self, seen: Seen, now: float) -> int:
        tick, at = seen
        return -1 if tick < 0 else tick + math.ceil(max(0.0, now - at) / self.round_ms) + 1
