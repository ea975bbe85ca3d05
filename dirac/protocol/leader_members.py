"""A zone leader's membership: who is in the zone's round (DESIGN §3,
"Membership per round").

Round k+1 expects the members of snapshot k still in the band. A robot not
expected (a join, or one heard of in another term) is listed from the round
after the one it can first send a state for (``admit``): its committed tick
+ 2, whenever its word came; from then on it is expected and its cell
blocked while it is silent. A robot back from a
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
        # heard, whatever term it addresses: a renamed leader leading on till
        # its hand-over round vouches for the robots that already address its
        # successor (its summaries are its zone's; left out, the super-leader
        # lacked a majority and the fleet stalled: sweep seed 4239)
        self.last_heard[s.robot_id] = now
        self.last_cell[s.robot_id] = s.cell
        if s.term != self.term:
            self.admit(s)
            return []
        if s.tick < self.newest.get(s.robot_id, -1):
            return []  # overtaken by a later state of the same robot
        self.newest[s.robot_id] = s.tick
        if not self.layout.in_band(self.zone, s.cell):  # it left the zone: nothing to block
            z = self.state
            for d in (z.cells, self.absent, self.join_at):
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
        if s.robot_id not in self.expected:
            return self.admit(s, now)
        if s.tick == self.tick + 1 and self.phase in (EXECUTE, WAIT):
            self._early[s.robot_id] = s
            return []
        if self.phase != COLLECT or s.tick != self.tick:
            return []
        self.states[s.robot_id] = s
        return self._decide(now) if self._ready(now) else []

    def admit(self: ZoneLeader, s: m.agent_state_t, now: float | None = None) -> list[Output]:
        """A robot in the band not expected in this round (a join, or one
        heard of in another term): it stands at ``s.cell`` and is listed from
        round ``committed_tick + 2`` on, the round after the one it can first
        send a state for (its cell blocked meanwhile if it stands in the
        core: ``pending_in_core``). A function of what it says, not of when
        it came: listed in whichever round its state came in time for, the
        members of a round were a matter of timing (bench/timing_bench.py:
        15 of 200 seeds ran differently, and a ``dirac launch`` over DDS 4
        times in 24). Its word on entering the band (``Agent._arrivals``)
        comes a round ahead. ``now``: the state counts for this round if it
        is due and being collected."""
        z, r = self.state, s.robot_id
        if self.phase == RECOVER or not self.layout.in_band(self.zone, s.cell) or (r in z.cells and r not in self.join_at):
            return []  # (a known robot: expected from the next round on)
        at = min(s.committed_tick + 2, self.join_at.get(r, s.committed_tick + 2))
        if r not in z.cells:
            z.cells[r] = frozenset((s.cell,))
        self.join_at[r] = at
        due = at <= self.tick
        if due and (self.phase != COLLECT or at < self.tick) and self.stats["rounds"]:
            self.stats["late_joins"] += 1  # it missed a round it was due in: timing decided
        if not due and now is not None and s.term == self.term and s.tick == at == self.tick + 1 \
                and self.phase in (EXECUTE, WAIT):
            self._early[r] = s  # its state for the round it is due in, come early
        if not due or self.phase != COLLECT:
            return []
        self.expected.add(r)
        if now is None or s.tick != self.tick or s.term != self.term:
            return []
        self.states[r] = s
        return self._decide(now) if self._ready(now) else []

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
