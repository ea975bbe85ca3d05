"""Leader namings as a robot follows them (a mixin of ``Node``).

A naming (``leader_assignment_t`` on the zone's ``LEADER`` channel) comes
from a super-leader term; a robot follows the latest term's leader of each
zone it hears of, ignores what an earlier super-leader said, and when it is
the one named starts leading the zone from a floor: the round past every
round the zone may already have run (``_floor``, ``_known_round``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import dirac_msgs as m

from .io import Output
from .leader import ZoneLeader
from .leader_members import RECOVER, WAIT
from .snapshot import newer
from .superleader import FIRST_TERM, VACANT

if TYPE_CHECKING:
    from .node import Node


class Namings:
    """``Node``'s handling of leader namings."""

    def ignores(self: Node, a: m.leader_assignment_t) -> bool:
        """Would handling ``a`` change nothing? (The simulator parks such
        deliveries: see sim/stale.py. Once true for an assignment, it stays
        true: the super term seen only grows, and so do the zone's terms
        under one super-leader.)"""
        if a.super_term < self.super_term_seen:
            return True
        if a.leader_term == self.terms.get(a.zone, -1):
            mine = self.leading.get(a.zone)
            reannounced = mine is not None and mine.term == a.leader_term and a.super_term > FIRST_TERM
            return a.super_term <= self.named_by.get(a.zone, -1) and not reannounced
        return self._older(a)

    def _older(self: Node, a: m.leader_assignment_t) -> bool:
        """A lower leader term than the one we follow, from no later super-leader.
        A later super-leader overrules an earlier one's naming even with a
        lower term: it re-announces the leader it learnt of, not knowing that
        its predecessor named another whose assignment was lost (sweep seed
        3971: robot 0 followed a term of zone 8 nobody led, for ever)."""
        return a.leader_term < self.terms.get(a.zone, -1) and a.super_term <= self.named_by.get(a.zone, -1)

    def _on_leader(self: Node, a: m.leader_assignment_t, now: float) -> list[Output]:
        if a.super_term < self.super_term_seen or self._older(a):
            return []
        if a.leader_term == self.terms.get(a.zone, -1):  # the leader we follow, (re-)endorsed
            self.super_term_seen = max(self.super_term_seen, a.super_term)
            self.named_by[a.zone] = max(self.named_by.get(a.zone, -1), a.super_term)
            mine = self.leading.get(a.zone)
            if mine is not None and mine.term == a.leader_term and a.super_term > FIRST_TERM:
                return mine.raise_floor(a.tick, now)  # after a failover: rounds it may not know of
            return []
        self.super_term_seen = max(self.super_term_seen, a.super_term)
        self.terms[a.zone], self.named_by[a.zone] = a.leader_term, a.super_term
        self.pending.pop(a.zone, None)
        if self._defer(a):
            return []
        self.outgoing.pop(a.zone, None)
        old = self._let_go(a.zone)
        if old is not None:
            old.stop()
            if old.snapshot is not None and old.snapshot.zone == a.zone:
                self.handover[a.zone] = (old.snapshot, now + self.cfg.handover_ms)
        if a.leader_id == VACANT:
            self.vacant.add(a.zone)
            self.leaders.pop(a.zone, None)
            for ldr in self.leading.values():
                ldr.forget(a.zone)
            return []
        self.vacant.discard(a.zone)
        self.leaders[a.zone] = (a.leader_id, a.leader_term)
        if a.leader_id == self.robot:
            self._lead(a, now)
            if old is not None:
                # renamed itself: the jobs it heard and had yet to decide stay
                # heard (zone-scoped sweep seed 9400: job 0, whose zone state
                # died with its only robot, held by no robot until the
                # controller's next poll, 1.5 s on, when the run ended)
                for j, job in old.jobs.new_jobs.items():
                    self.leading[a.zone].jobs.new_jobs.setdefault(j, job)
        return []

    def _lead(self: Node, a: m.leader_assignment_t, now: float, takeover: bool = False) -> None:
        """Become the zone's leader, as ``a`` names us (``takeover``: at a renaming's round)."""
        start = self.agent.latest.get(a.zone)
        own = self.handover.get(a.zone)  # its own last snapshot, when it led the zone before
        if own is not None and newer(own[0], start):
            start = own[0]
        floor = self._floor(a, now)
        unknown_past = a.super_term > FIRST_TERM and a.previous_leader_id < 0
        floorless = floor < 0 and a.super_term > FIRST_TERM
        # knowing the zone only from before a restart: the bound from then is
        # the floor if no re-announcement brings one (the super-leader may
        # know no more: sweep seed 26314, it named itself); one that does is
        # the fresher (a bound from a long outage would skip hundreds of rounds)
        fallback = self.agent.seen_before.bound(a.zone, now) if floorless else -1
        if unknown_past:
            floor = max(floor, self._known_round(a.zone))
        self.leading[a.zone] = ZoneLeader(
            a.zone, self.robot, a.leader_term, self.grid, self.layout, self.cfg, self.leaders,
            start, self.agent.committed, now, lambda: self.agent.cell,
            vacant=self.vacant, previous=a.previous_leader_id if a.previous_leader_id >= 0 else None,
            floorless=floorless, floor=floor, takeover=takeover, unknown_past=unknown_past, fallback=fallback,
        )
        self.handover.pop(a.zone, None)

    def _floor(self: Node, a: m.leader_assignment_t, now: float) -> int:
        """Where a new leader starts. After a failover, a super-leader that has
        heard nothing of the zone nor of its neighbours names it with no floor
        (-1): its last leader, cut off, may have run rounds nobody else heard
        of, so we start past all it can have run since we last heard of the
        zone (sweep seed 7630: round 47 of zone 2 run twice). Knowing
        nothing of it either (restarted), the leader waits for the floor of
        a re-announcement (``ZoneLeader.floorless``; sweep seed 1458)."""
        if a.tick < 0 and a.super_term > FIRST_TERM:
            return self.agent.seen.bound(a.zone, now)
        return a.tick

    def _known_round(self: Node, zone: int) -> int:
        """The latest round this robot knows ``zone`` may have run: heard of
        (as a member, or its done as a neighbour's leader), or one past the
        last round a neighbour we lead finished (a zone opens a round only
        once its led neighbours finished the one before). A failover's floor
        can be older: the super-leader that knew better died with the zone's
        leader (sweep seed 638: round 66 of zone 5 run twice). Starting past
        it skips round numbers: a tick budget counts them (sweep seed 15:
        done at tick 164 instead of 149, in the same simulated time)."""
        known = [self.agent.seen.latest(zone)]
        for z, ldr in self.leading.items():
            known.append(ldr.nbr_done.get(zone, -1))
            if z in self.layout.neighbours(zone) and ldr.phase != RECOVER:  # (WAIT: tick is done)
                known.append(ldr.tick + 1 if ldr.phase == WAIT else ldr.tick)
        return max(known)
