"""The super-leader's decisions on epochs: every ``balance_ticks``-th round,
each zone leader summarises the round it just committed (its balancing
counts ride in every later summary too, so one lost does not lose the
epoch). Decided on those alone, load balancing and the renaming of live
leaders are functions of the rounds, not of when the summaries came: the
same on a simulated clock and across real processes (DESIGN §2).

* Balancing: once every led zone's summary of an epoch is in, a daisy chain
  of mandates, each carried out by its zone at round epoch + mandate_lead.
  A mandate goes again every beat until a leader of its zone acknowledges it
  (``DIRAC_MANDATE_ACK``), and is given up, counted, once its zone is heard
  past its round (sent once, a lost mandate silently changed the balancing).
  Only a leader that runs its round acknowledges it (leader_recovery.py):
  one renamed live, whose hand-over round comes first, leaves it to its
  successor, which answers a later copy (mandates are not handed over);
  and the super-leader counts an ack (signed: ``mandate_ack_t``) only
  from the leader it knows runs that round (``SuperLeader.runs``), which
  covers a renamed leader that never heard of its renaming.
* Renaming: a member closer to the centroid than the leader for
  ``hysteresis`` epochs in a row (a leader that left its zone is far from
  it) takes over at round epoch + handover_lead: the old leader runs the
  rounds before it under leases that end there, members follow it for
  them, and it hands its last snapshot over (node.py, leader.py).
"""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING

import dirac_msgs as m

from .io import Output, publish
from .wire import zone_channel

if TYPE_CHECKING:
    from .superleader import SuperLeader

MANDATES_PER_EPOCH = 1 << 10  # mandate ids: epoch x this + n
TERM_SHIFT = 24  # a zone leader's term is super_term << TERM_SHIFT | n (superleader.py re-exports it)


class Epochs:
    """``SuperLeader``'s epoch decisions (a mixin)."""

    def _epoch(self: SuperLeader, s: m.zone_summary_t, now: float) -> list[Output]:
        out: list[Output] = []
        if s.epoch > self.zone_epoch.get(s.zone, -1):
            self.zone_epoch[s.zone] = s.epoch
            out += self._reelect(s, now)
        if s.epoch <= self.balanced or not self.balance:
            return out
        got = self.epochs.setdefault(s.epoch, {})
        got[s.zone] = s
        led = [z for z, (ldr, _) in self.leaders.items() if ldr >= 0]
        if any(z not in got for z in led) or now < self.grace_until or not self.confident(now):
            return out
        self.balanced = s.epoch
        for e in [e for e in self.epochs if e <= s.epoch]:
            del self.epochs[e]
        return out + self._balance([got[z] for z in sorted(led)], s.epoch, now)

    def _reelect(self: SuperLeader, s: m.zone_summary_t, now: float) -> list[Output]:
        """A better candidate for ``hysteresis`` epochs in a row: renamed at
        round epoch + handover_lead (later if the epoch came late)."""
        z = s.zone
        if z in self.outgoing or self.leaders.get(z) != (s.leader_id, s.term) or s.term >> TERM_SHIFT < self.term:
            return []
        better = 0 <= s.candidate_id != s.leader_id and s.candidate_dist4 < s.leader_dist4
        self.better[z] = self.better.get(z, 0) + 1 if better else 0
        if self.better[z] < self.cfg.hysteresis or now < self.grace_until:
            return []
        if not self.confident(now):  # a renaming put off: when it comes depends on timing
            self.stats["unconfident_epochs"] += 1
            return []
        at = max(s.epoch, s.tick) + self.cfg.handover_lead  # (s.tick > s.epoch: it came late)
        return self._name(z, s.candidate_id, now, handover=at)

    def _balance(self: SuperLeader, summaries: list[m.zone_summary_t], epoch: int, now: float) -> list[Output]:
        spare = {s.zone: s.idle - s.open_jobs for s in summaries if s.idle > s.open_jobs}
        need = sorted(((s.open_jobs - s.idle - s.migrating, s.zone) for s in summaries), reverse=True)
        out: list[Output] = []
        for gap, z in need:
            if gap <= 0:
                break
            path = self._nearest_spare(z, spare)
            if path is None:
                continue
            src, nxt = path
            count = min(gap, spare[src])
            spare[src] -= count
            mm = m.migration_mandate_t()
            # the id too is the epoch's: a super-leader elected since gives the same
            mm.super_term, mm.super_leader_id, mm.mandate_id = self.term, self.me, epoch * MANDATES_PER_EPOCH + len(out)
            mm.from_zone, mm.to_zone, mm.count, mm.tick = src, nxt, count, epoch + self.cfg.mandate_lead
            self.stats["mandates"] += 1
            self.unacked[mm.mandate_id] = (mm, now)
            out.append(publish(zone_channel(src, "MANDATE"), mm))
        return out

    def on_mandate_ack(self: SuperLeader, ack: m.mandate_ack_t) -> list[Output]:
        """Counted only from the leader that runs the mandate's round: a leader
        renamed live that has not heard of it (every renaming copy and lease
        lost) would otherwise take a mandate of a round after its hand-over,
        and its successor would never get one."""
        held = self.unacked.get(ack.mandate_id)
        if held is not None and self.runs(held[0].from_zone, held[0].tick) == (ack.leader_id, ack.term):
            del self.unacked[ack.mandate_id]
        return []

    def _resend_mandates(self: SuperLeader, now: float) -> list[Output]:
        """Every mandate not acknowledged a beat after it went, again; given
        up once its zone is heard past its round (carried out late or never,
        by which copies came: counted)."""
        out: list[Output] = []
        for mid in sorted(self.unacked):
            mm, sent = self.unacked[mid]
            if self.last_tick.get(mm.from_zone, -1) >= mm.tick:
                del self.unacked[mid]
                self.stats["unacked_mandates"] += 1
            elif now - sent >= self.cfg.heartbeat_ms:
                self.unacked[mid] = (mm, now)
                out.append(publish(zone_channel(mm.from_zone, "MANDATE"), mm))
        return out

    def _nearest_spare(self: SuperLeader, target: int, spare: dict[int, int]) -> tuple[int, int] | None:
        """(zone with idle robots to spare nearest to ``target``, its next zone toward it)."""
        prev = {target: target}
        q = deque([target])
        while q:
            z = q.popleft()
            if spare.get(z, 0) > 0 and z != target:
                return z, prev[z]
            for n in self.layout.neighbours(z):
                if n not in prev and self._adjacent(z, n):
                    prev[n] = z
                    q.append(n)
        return None
