"""A zone leader's membership: who is in the zone's round (DESIGN §3,
"Membership per round").

Round k+1 expects the members of snapshot k still in the band and any robot
whose state comes before the decision (a join). A robot heard of too late
for a round, or in another term, still stands in the band: it is expected
from then on and its cell blocked while it is silent. A robot back from a
restart asks to join: its cell is blocked until its first state, and it gets
the zone's snapshot to resume from. Mixed into ``ZoneLeader``, whose round
state (phase, tick, expected, states) it reads and updates.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import dirac_msgs as m

from .io import Output, publish
from .snapshot import offered
from .wire import zone_channel

if TYPE_CHECKING:
    from .leader import ZoneLeader

COLLECT, EXECUTE, WAIT, RECOVER = "collect", "execute", "wait", "recover"  # the leader's phases


class Membership:
    """``ZoneLeader``'s handling of members' states and join requests."""

    def _on_state(self: ZoneLeader, s: m.agent_state_t, now: float) -> list[Output]:
        if s.term != self.term:
            self._seat_unknown(s)
            return []
        self.last_heard[s.robot_id] = now
        self.last_cell[s.robot_id] = s.cell
        if s.tick < self.newest.get(s.robot_id, -1):
            return []  # overtaken by a later state of the same robot
        self.newest[s.robot_id] = s.tick
        if not self.layout.in_band(self.zone, s.cell):  # it left the zone: nothing to block
            z = self.state
            for d in (z.cells, self.absent):
                d.pop(s.robot_id, None)
            z.declared.discard(s.robot_id)
            if self.phase == COLLECT and s.robot_id in self.expected:
                self.expected.discard(s.robot_id)
                return self._decide(now) if self._ready(now) else []
            if self.phase == RECOVER and s.robot_id in self.expected:  # not to be waited for
                self.expected.discard(s.robot_id)
                self.left_zone.add(s.robot_id)  # (nor blocked where the snapshot had it)
                self._recovered_early(now)
            return []
        self.state.clear_obstacle(s.cell)  # a robot stands there: whatever blocked it is gone
        if s.robot_id in self.state.declared:  # back from the dead: its report is the truth
            self.state.declared.discard(s.robot_id)
            self.absent.pop(s.robot_id, None)
        if self.phase == RECOVER and s.tick == self.tick:
            self.states[s.robot_id] = s
            self._recovered_early(now)
            return []
        if s.tick == self.tick + 1 and self.phase in (EXECUTE, WAIT):
            self._early[s.robot_id] = s
            return []
        if self.phase != COLLECT or s.tick != self.tick:
            self._seat_unknown(s)
            return []
        if s.robot_id not in self.expected and not self.layout.in_band(self.zone, s.cell):
            return []
        self.states[s.robot_id] = s
        return self._decide(now) if self._ready(now) else []

    def _seat_unknown(self: ZoneLeader, s: m.agent_state_t) -> None:
        """A robot the zone has not heard of, whose state does not fit the
        round (too late, another tick or term): it stands in the band all the
        same, so from now on it is expected, and its cell blocked while silent."""
        z = self.state
        if s.robot_id in z.cells or s.robot_id in self.states or self.phase == RECOVER \
                or not self.layout.in_band(self.zone, s.cell):
            return
        z.cells[s.robot_id] = frozenset((s.cell,))
        if self.phase == COLLECT:
            self.expected.add(s.robot_id)

    def _on_join(self: ZoneLeader, j: m.join_request_t) -> list[Output]:
        """A robot back from a restart: it stands at ``j.cell`` now, so that
        cell is blocked (it counts as a silent member) until its first state
        comes; then it gets the zone's snapshot to resume from."""
        if self.grid.on_map(j.cell) and self.layout.in_band(self.zone, j.cell):
            self.joined[j.robot_id] = j.cell
            self._seat_joiners()
        if self.snapshot is None or self.phase == RECOVER:
            return []
        return [publish(zone_channel(self.zone, "RESYNC"), offered(j.robot_id, self.zone, self.me, self.term, self.snapshot))]

    def _seat_joiners(self: ZoneLeader) -> None:
        if self.phase == RECOVER:
            return  # the recovered state comes first (_end_recovery seats them)
        z = self.state
        for r, cell in sorted(self.joined.items()):
            z.clear_obstacle(cell)  # it was the obstacle
            if r not in self.states:
                z.declared.discard(r)
                self.absent.pop(r, None)
                z.cells[r] = frozenset((cell,))
                if self.phase == COLLECT:
                    self.expected.add(r)
        self.joined = {}
