"""The agent: what every robot runs for its own body, round after round.

For tick k it sends its state to each zone it belongs to as soon as that
zone's tick arrives, acks each snapshot, and — once it holds the snapshot
of every zone it sent to (and every zone's tick came, or ``tick_wait_ms``
passed) — runs the resolver on those snapshots and executes the one move
that ``choose_move`` picks (the home zone's grant first). When the HAL
reports the move done it acks the tick to every zone that listed it.

Jobs and migrations come as assignments in a snapshot; a job is reported
done to its zone with each state until the zone's snapshot confirms it.
A restarted robot asks each zone for a resync and rejoins at the current
tick. It never executes two moves for one tick.
"""

from __future__ import annotations

from typing import Mapping, NamedTuple

import dirac_msgs as m

from ..planning.decision import choose_move, merge_evictions
from ..planning.state import NO_GOAL, Eviction, RobotState
from ..world.grid import Cell, Grid
from ..world.zones import ZoneLayout
from .agent_state import to_message
from .agent_work import Work
from .config import ProtocolConfig
from .io import Move, Output, Persist, publish
from .jobs import CostFn, choose_bids
from .planner import ZonePlanner
from .rounds_seen import Kept, RoundsSeen
from .snapshot import intact, listed, newer, offered
from .wire import zone_channel

S = m.agent_state_t
FAREWELLS = 10  # rounds running a robot tells a zone it left that it is gone (loss-proof)
FAREWELL_LAST = 128  # ... and then at rounds 16, 32, 64, 128 (a partition may have eaten them all)


class AgentDisk(NamedTuple):
    """What an agent writes after each move (``io.Persist`` key ``agent``):
    a restarted robot never acks a tick twice, and the snapshots it
    executed (its zones' agreed state: jobs, assignments) outlive it."""

    committed: int
    latest: tuple[m.zone_snapshot_t, ...]
    finished: tuple[int, ...]  # migrations carried out
    seen: Kept = ()  # where its zones' clocks were, and when (RoundsSeen.kept)


