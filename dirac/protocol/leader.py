"""The zone leader: the round of DESIGN §3 on the one logical clock.

tick -> states -> snapshot (with digest) -> tick acks -> round done -> the
next tick, once every neighbour zone has finished the same round (an
alpha-synchronizer: neighbours never differ by more than one tick).

The zone's agreed state — its members' states, the blocked cells of
absent and dead members, the job pool, the assignments and the completed
jobs — lives entirely in the snapshot, so a new leader starts from the
freshest snapshot its members hold (``Recovery``) and nothing is lost.

A leader acts only while its lease from the super-leader runs (``lease``):
a leader cut off from the super-leader's majority stops before the
super-leader names another, so two leaders never act for one zone.
"""

from __future__ import annotations

from typing import AbstractSet, Callable, Mapping

import dirac_msgs as m

from ..world.grid import Cell, Grid
from ..world.zones import ZoneLayout
from . import snapshot as snap_mod
from .config import ProtocolConfig
from .io import Output, Persist, Publish, publish
from .leader_members import COLLECT, EXECUTE, RECOVER, WAIT, Membership
from .leader_recovery import FLOOR_WAIT_BEATS, Recovery, latest_members
from .snapshot import Blocked
from .summary import NO_EPOCH, epoch_counts, zone_summary
from .zone_jobs import ZoneJobs
from .zone_state import ZoneState
from .wire import zone_channel

# round_done_t.resent: why a copy of a round's done was sent
DONE_FIRST, DONE_RESENT, DONE_ANSWER = 0, 1, 2


