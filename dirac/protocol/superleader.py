"""The super-leader: its majority, zone-leader elections and load balancing
(its own election: ``voter.py``).

Majority while acting: a super-leader heartbeats and renews zone-leader
leases only while it hears from more than half of the roster (the home
populations of the fresh zone summaries, plus leaderless robots' reports),
so a super-leader cut off in a minority stops, and so do its zone leaders
(``lease_ms`` later); without a majority for ``election_ms / 2`` it
abdicates for good (the others may be electing its successor). A new
super-leader waits ``lease_ms`` +
``confidence_ms`` before acting, by which time every lease it did not
grant has run out.

Zone leaders: the live member closest to the centroid (ties: lower id),
re-elected when the leader goes silent, or when another member has been
closer for ``hysteresis`` summaries in a row (no flapping). A zone's new
leader is named only once its old leader's lease has run out. Leader terms
are ``super_term << 24 | n``: strictly increasing per zone across
super-leaders. After a failover, a leader an earlier super-leader named is
named afresh (a new term, past the rounds its zone may have run), not
leased: the earlier one may have named another since, unheard of here.

Balancing: a daisy chain. For each zone with more open jobs than idle
robots, the nearest zone (zone hops) with idle robots to spare is told to
send them one zone on toward it; the next zone passes them on.
"""

from __future__ import annotations

import math
from collections import deque
import dirac_msgs as m

from ..world.zones import ZoneLayout
from .config import ProtocolConfig
from .epochs import TERM_SHIFT, Epochs
from .heard import Heard
from .io import Output, publish
from .wire import zone_channel

VACANT = -1
FIRST_TERM = 1  # the fleet's first super-leader: no zone was led before it
STARTUP_WAIT_MS = 3000.0  # ... but no longer than this past its grace (a robot may be down)
STALE_TICKS = 3  # a zone this far behind a neighbour (neighbours differ by one) ran on without its leader


