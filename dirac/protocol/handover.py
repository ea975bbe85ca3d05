"""Hand-overs between a zone's leaders (a mixin of ``Node``).

A live leader renamed on an epoch (epochs.py) hands over at a set round F:
it leads the rounds before F (``ZoneLeader.retire``), the members follow it
for those rounds and the new leader from F on, and the new leader takes
over once the zone's round F-1 is decided, from the old one's last
snapshot. So a renaming falls on the same round whatever the timing, and
no round is skipped or run twice. A deposed or retired leader offers its
last snapshot to the zone's next leader (``_hand_over``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import dirac_msgs as m

from .io import Output, publish
from .snapshot import offered
from .wire import zone_channel

if TYPE_CHECKING:
    from .node import Node


class Handover:
    """``Node``'s hand-over between leaders."""

    def _defer(self: Node, a: m.leader_assignment_t) -> bool:
        """A renaming at a later round: followed from that round on. The
        leader it renames is followed till then even if this robot never
        heard it named: zone-scoped namings reach a robot only from its
        neighbourhood, and one that came into it during a hand-over would
        otherwise answer the next leader's term alone, and the zone's rounds
        wait for it till they time out (process bench, 30 robots at a 20 ms
        step: rounds 44 and 45 of zone 3 took a second each)."""
        cur = self.leaders.get(a.zone)
        at = a.handover_tick
        if at < 0 or self.agent.k >= at:
            return False
        if a.previous_leader_term > 0:  # (0: not said, as an older sender's)
            cur = (a.previous_leader_id, a.previous_leader_term)
        if cur is None or cur[0] != a.previous_leader_id:
            return False
        self.outgoing[a.zone] = (cur[0], cur[1], at)
        self.leaders[a.zone] = (a.leader_id, a.leader_term)
        old = self.leading.get(a.zone)
        if old is not None:
            old.retire(at)
        if a.leader_id == self.robot:
            self.pending[a.zone] = a
        return True

    def _handovers(self: Node, now: float) -> list[Output]:
        """Retired leaders let go; a pending leader takes over once the zone
        decided the round before its own first; followed renamings forgotten."""
        for z in [z for z, ldr in self.leading.items() if ldr.retired]:
            ldr = self._let_go(z)
            ldr.stop()
            if ldr.snapshot is not None and ldr.snapshot.zone == z:
                self.handover[z] = (ldr.snapshot, now + self.cfg.handover_ms)
        for z in sorted(self.pending):
            a = self.pending[z]
            snap = self.agent.latest.get(z)
            if (snap is not None and snap.tick >= a.handover_tick - 1) or self.agent.k > a.handover_tick:
                del self.pending[z]
                if self.leaders.get(z) == (a.leader_id, a.leader_term):
                    self._lead(a, now, takeover=True)
        for z in [z for z, o in self.outgoing.items() if self.agent.k > o[2]]:
            del self.outgoing[z]
        return []

    def _hand_over(self, t: m.tick_t, now: float) -> list[Output]:
        """Answer a newer leader's recovery tick with the zone's last
        snapshot this robot decided as its leader."""
        entry = self.handover.get(t.zone)
        if entry is None:
            return []
        snap, until = entry
        if now > until:
            del self.handover[t.zone]
            return []
        if t.leader_id == self.robot or t.term <= snap.term:
            return []
        self.handover[t.zone] = (snap, min(until, now + 2 * self.cfg.state_timeout_ms))  # its recovery's span
        return [publish(zone_channel(t.zone, "RECOVER_STATE"), offered(self.robot, t.zone, t.leader_id, t.term, snap, 1))]
