"""A zone leader's recovery and hand-overs (mixed into ``ZoneLeader``).

A new leader asks its members for their state at a recovery tick: any that
holds a fresher snapshot sends it, the previous leader hands its last one
over, and the leader starts from the freshest, past its floor unless the
hand-over says exactly where the zone is; one that nobody can answer
(named from outside a zone never led) starts at once. A renamed leader (``retire``)
leads the rounds before its hand-over round, then lets its successor take
over (node.py, handover.py).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import dirac_msgs as m

from .io import Output, publish
from .leader_members import COLLECT, RECOVER, WAIT
from .zone_state import ZoneState

if TYPE_CHECKING:
    from .leader import ZoneLeader

# a leader named with no floor after a failover waits this many super-leader
# heartbeats for a re-announcement with one (the super-leader re-announces
# every leader each fifth heartbeat, and learns its zones' rounds meanwhile)
FLOOR_WAIT_BEATS = 10


class Recovery:
    """``ZoneLeader``'s recovery, floors and retirement."""

    def _begin_recovery(self: ZoneLeader, now: float, latest: m.zone_snapshot_t | None) -> None:
        """Ask the members for their state: any that holds a fresher
        snapshot sends it, and the leader starts from the freshest."""
        self.phase = RECOVER
        self.best = latest
        base = max(self.tick, latest.tick if latest else -1)
        # a take-over asks at the round being finished: a tick past it would
        # make its members that have not executed it yet skip it
        self.tick = base if self.takeover else base + 1
        self.expected = set(latest_members(latest))
        self.states: dict[int, m.agent_state_t] = {}
        self.left_zone: set[int] = set()  # members of ``latest`` since heard from outside the band
        self.deadline = now + 2 * self.cfg.state_timeout_ms
        if self.floorless:  # until the super-leader's next re-announcement gives a floor (raise_floor)
            self.deadline = now + FLOOR_WAIT_BEATS * self.cfg.heartbeat_ms
        if self.takeover:  # the previous leader finishes its round first (up to its execute timeout)
            self.deadline = now + self.cfg.exec_timeout_ms + 2 * self.cfg.state_timeout_ms
        self.resend_at = now  # the tick goes out at the first on_timer
        if self._nobody_to_hear():
            self.deadline = now

    def _nobody_to_hear(self: ZoneLeader) -> bool:
        """A zone never led (the fleet's first term, no previous leader, no
        snapshot) named to a leader outside it: the super-leader heard of no
        robot in it, no robot can hold a snapshot of it, and the leader does
        not answer its own tick. Its recovery would only wait out its span
        (2 x state_timeout: 2 s in a launch, the fleet held a round behind
        it); a robot that came in since joins in the first round instead."""
        return (self.best is None and self.previous is None and not self.takeover
                and not self.floorless and not self.unknown_past
                and not self.layout.in_band(self.zone, self.my_cell()))

    def _unheard(self: ZoneLeader) -> set[int]:
        """Whom the recovery tick asks (again): the members not heard yet, and
        those whose state says they executed a round past the freshest
        snapshot held, so that they hold a fresher one (its copy lost). A
        member not asked answers only with news (Agent._recovery_answer),
        not with its whole snapshot at each retransmission."""
        best = -1 if self.best is None else self.best.tick
        return (self.expected - self.states.keys()) | {r for r, s in self.states.items() if s.committed_tick > best}

    def _recovered_early(self: ZoneLeader, now: float) -> None:
        """Every member and the previous leader answered: no need to wait
        (for them: a floorless leader still waits for its floor)."""
        if self.floorless or self.unknown_past:
            return
        # the previous leader's hand-over, not its state: only the hand-over
        # lets the next round follow its last one whatever the timing
        if self.expected <= set(self.states) and self.previous is None and self._settled():
            self.deadline = now

    def _settled(self: ZoneLeader) -> bool:
        """Every member of the round handed over has executed it (a take-over)."""
        if not self.takeover or self.best is None:
            return True
        listed = {st.robot_id for st in self.best.states}
        return all(s.committed_tick >= self.best.tick for r, s in self.states.items() if r in listed)

    def _end_recovery(self: ZoneLeader, now: float) -> list[Output]:
        best = self.best
        if best is not None:
            self.state = ZoneState.from_snapshot(best)
        # neighbours run at most one round ahead of this zone: a leader that
        # knows nothing (restarted, alone) still starts on the fleet's clock
        # handed over: the next round is the one after the previous leader's
        # last (same for any timing of the renaming: no round skipped)
        floor = self.raised if self.handed else max(self.floor, self.raised)
        if self.raised < 0 and not self.handed:  # no re-announcement's floor came
            floor = max(floor, self.fallback)
        top = max([best.tick if best else -1, self.tick - 1, floor]
                  + [s.committed_tick for s in self.states.values()]
                  + [t - 1 for t in self.nbr_done.values()])
        joins = [s for r, s in sorted(self.states.items()) if r not in self.expected]  # not asked: admitted
        for r, s in self.states.items():
            if r in self.expected:
                self.state.cells[r] = frozenset((s.cell,))
        for r in self.left_zone - set(self.states):
            self.state.cells.pop(r, None)
            self.state.members.discard(r)
        for r in (self.expected | self.state.members) - set(self.states):  # unknown moves: cell and every neighbour
            cells = self.state.cells.get(r)
            if cells:
                c = min(cells)
                self.state.cells[r] = frozenset((c, *self.grid.neighbors(c)))
        if self.handed:  # the zone's last round: its open jobs need no word from the controller
            self.jobs.verified.update(self.state.pool)
        self.tick = top
        self.phase = WAIT
        for s in joins:
            self.admit(s)
        self._seat_joiners()
        return self._done_first(now)

    def raise_floor(self: ZoneLeader, floor: int, now: float) -> list[Output]:
        """The super-leader named us again, with a later floor (it has heard
        since of rounds this zone ran, e.g. under a leader cut off): before
        our first decision we start past it, or we would run those rounds
        again (sweep seed 2227: round 76 of zone 0 run twice)."""
        if self.stopped or self.stats["rounds"]:
            return []
        if self.phase == RECOVER:  # (its recovery tick stays: members answer it as they are)
            self.raised = max(self.raised, floor)
            if self.floorless and floor >= 0:
                self.floorless = False
                self.deadline = min(self.deadline, now + 2 * self.cfg.state_timeout_ms)
            return []
        if floor < self.tick:
            return []
        self.tick, self.phase = floor, WAIT
        return self._done_first(now) + self._try_open(now)

    def retire(self: ZoneLeader, at: int) -> None:
        """Renamed while alive: lead the rounds before ``at``, then hand over."""
        self.retire_at = at if self.retire_at is None else min(self.retire_at, at)

    @property
    def retired(self: ZoneLeader) -> bool:
        """Done with the rounds before its hand-over (the node then lets it go)."""
        return self.retire_at is not None and (self.stopped or self.phase == WAIT and self.tick + 1 >= self.retire_at)

    def _on_mandate(self: ZoneLeader, md: m.migration_mandate_t) -> list[Output]:
        """Kept and acknowledged (every copy: a lost ack is the next copy's)
        only by a leader that carries it out or has. A renamed one whose last
        round comes before it leaves it unanswered: mandates are not handed
        over, so an ack would make the super-leader drop what its successor
        never gets; its re-sent copies reach the successor instead."""
        if md.mandate_id not in self.jobs.mandates_done:
            if self.stopped or (self.retire_at is not None and self._round_of(md) >= self.retire_at):
                return []
            self.jobs.on_mandate(md)
        return [publish("DIRAC_MANDATE_ACK", self._mandate_ack(md))]

    def _mandate_ack(self: ZoneLeader, md: m.migration_mandate_t) -> m.mandate_ack_t:
        """Signed by this leader: the super-leader counts an ack only from the
        leader that runs the mandate's round (epochs.py)."""
        a = m.mandate_ack_t()
        a.super_term, a.mandate_id, a.zone, a.tick = md.super_term, md.mandate_id, md.from_zone, md.tick
        a.leader_id, a.term = self.me, self.term
        return a

    def _round_of(self: ZoneLeader, md: m.migration_mandate_t) -> int:
        """The round this leader would carry ``md`` out in: its own, or the
        next it decides if that one has passed (late)."""
        return max(md.tick, self.tick if self.phase == COLLECT else self.tick + 1)


def latest_members(s: m.zone_snapshot_t | None) -> list[int]:
    return [] if s is None else [st.robot_id for st in s.states]