class ZoneLeader(Recovery, Membership):
    """Leader of one zone for one term."""

    def __init__(
        self, zone: int, me: int, term: int, grid: Grid, layout: ZoneLayout,
        config: ProtocolConfig, leaders: Mapping[int, tuple[int, int]],
        latest: m.zone_snapshot_t | None, committed_tick: int, now: float,
        my_cell: Callable[[], Cell], lease_until: float = 0.0, vacant: AbstractSet[int] = frozenset(),
        previous: int | None = None, floorless: bool = False, floor: int = -1, takeover: bool = False,
        unknown_past: bool = False, fallback: int = -1,
    ) -> None:
        """``previous``: the zone's last leader; recovery waits for its
        hand-over (its last snapshot) as for a member's, up to the timeout.
        ``floor``: the round the super-leader named us to start past, unless
        the previous leader hands over (then its last snapshot says).
        ``takeover``: a renaming's hand-over (handover.py): the previous
        leader is finishing the round before ours, and members may still be
        executing it. ``fallback``: a floorless leader's floor if no
        re-announcement gives one (its bound from before a restart)."""
        self.zone, self.me, self.term = zone, me, term
        self.grid, self.layout, self.cfg = grid, layout, config
        self.leaders = leaders  # zone -> (leader, term), the node's view
        self.vacant = vacant  # zones the super-leader declared vacant, the node's view
        self.previous = previous if previous != me else None
        self.my_cell = my_cell
        self.state = ZoneState()
        self.tick = committed_tick
        self.lease_until = lease_until
        self.nbr_done: dict[int, int] = {}
        self.answered: dict[int, float] = {}  # neighbour -> when we last re-sent it our round done
        self.done_at = -1e18  # when our latest round done first went out
        self.absent: dict[int, int] = {}
        self.last_heard: dict[int, float] = {}  # robot -> when its state or ack last came
        self.last_cell: dict[int, Cell] = {}  # robot -> the cell its latest state gave
        self.newest: dict[int, int] = {}  # robot -> tick of its latest state
        self.jobs = ZoneJobs(zone, me, term, grid, layout, config)
        self.snapshot: m.zone_snapshot_t | None = latest
        self._early: dict[int, m.agent_state_t] = {}  # states for the next round, come early
        self.join_at: dict[int, int] = {}  # a robot admitted -> the round it is listed from (admit)
        self.joined: dict[int, Cell] = {}  # restarted robots that asked to join -> their cell
        self.opened_at = now
        self.stopped = False
        self.unleased = False  # a decision waits for a lease
        self._resend_key, self._resends = (None, -1), 0  # re-sends in a row of one phase (_gap)
        self.next_summary = now
        self.epoch_counts = NO_EPOCH  # the latest epoch's balancing counts (summary.py)
        self.next_roll_call = now  # WAIT: re-send the snapshot, so members answer
        self._snapshot_out: Output | None = None  # the snapshot this leader decided last, encoded
        self.stats = {"rounds": 0, "absent": 0, "declared": 0, "timeouts": 0, "late_joins": 0}
        self.floorless = floorless  # named knowing no round to start past: recovery waits for one
        # the previous leader handed over its last snapshot: the zone's rounds are
        # known exactly, and the round its floor leaves for it need not be skipped
        self.handed = False
        self.takeover = takeover
        # named after a failover with no previous leader known: whoever led the
        # zone last (restarted, or elsewhere now) may still offer its last
        # snapshot, so recovery runs its whole span (sweep seed 8489: round 20
        # of zone 0 run again by a leader that heard only itself)
        self.unknown_past = unknown_past
        self.retire_at: int | None = None  # renamed live: opens no round from this one on (a hand-over)
        self.floor = floor
        self.raised = -1  # the floor of a re-announcement during recovery (raise_floor)
        self.fallback = fallback
        self._begin_recovery(now, latest)

    # ----------------------------------------------------------- channels
    def channels(self) -> list[str]:
        own = [zone_channel(self.zone, t) for t in
               ("DB_UPDATE", "STATE_ACK", "TICK_ACK", "JOIN", "RECOVER_STATE", "HEARTBEAT", "MANDATE", "JOBS", "LEASE")]
        return own + [zone_channel(n, "ROUND_DONE") for n in self.layout.neighbours(self.zone)]

    def _ch(self, topic: str) -> str:
        return zone_channel(self.zone, topic)

    def _leased(self, now: float) -> bool:
        return now < self.lease_until and not self.stopped

    # ----------------------------------------------------------- the round
    def _open(self, now: float) -> list[Output]:
        self.tick += 1
        self.phase = COLLECT
        self.expected = {r for r, cells in self.state.cells.items()
                         if r not in self.state.declared and self.join_at.get(r, -1) <= self.tick
                         and any(self.layout.in_band(self.zone, c) for c in cells)}
        self.join_at = {r: t for r, t in self.join_at.items() if t > self.tick}
        self.states = self.early_states()
        self.jobs.new_round()
        self.acks: dict[int, m.tick_ack_t] = {}
        self.deadline = now + self.cfg.state_timeout_ms
        self.opened_at = now
        self.resend_at = now + self.cfg.retransmit_ms
        return [publish(self._ch("GLOBAL_TICK"), self._tick_msg())]

    def pending_in_core(self) -> list[int]:
        """Robots admitted but not listed yet that stand in the core: only
        after a fault (entering the core needs this zone's grant), and the
        zone must not plan into their cells (sweep seed 9511)."""
        z = self.state
        return [r for r in sorted(self.join_at) if r not in self.states
                and any(self.layout.owner(c) == self.zone for c in z.cells.get(r, ()))]

    def _ready(self, now: float) -> bool:
        """Decide once every expected state is in and joiners had their
        chance (or the collect timeout passed), and only under a lease."""
        if not self._leased(now):
            return False
        return now >= self.deadline or (
            now >= self.opened_at + self.cfg.join_wait_ms and self.expected <= self.states.keys())

    def early_states(self) -> dict[int, m.agent_state_t]:
        early, self._early = self._early, {}
        return {r: s for r, s in early.items() if s.tick == self.tick and r in self.expected}

    def _tick_msg(self, members: set[int] | None = None) -> m.tick_t:
        """The round's tick; a retransmission names only the members still silent."""
        t = m.tick_t()
        t.zone, t.leader_id, t.term, t.tick = self.zone, self.me, self.term, self.tick
        t.members = sorted(self.expected if members is None else members)
        t.n_members = len(t.members)
        return t

    def _round_done(self, tick: int | None = None, resent: int = DONE_FIRST) -> m.round_done_t:
        d = m.round_done_t()
        d.zone, d.leader_id, d.term = self.zone, self.me, self.term
        d.tick = self.tick if tick is None else tick
        d.waiting = self._waiting_for(d.tick)
        d.n_waiting = len(d.waiting)
        d.resent = resent
        return d

    def _done_first(self, now: float) -> list[Output]:
        """Our round is complete (or a new leader took the zone): done, to the neighbours."""
        self.done_at = now
        return [publish(self._ch("ROUND_DONE"), self._round_done())]

    def _waiting_for(self, tick: int) -> list[int]:
        """The neighbours (not declared vacant) not heard done with ``tick``."""
        return [n for n in self.layout.neighbours(self.zone)
                if n not in self.vacant and self.nbr_done.get(n, -1) < tick]

    def _decide(self, now: float) -> list[Output]:
        z, k = self.state, self.tick
        listed = {r: s for r, s in self.states.items() if s.committed_tick < k}
        static = {r: s for r, s in self.states.items() if s.committed_tick >= k}
        blocked = [Blocked(r, s.cell) for r, s in static.items()]
        for r in sorted(self.expected - set(self.states)):
            self.absent[r] = self.absent.get(r, 0) + 1
            self.stats["absent"] += 1
            if self.absent[r] >= self.cfg.dead_after and r not in z.declared:
                z.declared.add(r)
                self.stats["declared"] += 1
        for r in sorted(z.declared | (self.expected - set(self.states)) | set(self.pending_in_core())):
            blocked += [Blocked(r, c) for c in z.cells.get(r, ())]
        for r in listed:
            self.absent.pop(r, None)
        self.jobs.heard(self.states)
        out = self.jobs.step(z, listed, k)
        self.snapshot, data = snap_mod.build_sealed(
            self.zone, self.me, self.term, k, listed.values(), z.pool.values(), z.assigned.values(),
            blocked, z.declared, [(j, r, t) for j, (r, t) in z.done.items() if t >= k - self.cfg.done_keep],
        )
        z.members = set(listed)
        self.phase = EXECUTE
        self.decided_at = now
        self.deadline = now + self.cfg.exec_timeout_ms
        self.resend_at = now + self.cfg.retransmit_ms
        self.stats["rounds"] += 1
        self.state_acks: set[int] = set()
        self._snapshot_out = Publish(self._ch("SNAPSHOT"), data)  # encoded once, with its digest
        out += [Persist(f"zone/{self.zone}", self.snapshot), self._snapshot_out]  # written, then sent
        if not listed:  # nobody to wait for
            out += self._complete(now, False)
        return out

    def _complete(self, now: float, timed_out: bool) -> list[Output]:
        z = self.state
        for r in self.snapshot.states if self.snapshot else ():
            ack = self.acks.get(r.robot_id)
            if ack is not None:
                z.cells[r.robot_id] = frozenset((ack.cell,))
            else:  # it may or may not have moved
                z.cells[r.robot_id] = frozenset((r.cell, *self.grid.neighbors(r.cell)))
        for r, s in self.states.items():
            if s.committed_tick >= self.tick:
                z.cells[r] = frozenset((s.cell,))
        if timed_out:
            self.stats["timeouts"] += 1
        for r in [r for r, cells in z.cells.items()
                  if r not in z.declared and not any(self.layout.in_band(self.zone, c) for c in cells)]:
            del z.cells[r]  # left the zone
        self.phase = WAIT
        # a roll call only once the wait is long (a dead neighbour, no lease):
        # a wait of a round or two is the one clock at work (neighbours a round
        # behind), and a roll call then has every member ack again for nothing
        self.next_roll_call = now + self.cfg.confidence_ms / 4
        out = self._done_first(now) + self.jobs.committed(z)
        if self.tick > 0 and self.tick % self.cfg.balance_ticks == 0:  # an epoch: balanced on
            self.epoch_counts = epoch_counts(self)
            out.append(publish("DIRAC_ZONE_SUMMARY", zone_summary(self, now, False)))
        return out + self._try_open(now)

    def _try_open(self, now: float) -> list[Output]:
        """Opening needs no lease (only deciding does): members keep talking to
        their leader, and its summaries keep vouching for them, while it
        waits for one."""
        if self.phase != WAIT or self.stopped or self.retired:
            return []
        # rounds open round_ms apart (moves take a step anyway): a bound on
        # the rounds a leader cut off can have run (see rounds_seen.py)
        paced = self.opened_at + self.cfg.round_ms
        if now < paced:
            self.resend_at = min(self.resend_at, paced)  # on_timer tries again then
            return []
        # every neighbour not declared vacant must have finished this round: one
        # we know nothing of (a leader newly named, that missed an assignment)
        # may be running, and running ahead of it would break the one clock
        if self._waiting_for(self.tick):
            return []
        return self._open(now)

    def forget(self, zone: int) -> None:
        """A neighbour zone fell vacant: stop waiting for it."""
        self.nbr_done.pop(zone, None)

    def on_job(self, job: m.job_t, now: float) -> list[Output]:
        return self.jobs.on_job(job, self.state, self._leased(now))

    # ----------------------------------------------------------- inputs
    def handle(self, topic: str, msg, now: float) -> list[Output]:
        if topic == "ROUND_DONE":
            if msg.zone == self.zone:
                return []
            self.nbr_done[msg.zone] = max(self.nbr_done.get(msg.zone, -1), msg.tick)
            out = self._try_open(now)
            # (in WAIT our own re-sends answer: answering there too exposed
            # floors too low after failovers, sweep seeds 766 and 3650)
            done = self.tick - 1 if self.phase in (COLLECT, EXECUTE) else -1
            # it waits for a round we finished (it lists us): our done was lost,
            # unless the two crossed: a done sent as its round completed, while
            # ours, sent a moment before, was still in flight
            crossed = msg.resent != DONE_RESENT and now < self.done_at + 2 * self.cfg.retransmit_ms
            if (self.zone in msg.waiting and msg.tick <= done and not crossed
                    and now >= self.answered.get(msg.zone, -1e18) + 4 * self.cfg.retransmit_ms):
                self.answered[msg.zone] = now
                out.append(publish(self._ch("ROUND_DONE"), self._round_done(done, DONE_ANSWER)))
            return out
        if getattr(msg, "zone", self.zone) != self.zone:
            return []
        if topic == "DB_UPDATE":
            return self._on_state(msg, now)
        if topic == "STATE_ACK" and msg.term == self.term and msg.tick == self.tick and self.phase == EXECUTE:
            self.state_acks.add(msg.robot_id)
        elif topic == "TICK_ACK" and msg.term == self.term and self.phase == WAIT:
            self.last_heard[msg.robot_id] = now  # an answer to the snapshot re-sent while waiting
            self.last_cell[msg.robot_id] = msg.cell
        elif topic == "TICK_ACK" and msg.term == self.term and msg.tick == self.tick and self.phase == EXECUTE:
            if self.snapshot is not None and msg.digest == self.snapshot.digest:
                self.acks[msg.robot_id] = msg
                if msg.result == m.tick_ack_t.FAILED and self.grid.on_map(msg.blocked_cell) \
                        and self.layout.in_band(self.zone, msg.blocked_cell):
                    self.state.block_obstacle(msg.blocked_cell)
                self.last_heard[msg.robot_id] = now
                self.last_cell[msg.robot_id] = msg.cell
                if self.acks.keys() >= snap_mod.listed(self.snapshot).keys():  # every listed robot acked
                    return self._complete(now, False)
        elif topic == "RECOVER_STATE" and self.phase == RECOVER and msg.accepted:
            if snap_mod.intact(msg.snapshot) and msg.snapshot.zone == self.zone:
                if snap_mod.newer(msg.snapshot, self.best):
                    self.best = msg.snapshot
                if msg.robot_id == self.previous and msg.handover:
                    self.previous, self.handed = None, True  # handed over (it has stopped)
                    self._recovered_early(now)
        elif topic == "JOIN":
            return self._on_join(msg)
        elif topic == "MANDATE" and msg.from_zone == self.zone:
            return self._on_mandate(msg)
        return []

    def on_lease(self, lease: m.lease_t, now: float) -> list[Output]:
        if lease.zone == self.zone and lease.leader_id == self.me and lease.leader_term == self.term:
            if lease.until_tick > 0:  # renamed: it hands over at that round (even if the renaming was lost)
                self.retire(lease.until_tick)
            self.lease_until = max(self.lease_until, lease.stamp + self.cfg.lease_ms)
            self.unleased = False
            if self.phase == COLLECT and self._ready(now):
                return self._decide(now)
            return self._try_open(now)
        return []

    def stop(self) -> None:
        """Deposed (a newer term for the zone): never act again."""
        self.stopped = True

    # ----------------------------------------------------------- timers
    def next_deadline(self) -> float:
        t = min(self.resend_at, self.next_summary)
        if self.phase in (COLLECT, EXECUTE, RECOVER):
            t = min(t, self.deadline)
        ready_at = self.opened_at + self.cfg.join_wait_ms
        if self.phase == COLLECT and self.expected <= self.states.keys() and not self.unleased:
            t = min(t, ready_at)  # (without a lease, on_lease wakes it)
        return t

    def on_timer(self, now: float) -> list[Output]:
        if self.stopped:
            return []
        out: list[Output] = []
        if now >= self.next_summary:
            out.append(publish("DIRAC_ZONE_SUMMARY", zone_summary(self, now, self.phase in (COLLECT, RECOVER))))
            self.next_summary = now + self.cfg.summary_ms
        if self.phase == RECOVER:
            if now >= self.deadline:
                out += self._end_recovery(now)
                out += self._try_open(now)
            elif now >= self.resend_at:
                out.append(publish(self._ch("GLOBAL_TICK"), self._tick_msg(self._unheard())))
                self.resend_at = now + self._gap(self.cfg.retransmit_ms)
        elif self.phase == COLLECT:
            if self._ready(now):
                out += self._decide(now)
            elif now >= self.deadline:  # no lease: wait for one (on_lease) or the next check
                self.deadline = now + self.cfg.retransmit_ms
            self.unleased = self.phase == COLLECT and not self._leased(now)
            if self.phase == COLLECT and now >= self.resend_at:
                silent = self.expected - set(self.states)
                if silent or not self.unleased:  # to the silent ones only
                    out.append(publish(self._ch("GLOBAL_TICK"), self._tick_msg(silent)))
                    self.resend_at = now + self._gap(self.cfg.retransmit_ms)
                else:  # waiting for a lease: hear every member now and then (summaries vouch for them)
                    out.append(publish(self._ch("GLOBAL_TICK"), self._tick_msg()))
                    self.resend_at = now + self.cfg.confidence_ms / 4
        elif self.phase == EXECUTE:
            if now >= self.deadline:
                out += self._complete(now, True)
            elif now >= self.resend_at:
                out += self._resend_snapshot(now)
        elif self.phase == WAIT:
            out += self._try_open(now)
            if self.phase == WAIT and now >= self.resend_at:  # neighbours may have missed it
                out.append(publish(self._ch("ROUND_DONE"), self._round_done(resent=DONE_RESENT)))
                self.resend_at = now + self._gap(2 * self.cfg.retransmit_ms)
            if self.phase == WAIT and now >= self.next_roll_call:
                # a long wait (a dead neighbour, no lease): members answer the
                # snapshot with their ack, and the summaries keep vouching for them
                self.next_roll_call = now + self.cfg.confidence_ms / 4
                if self._snapshot_out is not None and self.snapshot.states:
                    out.append(self._snapshot_out)
        if self.resend_at <= now:
            self.resend_at = now + self.cfg.retransmit_ms
        return out


    def _resend_snapshot(self, now: float) -> list[Output]:
        """EXECUTE: soon while a member may lack the snapshot (it has not
        acked it); once every member has it, only the tick acks are missing,
        and they come after a move: the snapshot (which a member that moved
        answers with its ack again) goes out two steps after, if they are
        still missing: not while the robots move, nor as their acks come in
        (one step after, it crossed every ack of a fault-free round: a fifth
        of a fleet's deliveries and a quarter of its publications)."""
        lacking = any(r not in self.state_acks and r not in self.acks for r in snap_mod.listed(self.snapshot))
        if lacking:
            self.resend_at = now + self._gap(self.cfg.retransmit_ms)
            return [self._snapshot_out]
        quiet_until = self.decided_at + 2 * self.cfg.round_ms
        if now < quiet_until:
            self.resend_at = quiet_until
            return []
        self.resend_at = now + self._gap(4 * self.cfg.retransmit_ms)
        return [self._snapshot_out]

    def _gap(self, base: float) -> float:
        """The wait before the next re-send of this phase's message: ``base``,
        doubled at each re-send in a row, up to ``resend_backoff`` times (a
        slow fleet must not drown in its own re-sends: each one a leader
        multicasts, every member answers)."""
        key = (self.phase, self.tick)
        if key != self._resend_key:
            self._resend_key, self._resends = key, 0
        gap = base * min(1 << self._resends, self.cfg.resend_backoff)
        self._resends += 1
        return gap


__all__ = ["COLLECT", "EXECUTE", "FLOOR_WAIT_BEATS", "RECOVER", "WAIT", "ZoneLeader", "latest_members"]