class SuperLeader(Epochs):
    """The super-leader's decisions for one term."""

    def __init__(self, me: int, term: int, roster: int, layout: ZoneLayout, config: ProtocolConfig,
                 now: float, balance: bool = True, cut_off_term: int = -1) -> None:
        """``cut_off_term``: the latest super term whose namings this one may
        not know (-1: none): one this robot led and lost cut off from the
        fleet, or the last it voted or stood in having followed an
        earlier one (``Voter.unheard``)."""
        self.me, self.term, self.roster = me, term, roster
        self.cut_off_term = cut_off_term
        self.layout, self.cfg, self.balance = layout, config, balance
        self.elected_at = now
        self.grace_until = now + config.lease_ms + config.confidence_ms
        self.summaries: dict[int, tuple[m.zone_summary_t, float]] = {}
        self.reports: dict[int, dict[int, tuple[int, float]]] = {}
        self.reporters: dict[int, float] = {}
        self.heard = Heard()  # the robots heard lately, for confident()
        self.leaders: dict[int, tuple[int, int]] = {}  # zone -> (leader, leader term)
        # the zones without a leader (on_job hears their jobs: node.py subscribes to them)
        self.vacant_zones: tuple[int, ...] = tuple(range(len(layout)))
        self.leased: dict[int, float] = {}  # zone -> last lease sent to its leader
        self.better: dict[int, int] = {}  # zone -> summaries in a row a candidate led
        self.wanted: dict[int, float] = {}  # leaderless zone -> last time a job for it came
        self.named: dict[int, float] = {}  # zone -> when its leader was named
        self.previous: dict[int, int] = {}  # zone -> the leader before the current one
        self.last_tick: dict[int, int] = {}  # zone -> latest round it heard of (a new leader starts past it)
        self.tick_from: dict[int, int] = {}  # zone -> the leader term whose summary gave last_tick
        self.past: dict[int, int] = {}  # zone -> rounds its old leader may have run unheard of
        self.floors: dict[int, int] = {}  # zone -> the round its leader was named to start past
        self.seq = 0
        self.unconfident_since: float | None = None
        self.abdicated = False  # cut off long enough for an election elsewhere: never act again
        self.next_beat = now
        self.epochs: dict[int, dict[int, m.zone_summary_t]] = {}  # epoch -> zone -> its epoch summary
        self.balanced = -1  # the latest epoch balanced on
        self.zone_epoch: dict[int, int] = {}  # zone -> the latest epoch its leader summarised
        # zone -> (renamed live leader, its term, the round it hands over at)
        self.outgoing: dict[int, tuple[int, int, int]] = {}
        self.outgoing_heard: dict[int, tuple[m.zone_summary_t, float]] = {}  # zone -> its outgoing leader's last summary
        self.handed: dict[int, tuple[int, int, int]] = {}  # zone -> its latest hand-over done, as in outgoing
        self.beats = 0
        self.unacked: dict[int, tuple[m.migration_mandate_t, float]] = {}  # mandate id -> (it, last sent)
        self.stats = {"leader_changes": 0, "mandates": 0, "unconfident_epochs": 0, "unacked_mandates": 0}

    def _next_id(self) -> int:
        self.seq += 1
        return (self.term << TERM_SHIFT) | self.seq

    def confident(self, now: float) -> bool:
        """Has it heard, within ``confidence_ms``, from more than half of the
        roster — distinct robots, through their leaders' summaries or their
        own election reports?"""
        w = self.cfg.confidence_ms
        if now < self.elected_at + w:
            return True
        live = {z: s for z, (s, t) in self.summaries.items()
                if now - t <= w and self.leaders.get(s.zone) == (s.leader_id, s.term)}
        for z, (s, t) in self.outgoing_heard.items():  # a renamed leader vouches for its zone till its hand-over
            o = self.outgoing.get(z)
            if z not in live and o is not None and o[:2] == (s.leader_id, s.term) and now - t <= w:
                live[z] = s
        return 2 * self.heard.size(now, w, live) > self.roster  # (reporters: kept in self.heard too)

    # ----------------------------------------------------------- inputs
    def on_summary(self, s: m.zone_summary_t, now: float) -> list[Output]:
        o = self.outgoing.get(s.zone)
        if o is not None and (s.leader_id, s.term) == o[:2]:
            return self._outgoing_summary(s, o[2], now)
        cur = self.leaders.get(s.zone)
        if cur is None or s.term > cur[1]:  # learnt after a failover
            self.leaders[s.zone] = cur = (s.leader_id, s.term)
            self._vacancies()
        if cur != (s.leader_id, s.term):
            return []
        self.summaries[s.zone] = (s, now)
        if o is not None and s.tick >= o[2]:
            self.handed[s.zone] = self.outgoing.pop(s.zone)  # handed over
        return self._epoch(s, now) + self._renew(s, now)

    def runs(self, zone: int, tick: int) -> tuple[int, int] | None:
        """(leader, leader term) that runs ``zone``'s round ``tick``, as far as
        this super-leader knows: one renamed live the rounds before its
        hand-over, its successor those from it on."""
        for o in (self.handed.get(zone), self.outgoing.get(zone)):
            if o is not None and tick < o[2]:
                return o[0], o[1]
        return self.leaders.get(zone)

    def _outgoing_summary(self, s: m.zone_summary_t, until: int, now: float) -> list[Output]:
        """A renamed leader runs its zone up to the hand-over: its lease goes
        on (until that round) and its summaries count as the zone's."""
        self.outgoing_heard[s.zone] = (s, now)
        out = self._epoch(s, now)
        if s.tick < until and now >= self.grace_until and self.confident(now):
            out.append(self._lease(s, until))
        return out

    def _renew(self, s: m.zone_summary_t, now: float) -> list[Output]:
        """A summary from the zone's leader: its lease renewed, or it renamed."""
        if s.tick >= max(0, self.last_tick.get(s.zone, -1)):  # (-1: recovering with no floor, knows no round)
            self.last_tick[s.zone], self.tick_from[s.zone] = s.tick, s.term
        if now < self.grace_until or not self.confident(now):
            return []
        if s.tick < 0:
            self.leased[s.zone] = now
            return [self._lease(s, -1)]
        if s.term >> TERM_SHIFT < self.term:
            # learnt after a failover: named by an earlier super-leader, which
            # may have named another since, unheard of (cut off, this one
            # went on leading): both would run the same rounds (sweep seed
            # 7320: round 34 of zone 4). No lease: named afresh in our term,
            # past the rounds its zone and neighbours were heard at
            self.past[s.zone] = 1
            # named in a term we led and lost cut off (or no later than one we
            # voted or stood in but never followed): a super-leader elected
            # meanwhile may have named another, at a floor neither we nor the
            # zone's neighbours know (zone-scoped sweep seed 5151: round 91 of
            # zone 0 run again). No floor: the leader starts past all the zone
            # can have run since it last heard of a round decided there
            stale = s.term >> TERM_SHIFT <= self.cut_off_term
            # the same with no neighbour led and heard of: nothing bounds the
            # rounds another leader named meanwhile can have run (sweep seed
            # 7235: zone 8's leader cut off at round 20, another named at 43
            # ran round 44 and died; the first, renamed at 21, ran 44 again)
            unbounded = not any(n in self.last_tick for n in self.layout.neighbours(s.zone))
            return self._name(s.zone, s.leader_id, now, floorless=stale or unbounded)
        # a neighbour no further than the round after its floor is ahead by
        # its naming, not by rounds this zone ran (it waits for this zone)
        ahead = [t for n in self.layout.neighbours(s.zone)
                 if (t := self.last_tick.get(n, -1)) > self.floors.get(n, -1) + 1]
        if ahead and s.tick < max(ahead) - STALE_TICKS:
            # a leader cut off while its zone went on under another (since
            # lost, with the old super-leader): it would run those rounds
            # again. No lease: it is named afresh, a new term on the clock
            # (it knows its own rounds: one more for the other leader's)
            self.past[s.zone] = 1
            return self._name(s.zone, s.leader_id, now)
        self.leased[s.zone] = now
        return [self._lease(s, -1)]

    def _lease(self, s: m.zone_summary_t, until: int) -> Output:
        lease = m.lease_t()
        lease.super_term, lease.super_leader_id, lease.zone = self.term, self.me, s.zone
        lease.leader_id, lease.leader_term, lease.stamp, lease.until_tick = s.leader_id, s.term, s.stamp, until
        return publish(zone_channel(s.zone, "LEASE"), lease)

    def _vacancies(self) -> None:
        leaders = self.leaders
        self.vacant_zones = tuple(z for z in range(len(self.layout)) if leaders.get(z, (VACANT, 0))[0] == VACANT)

    def on_job(self, job: m.job_t, now: float) -> None:
        """A job for a zone with no leader: that zone needs one (an
        outsider if nobody is there), so the job is held and robots are
        sent toward it."""
        if 0 <= job.cell < self.layout.height * self.layout.width:
            z = self.layout.owner(job.cell)
            if self.leaders.get(z, (VACANT, 0))[0] == VACANT:
                self.wanted[z] = now

    def on_report(self, r: m.election_report_t, now: float) -> list[Output]:
        self.reports.setdefault(r.zone, {})[r.robot_id] = (r.centroid_dist4, now)
        self.reporters[r.robot_id] = now
        self.heard.report(r.robot_id, now)
        return []

    # ----------------------------------------------------------- timers
    def next_deadline(self) -> float:
        return self.next_beat

    def on_timer(self, now: float) -> list[Output]:
        if now < self.next_beat:
            return []
        self.next_beat = now + self.cfg.heartbeat_ms
        if not self.confident(now):
            # without a majority it sends no heartbeat: after election_ms the
            # others stand. Before that it abdicates for good, so that the
            # heal's first words cannot win it its majority back and its
            # leases overlap a new super-leader's (sweep seed 1458)
            if self.unconfident_since is None:
                self.unconfident_since = now
            elif now - self.unconfident_since >= self.cfg.election_ms / 2:
                self.abdicated = True
            return []
        self.unconfident_since = None
        h = m.heartbeat_t()
        h.robot_id, h.role, h.zone, h.term, h.waiting_on_zone = self.me, m.heartbeat_t.SUPER_LEADER, -1, self.term, -1
        out: list[Output] = [publish("DIRAC_SUPER_HEARTBEAT", h)]
        self.beats += 1
        if self.beats % 5 == 0:  # assignments again, for those that missed them
            led = self._led_by()
            for z, (leader, term) in sorted(self.leaders.items()):
                out += self._announce(self._assignment(z, leader, term), led)
        if now >= self.grace_until:
            out += self._elect(now)
        return out + self._resend_mandates(now)

    def _assignment(self, zone: int, leader: int, term: int) -> m.leader_assignment_t:
        a = m.leader_assignment_t()
        a.super_term, a.super_leader_id, a.zone, a.leader_id, a.leader_term = self.term, self.me, zone, leader, term
        a.previous_leader_id = self.previous.get(zone, VACANT)
        # past its old leader's last round (it may have finished one more),
        # and on its neighbours' clock. After a failover, a zone this
        # super-leader never heard of (cut off with a leader it does not
        # know) may have run a lease's rounds past what its neighbours were
        # last heard at: it starts past that (sweep seeds 6686, 4729, 9016:
        # rounds run twice). Not otherwise: a zone ahead of its neighbours
        # stays so, and robots in both are out of step.
        nbrs = [self.last_tick[n] for n in self.layout.neighbours(zone) if n in self.last_tick]
        own = self.last_tick.get(zone)
        if own is None and self.term > FIRST_TERM:
            nbrs = [t + self._lease_rounds() for t in nbrs]
        if own is not None and self.tick_from.get(zone) != term:
            own += self.past.get(zone, 1)  # its old leader's: it may have run more (the leader itself knows)
        # never below an earlier naming's floor: one that made the zone vacant
        # started it past the rounds its silent leader could run under its
        # lease; the leader named after the vacancy must too (sweep seed 766:
        # a vacancy at floor 70, then a leader at 64, and round 65 run twice)
        a.tick = max([-1 if own is None else own, *nbrs, self.floors.get(zone, -1)])
        o = self.outgoing.get(zone)
        a.handover_tick, a.previous_leader_term = -1, 0
        if o is not None and (leader, term) != o[:2]:  # a renaming: at its round, past the old leader's
            a.handover_tick, a.tick = o[2], o[2] - 1
            if o[0] == a.previous_leader_id:
                a.previous_leader_term = o[1]
        return a

    def _elect(self, now: float) -> list[Output]:
        out: list[Output] = []
        if self.term == FIRST_TERM and not self.named and len(self.reporters) < self.roster \
                and now < self.grace_until + STARTUP_WAIT_MS:
            return out  # the fleet's first naming waits for every robot's report: the same whatever the timing
        fresh = 2 * self.cfg.report_ms
        for z in range(len(self.layout)):
            cur = self.leaders.get(z)
            summary = self.summaries.get(z)
            last = max(summary[1] if summary else -1e18, self.named.get(z, -1e18),
                       self.outgoing_heard[z][1] if z in self.outgoing and z in self.outgoing_heard else -1e18)
            silent = cur is None or cur[0] == VACANT or now - last > self.cfg.leader_timeout_ms
            if not silent:
                continue  # a live leader is renamed on its epochs only (epochs.py)
            if cur is not None and cur[0] != VACANT and now < self.leased.get(z, -1e18) + self.cfg.lease_ms:
                continue  # the old leader may still act
            cands = [(d, r) for r, (d, t) in self.reports.get(z, {}).items() if now - t <= fresh]
            if summary is not None and not silent and summary[0].candidate_id >= 0:
                cands.append((summary[0].candidate_dist4, summary[0].candidate_id))
            if silent and cur is not None:
                cands = [c for c in cands if c[1] != cur[0]]
            if not cands and z in self.wanted and now - self.wanted[z] <= 4 * self.cfg.report_ms:
                outsider = self._nearest_leader(z, now)
                if outsider is not None:
                    cands = [(1 << 62, outsider)]
            if not cands:
                # nobody there: neighbours stop waiting on it (also on a zone this
                # super-leader never heard of: its leader may have died before)
                if cur is None or (silent and cur[0] != VACANT and now >= self.grace_until + self.cfg.leader_timeout_ms):
                    out += self._name(z, VACANT, now)
                continue
            # a silent leader may have run rounds we did not hear of while its
            # lease ran (summaries get lost): as many as fit in a lease (sweep
            # seed 7422: its successor ran round 46 of zone 8 again)
            self.past[z] = self._lease_rounds() if silent and cur is not None and cur[0] != VACANT else 1
            out += self._name(z, min(cands)[1], now)
        return out

    def _lease_rounds(self) -> int:
        """Rounds a leader can run under one lease: rounds open at least
        round_ms apart when nobody moves, and a move takes a robot's step."""
        return math.ceil(self.cfg.lease_ms / self.cfg.round_ms) + 1

    def _nearest_leader(self, zone: int, now: float) -> int | None:
        """The live leader of the zone nearest to ``zone`` (zone hops, then id)."""
        seen, q = {zone}, deque([zone])
        while q:
            ring = sorted(q)
            q.clear()
            for z in ring:
                s = self.summaries.get(z)
                if z != zone and s is not None and now - s[1] <= self.cfg.leader_timeout_ms:
                    return s[0].leader_id
            for z in ring:
                for n in self.layout.neighbours(z):
                    if n not in seen and self._adjacent(z, n):
                        seen.add(n)
                        q.append(n)
        return None

    def _name(self, zone: int, leader: int, now: float, handover: int = -1,
              floorless: bool = False) -> list[Output]:
        """``handover``: a live leader renamed, at that round (epochs.py).
        ``floorless``: named with no floor (tick -1, ``Node._floor``)."""
        term = self._next_id()
        self.outgoing.pop(zone, None)
        if handover >= 0:
            cur = self.leaders[zone]
            self.outgoing[zone] = (cur[0], cur[1], handover)
        cur = self.leaders.get(zone, (VACANT, 0))[0]
        if cur not in (VACANT, leader):
            self.previous[zone] = cur
        self.leaders[zone] = (leader, term)
        self._vacancies()
        self.named[zone] = now
        self.summaries.pop(zone, None)
        self.reports.pop(zone, None)
        self.wanted.pop(zone, None)
        self.better[zone] = 0
        self.stats["leader_changes"] += 1
        a = self._assignment(zone, leader, term)
        if floorless:
            a.tick = -1
        self.floors[zone] = a.tick
        return self._announce(a, self._led_by())

    def _led_by(self) -> dict[int, list[int]]:
        """Robot -> the zones it leads, ascending (as far as this super-leader knows)."""
        led: dict[int, list[int]] = {}
        for z, (leader, _) in sorted(self.leaders.items()):
            led.setdefault(leader, []).append(z)
        return led

    def _announce(self, a: m.leader_assignment_t, led: dict[int, list[int]]) -> list[Output]:
        """An assignment on its zone's channel, which the zone's robots and its
        neighbours' hear (Node.neighbourhood), and on the channels of the
        other zones its leader leads: an outsider (``_nearest_leader``) hears
        none of the zone it is named to until it leads it (sweep seed 7799
        stalled). Not to every robot: its work would grow with the zones."""
        zones = [a.zone] + [z for z in led.get(a.leader_id, ()) if z != a.zone and a.leader_id != VACANT]
        return [publish(zone_channel(z, "LEADER"), a) for z in zones]

    def _adjacent(self, a: int, b: int) -> bool:
        """Zones that share a side (a daisy chain steps side to side)."""
        ra, ca = divmod(a, self.layout.cols)
        rb, cb = divmod(b, self.layout.cols)
        return abs(ra - rb) + abs(ca - cb) == 1