class Agent(Work):
    def __init__(
        self, robot: int, cell: Cell, grid: Grid, layout: ZoneLayout, config: ProtocolConfig,
        planner: ZonePlanner, cost: CostFn, leaders: Mapping[int, tuple[int, int]],
        incarnation: int = 0, now: float = 0.0, disk: AgentDisk | None = None,
    ) -> None:
        self.robot, self.cell = robot, cell
        self.grid, self.layout, self.cfg = grid, layout, config
        self.planner, self.cost, self.leaders = planner, cost, leaders
        self.outgoing: Mapping[int, tuple[int, int, int]] = {}  # zone -> renamed leader, term, hand-over round
        self.incarnation = incarnation
        self.goal, self.job_id, self.job_priority, self.status = NO_GOAL, -1, 0, S.IDLE
        self.waiting = self.stuck = 0
        self.best = 1 << 30
        self.evict: Eviction | None = None
        self.route: tuple[Cell, ...] = ()
        self.reporting: int | None = None  # job reached, awaiting its zone's confirmation
        self.finished: set[int] = set()  # migrations carried out (their assignment may linger a round)
        self.completed: dict[int, int] = {}  # jobs it completed, confirmed -> zone (the latest COMPLETED_KEPT)
        self.rereport: dict[int, int] = {}  # zone -> a job it completed that the zone holds for nobody
        self.leaving: dict[int, int] = {}  # zone left -> its rounds since
        self.committed = -1  # last tick executed
        self.moving: Move | None = None
        self.latest: dict[int, m.zone_snapshot_t] = {}
        self.last_acks: dict[int, m.tick_ack_t] = {}
        # zone -> the last recovery answer: (leader, term, tick, state bytes, snapshot digest)
        self.answered: dict[int, tuple] = {}
        self.heard: dict[int, float] = {}
        self.seen = RoundsSeen(config.round_ms)  # zone -> latest round heard of, and when
        self.seen_before = RoundsSeen(config.round_ms)  # the same, as on disk before a restart
        self.next_report = now + config.leader_timeout_ms
        self.restarted = incarnation > 0
        self.joining: set[int] = set()  # zones not yet answering our join
        self.last_sent: dict[int, float] = {}  # zone -> when we last sent it our state
        self.next_join = float("inf")
        self.stats = {"moves": 0, "waits": 0, "failed": 0, "stale": 0, "skipped": 0, "jobs": 0, "quiet_acts": 0}
        self._reset_round()
        if disk is not None:
            self.committed, self.finished = disk.committed, set(disk.finished)
            self.latest = {s.zone: s for s in disk.latest}
            self.seen_before.restore(disk.seen)
            self._take_assignments([self.latest[z] for z in sorted(self.latest)])

    def disk(self) -> Persist:
        return Persist("agent", AgentDisk(self.committed, tuple(self.latest[z] for z in sorted(self.latest)),
                                          tuple(sorted(self.finished)), self._kept()))

    def _kept(self) -> Kept:
        """What it knows of its zones' clocks, heard since it started or before."""
        if not self.seen_before.seen:
            return self.seen.kept()
        both = RoundsSeen(self.cfg.round_ms)
        both.restore(self.seen_before.kept())
        both.restore(self.seen.kept())
        return both.kept()

    def _reset_round(self) -> None:
        self.ticks: dict[int, m.tick_t] = {}
        self.snaps: dict[int, m.zone_snapshot_t] = {}
        self.sent: set[int] = set()
        self.first_tick_at: float | None = None

    @property
    def k(self) -> int:
        return self.committed + 1

    def memberships(self) -> tuple[int, ...]:
        return self.layout.membership_table[self.cell]  # (the table lookup, without a call: hot)

    def planning_state(self) -> RobotState:
        return RobotState(self.robot, self.cell, self.goal, self.job_priority, self.waiting, self.stuck,
                          self.evict, self.route, 0)

    # ----------------------------------------------------------- start
    def start(self, now: float) -> list[Output]:
        """A restarted robot asks every zone it is in for a resync (again
        every ``report_ms`` until the zone answers or ticks to it: a join
        also tells the leader which cell it stands in)."""
        if not self.restarted:
            return []
        self.joining = set(self.memberships())
        self.next_join = now + self.cfg.report_ms
        return self._joins()

    def _joins(self) -> list[Output]:
        out: list[Output] = []
        for z in sorted(self.joining):
            j = m.join_request_t()
            j.robot_id, j.zone, j.cell, j.committed_tick, j.incarnation = \
                self.robot, z, self.cell, self.committed, self.incarnation
            out.append(publish(zone_channel(z, "JOIN"), j))
        return out

    # ----------------------------------------------------------- inputs
    def _from_leader(self, zone: int, leader: int, term: int, tick: int | None = None) -> bool:
        """From the zone's leader; or, for a round before its hand-over, from
        the renamed one that leads it (node.outgoing, handover.py)."""
        if self.leaders.get(zone) == (leader, term):
            return True
        o = self.outgoing.get(zone)
        if o is not None and (leader, term) == o[:2] and tick is not None and tick < o[2]:
            return True
        self.stats["stale"] += 1
        return False

    def on_tick(self, t: m.tick_t, now: float) -> list[Output]:
        if t.zone not in self.memberships():
            return self._from_elsewhere(t)
        if not self._from_leader(t.zone, t.leader_id, t.term, t.tick):
            return []
        self.heard[t.zone] = now
        self.seen.saw(t.zone, t.tick, now)
        self.joining.discard(t.zone)
        if self.moving is not None:
            return []  # answered after the move, from the next tick's retransmission
        if t.tick < self.k:  # a new leader recovering, or late: tell it where we are
            return self._recovery_answer(t)
        if t.tick > self.k:  # rounds we were not part of: we waited through them
            if self._listed_now():  # (a zone waits for us: timing decided; else we had nothing to decide)
                self.stats["skipped"] += t.tick - self.k
            self.committed = t.tick - 1
            self._reset_round()
        if t.zone in self.snaps or (t.zone in self.sent and self.robot not in t.members):
            return []  # answered already (a retransmission for others)
        self.ticks[t.zone] = t
        self.sent.add(t.zone)
        out: list[Output] = []
        if self.first_tick_at is None:
            self.first_tick_at = now
            out = self._farewells()
        self.last_sent[t.zone] = now
        return out + self._submit(t) + self._maybe_act(now)

    def _listed_now(self) -> bool:
        """Some zone listed us in the round we are in (its tick or snapshot)."""
        return any(self.robot in t.members for t in self.ticks.values()) or \
            any(self.robot in listed(s) for s in self.snaps.values())

    def _recovery_answer(self, t: m.tick_t) -> list[Output]:
        """Our state (and what we finished: a zone always a tick behind our
        other zone would otherwise never hear of the job done on its cell),
        and the freshest snapshot we hold if it is of the round asked or
        later, to the leader alone. A re-sent tick that does not list us is
        answered only with news: the leader asks again whom it lacks
        (leader_recovery._unheard), and a snapshot is large."""
        out = [publish(zone_channel(t.zone, "DB_UPDATE"), self._reported(self._state(t.zone, t.tick, t.term), t))]
        mine = self.latest.get(t.zone)
        offer = mine if mine is not None and mine.tick >= t.tick else None
        said = (t.leader_id, t.term, t.tick, out[0].data, None if offer is None else offer.digest)
        if self.robot not in t.members and self.answered.get(t.zone) == said:
            return []
        self.answered[t.zone] = said
        if offer is not None:
            out.append(publish(zone_channel(t.zone, "RECOVER_STATE"), offered(self.robot, t.zone, t.leader_id, t.term, offer)))
        return out

    def _from_elsewhere(self, t: m.tick_t) -> list[Output]:
        """The tick of a zone we are not in that still lists us (its leader
        recovers from a snapshot we were in, or expects us back; we hear it as
        that zone's leader, standing outside it): where we are, so that it
        stops waiting for us (10 robots, seed 0: a leader named for the zone
        it had just left recovered for 1.8 s, waiting for itself)."""
        if self.robot not in t.members or not self._from_leader(t.zone, t.leader_id, t.term, t.tick):
            return []
        return [publish(zone_channel(t.zone, "DB_UPDATE"), self._state(t.zone, t.tick, t.term))]

    def _farewells(self) -> list[Output]:
        """Tell the zones it left where it is now, a few rounds running and
        then more and more rarely, so a leader that lost its last ack (and
        every farewell, cut off) does not keep its old cells blocked for ever
        (sweep seed 331)."""
        out: list[Output] = []
        for z in sorted(self.leaving):
            n = self.leaving[z] = self.leaving[z] + 1
            if z in self.leaders and (n <= FAREWELLS or n & (n - 1) == 0):
                out.append(self._word(z, self.k))
            if n >= FAREWELL_LAST:
                del self.leaving[z]
        return out

    def _word(self, z: int, tick: int) -> Output:
        """Our state to zone ``z``'s leader, for no round of its (a farewell,
        an arrival, a keep-alive): where we are, at ``tick``."""
        return publish(zone_channel(z, "DB_UPDATE"), self._state(z, tick, self.leaders[z][1]))

    def _submit(self, t: m.tick_t) -> list[Output]:
        """The state for the round, with this member's bids and the job it
        reached: one datagram, so the leader decides on all of it or none."""
        z = t.zone
        s = self._reported(self._state(z, t.tick, t.term), t)
        snap = self.latest.get(z)
        if self.status == S.IDLE and self.reporting is None and snap is not None:
            taken = {a.job_id for a in snap.assignments}
            open_jobs = [j for j in snap.jobs if j.job_id not in taken]
            bids = choose_bids(self.cell, open_jobs, self.cost, self.cfg.bids_per_zone)
            s.n_bids, s.bid_jobs, s.bid_costs = len(bids), [j for j, _ in bids], [c for _, c in bids]
        return [publish(zone_channel(z, "DB_UPDATE"), s)]

    def _reported(self, s: m.agent_state_t, t: m.tick_t) -> m.agent_state_t:
        """The job reached, to its zone, until the zone's snapshot confirms it."""
        if self.reporting is not None and self.layout.owner(self.goal) == t.zone:
            s.reached_job = self.reporting
        elif t.zone in self.rereport:  # done and confirmed under a zone state since lost
            s.reached_job = self.rereport[t.zone]
        return s

    def _state(self, zone: int, tick: int, term: int) -> m.agent_state_t:
        s = self.planning_state()
        intent = self.route[0] if self.route else self.cell
        return to_message(s, zone, tick, term, intent, self.memberships(), self.job_id,
                          self.committed, self.status, self.incarnation)

    def on_snapshot(self, snap: m.zone_snapshot_t, now: float) -> list[Output]:
        z = snap.zone
        if not self._from_leader(z, snap.leader_id, snap.term, snap.tick) or not intact(snap):
            return []
        self.heard[z] = now
        self.seen.saw(z, snap.tick, now, decided=True)
        if newer(snap, self.latest.get(z)):
            self.latest[z] = snap
        if snap.tick < self.k:  # a retransmission: our ack may have been lost
            ack = self.last_acks.get(z)
            return [publish(zone_channel(z, "TICK_ACK"), ack)] if ack is not None and ack.tick == snap.tick else []
        if snap.tick != self.k or z not in self.sent or z in self.snaps or self.moving is not None:
            return []
        self.snaps[z] = snap
        a = m.state_ack_t()
        a.robot_id, a.zone, a.term, a.tick, a.digest = self.robot, z, snap.term, snap.tick, snap.digest
        return [publish(zone_channel(z, "STATE_ACK"), a)] + self._maybe_act(now)

    def on_resync(self, r: m.resync_response_t, now: float) -> list[Output]:
        if r.robot_id != self.robot or not r.accepted or not intact(r.snapshot):
            return []
        if not self._from_leader(r.zone, r.leader_id, r.term, r.tick):
            return []
        self.joining.discard(r.zone)
        snap = r.snapshot
        if newer(snap, self.latest.get(r.zone)):
            self.latest[r.zone] = snap
        if snap.tick > self.committed and self.moving is None:
            self.committed = snap.tick  # decided without us: we waited through it
            self._reset_round()
        self._take_assignments([snap])
        return []

    # ----------------------------------------------------------- acting
    def _maybe_act(self, now: float) -> list[Output]:
        if self.moving is not None or not self.sent or not self.sent <= self.snaps.keys():
            return []
        missing = not self.sent.issuperset(self.memberships())
        if missing and not (self.first_tick_at is not None and now >= self._act_at()):
            return []
        if missing:  # without a quiet zone's tick: timing decided it
            self.stats["quiet_acts"] += 1
        return self._act()

    def _act(self) -> list[Output]:
        grants = {z: self.planner.grants(s) for z, s in self.snaps.items()}
        me = self.planning_state()
        for s in self.snaps.values():  # the state the zones planned with
            st = listed(s).get(self.robot)
            if st is not None:
                me = me._replace(route=tuple(st.route))
        target = choose_move(me, self.memberships(), self.layout.owner(self.cell), grants)
        decided = [grants[z] for z in sorted(grants)]
        ev = merge_evictions(decided).get(self.robot)
        route = next((d.routes[self.robot] for d in decided if self.robot in d.routes), self.route)
        self._pending = (ev, route)
        self.moving = Move(self.robot, self.k, target)
        return [self.moving]

    def on_move_done(self, tick: int, cell: Cell, ok: bool, now: float) -> list[Output]:
        mv = self.moving
        if mv is None or tick != mv.tick:
            return []
        self.moving = None
        moved = cell != self.cell
        self.stats["moves" if moved else ("waits" if ok else "failed")] += 1
        ev, route = self._pending
        before = set(self.memberships())
        self.cell, self.committed = cell, tick
        for z in before - set(self.memberships()):
            self.leaving[z] = 0
        arrived = []
        for z in self.memberships():
            self.leaving.pop(z, None)
            if z not in before and z in self.leaders:  # a zone entered: its leader is alive till it goes quiet
                self.heard[z] = max(self.heard.get(z, -1e18), now)
                arrived.append(z)
        self._bookkeep(moved, ev, route)
        snaps = self.snaps
        self._take_assignments(list(snaps.values()))
        out: list[Output] = [self.disk()]  # on disk before any zone hears the move is done
        for z, s in sorted(snaps.items()):
            if self.robot in listed(s):
                a = m.tick_ack_t()
                a.robot_id, a.zone, a.term, a.tick, a.digest, a.cell = self.robot, z, s.term, tick, s.digest, cell
                a.result = m.tick_ack_t.MOVED if moved else (m.tick_ack_t.WAITED if ok else m.tick_ack_t.FAILED)
                a.blocked_cell = mv.cell if not ok and mv.cell != cell else -1
                self.last_acks[z] = a
                out.append(publish(zone_channel(z, "TICK_ACK"), a))
        self._reset_round()
        return out + self._arrivals(arrived, now)

    def _arrivals(self, zones: list[int], now: float) -> list[Output]:
        """Our word to each zone whose band we just entered: its leader lists
        us from the round after next (ZoneLeader.admit), told a round ahead,
        whichever of its rounds we hear first."""
        out: list[Output] = []
        for z in zones:
            self.last_sent[z] = now
            out.append(self._word(z, self.committed))
        return out

    # ----------------------------------------------------------- timers
    def next_deadline(self) -> float:
        t = self._keepalive_due()  # (comparisons, not min() of a tuple: called after every input)
        if self.next_report < t:
            t = self.next_report
        if self.joining and self.next_join < t:
            t = self.next_join
        if self.first_tick_at is not None and self.moving is None and self.sent <= self.snaps.keys():
            t = min(t, self._act_at())
        return t

    def _act_at(self) -> float:
        """When the round stops waiting for the ticks of its other zones. A
        zone heard lately has a live leader whose tick will come: it is
        waited for (up to tick_wait_ms), so how late it comes changes no
        decision; one gone quiet (its leader dead or cut off) only
        tick_wait_quiet_ms, so a robot does not stall with its zone."""
        t0, quiet = self.first_tick_at, self.cfg.leader_timeout_ms / 2
        wait = self.cfg.tick_wait_quiet_ms
        for z in self.memberships():
            if z not in self.sent:
                wait = max(wait, min(self.cfg.tick_wait_ms, self.heard.get(z, -1e18) + quiet - t0))
        return t0 + wait

    def on_timer(self, now: float) -> list[Output]:
        out = self._maybe_act(now)
        if now >= self._keepalive_due():
            out += self._keepalives(now)
        if self.joining and now >= self.next_join:
            self.joining &= set(self.memberships())
            self.next_join = now + self.cfg.report_ms
            out += self._joins()
        if now >= self.next_report:
            self.next_report = now + self.cfg.report_ms
            out += self._election_reports(now)
        return out

    def _keepalive_due(self) -> float:
        leaders, last = self.leaders, self.last_sent
        due = None
        for z in self.layout.membership_table[self.cell]:
            if z in leaders:
                t = last.get(z, -1e18)
                if due is None or t < due:
                    due = t
        return float("inf") if due is None else due + self.cfg.confidence_ms / 2

    def _keepalives(self, now: float) -> list[Output]:
        """While rounds stall (a dead neighbour, no lease) tell our zones we
        are alive: their summaries vouch for us, so the super-leader keeps
        its majority. An old tick number: a leader takes it for no round."""
        out: list[Output] = []
        for z in self.memberships():
            if z in self.leaders and now >= self.last_sent.get(z, -1e18) + self.cfg.confidence_ms / 2:
                self.last_sent[z] = now
                out.append(self._word(z, self.committed))
        return out

    def _election_reports(self, now: float) -> list[Output]:
        """Candidacy for every zone of ours that seems leaderless."""
        out: list[Output] = []
        row, col = self.grid.coord(self.cell)
        for z in self.memberships():
            if z in self.leaders and now - self.heard.get(z, -1e18) < self.cfg.leader_timeout_ms:
                continue
            if z in self.leaders and z not in self.heard:
                self.heard[z] = now  # give a newly named leader its time
                continue
            r = m.election_report_t()
            r.robot_id, r.zone, r.cell = self.robot, z, self.cell
            r.centroid_dist4 = self.layout.zones[z].centroid_dist4(row, col)
            r.tick, r.incarnation = self.committed, self.incarnation
            out.append(publish("DIRAC_ELECTION", r))
        return out
