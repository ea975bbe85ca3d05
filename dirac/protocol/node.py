"""One robot's node: its agent, the zones it leads, its vote and, when
elected, the super-leader — behind one sans-I/O interface.

    node.handle(channel, data, now) -> outputs
    node.on_timer(now) -> outputs        (call at node.next_deadline())
    node.on_move_done(tick, cell, ok, now) -> outputs

Payloads arrive as bytes and are strictly decoded here (a bad one is
dropped and counted in ``node.wire``); ``handle_msg`` takes an already
decoded message (the simulator decodes a payload once for all receivers).
Subscriptions follow the robot: ``Subscribe``/``Unsubscribe`` outputs
whenever its zones or roles change.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Mapping

import dirac_msgs as m

from ..world.grid import Cell, Grid
from ..world.zones import ZoneLayout
from .agent import Agent
from .handover import Handover
from .config import ProtocolConfig
from .io import Output, Persist, Subscribe, Unsubscribe
from .jobs import CostFn
from .namings import Namings
from .leader import ZoneLeader
from .planner import ZonePlanner
from .snapshot import newer
from .superleader import TERM_SHIFT, SuperLeader
from .voter import Voter
from .wire import WireStats, decode_counted, parse_channel, zone_channel

DECODED_KEPT = 32  # payloads remembered for byte-identical re-sends (Node.handle)
TIMING = ("quiet_acts", "skipped_rounds", "absent_states", "exec_timeouts", "late_mandates", "late_jobs", "late_joins",
          "unconfident_epochs", "unacked_mandates")
GLOBAL_SUBS = ("DIRAC_SUPER_HEARTBEAT", "DIRAC_SUPER_VOTE_REQUEST")
SUPER_SUBS = ("DIRAC_ZONE_SUMMARY", "DIRAC_ELECTION", "DIRAC_MANDATE_ACK")  # and the JOBS of every zone without a leader
MEMBER_TOPICS = ("GLOBAL_TICK", "SNAPSHOT", "RESYNC")


class Node(Namings, Handover):
    def __init__(
        self, robot: int, cell: Cell, grid: Grid, layout: ZoneLayout, config: ProtocolConfig,
        planner: ZonePlanner, cost: CostFn, roster: int, *, incarnation: int = 0, now: float = 0.0,
        balance: bool = True, stable: Mapping[str, object] | None = None,
    ) -> None:
        """``stable``: what the robot wrote to stable storage (``Persist``
        outputs, the latest value per key) before a restart; None: a new robot."""
        stable = stable or {}
        self.robot, self.grid, self.layout, self.cfg = robot, grid, layout, config
        self.roster, self.balance = roster, balance
        self.leaders: dict[int, tuple[int, int]] = {}  # zone -> (leader, term), VACANT zones left out
        self.terms: dict[int, int] = {}  # zone -> highest leader term seen
        self.named_by: dict[int, int] = {}  # zone -> the super term that named the leader we follow
        self.vacant: set[int] = set()  # zones declared vacant (by their latest assignment)
        # zone -> (the last snapshot it decided as the zone's leader, until when it offers it
        # to the zone's next leader): an outsider leader's zone state has no other holder
        self.handover: dict[int, tuple[m.zone_snapshot_t, float]] = {}
        self.agent = Agent(robot, cell, grid, layout, config, planner, cost, self.leaders, incarnation, now,
                           stable.get("agent"))
        for key in sorted(k for k in stable if k.startswith("zone/")):  # zones it led: a new leader's base
            snap = stable[key]
            self.handover[snap.zone] = (snap, now + config.handover_ms)
            if newer(snap, self.agent.latest.get(snap.zone)):
                self.agent.latest[snap.zone] = snap
        self.leading: dict[int, ZoneLeader] = {}
        self.outgoing: dict[int, tuple[int, int, int]] = {}  # zone -> (renamed leader, its term, hand-over round)
        self.pending: dict[int, m.leader_assignment_t] = {}  # zone -> our naming, to take over at its round
        self.timed = dict.fromkeys(TIMING, 0)  # the counters of zones it led (timing())
        self.agent.outgoing = self.outgoing  # (the agent follows an outgoing leader for the rounds before it)
        self.voter = Voter(robot, roster, config, now, stable.get("vote"))
        self.stable = self.voter.stable()  # as last written to stable storage
        self.super: SuperLeader | None = None
        self.super_term_seen = self.voter.followed  # older assignments are stale after a restart too
        # the super term we last led in, if we lost it cut off (abdicated or
        # deposed): what we knew of the zones then may have changed unheard
        self.cut_off_term = -1
        self.wire = WireStats()
        self._decoded: OrderedDict[tuple[str, bytes], object] = OrderedDict()  # (channel, payload) -> message
        self.subs: set[str] = set()
        self._key: tuple = ()

    # ----------------------------------------------------------- lifecycle
    def start(self, now: float) -> list[Output]:
        return self._resubscribe() + self.agent.start(now)

    def wanted(self) -> set[str]:
        want = set(GLOBAL_SUBS)
        for z in self.agent.memberships():
            want.update(zone_channel(z, t) for t in MEMBER_TOPICS)
        want.update(zone_channel(z, "GLOBAL_TICK") for z in self.handover)
        for z, ldr in self.leading.items():
            want.update(ldr.channels())
            want.add(zone_channel(z, "GLOBAL_TICK"))  # our own tick, standing outside: Agent._from_elsewhere
        want.update(zone_channel(z, "LEADER") for z in self.neighbourhood())
        if self.voter.candidate_term is not None or self.super is not None:
            want.add("DIRAC_SUPER_VOTE")
        if self.super is not None:
            want.update(SUPER_SUBS)
            want.update(zone_channel(z, "JOBS") for z in self.super.vacant_zones)
        return want

    def neighbourhood(self) -> set[int]:
        """The zones whose leader this robot must know: those it is in, leads
        or hands over, and their neighbours (a robot crosses into a zone only
        from a neighbour's band, so it hears the zone's namings beforehand;
        DESIGN §1, item 8: its work grows with its zones, not with the fleet)."""
        near = set(self.agent.memberships())
        near.update(self.leading)
        near.update(self.handover)
        for z in list(near):
            near.update(self.layout.neighbours(z))
        return near

    def _roles_key(self) -> tuple:
        return (self.agent.memberships(), tuple(self.leading), self.super is not None,
                self.voter.candidate_term is not None, tuple(self.handover),
                self.super.vacant_zones if self.super is not None else ())

    def _resubscribe(self) -> list[Output]:
        self._key = self._roles_key()
        want = self.wanted()
        out: list[Output] = [Unsubscribe(c) for c in sorted(self.subs - want)]
        out += [Subscribe(c) for c in sorted(want - self.subs)]
        self.subs = want
        return out

    # ----------------------------------------------------------- inputs
    def handle(self, channel: str, data: bytes, now: float) -> list[Output]:
        """A payload byte-identical to one lately decoded (a re-send) is not
        decoded again: handlers never change a message (the simulator hands
        one decoded object to every receiver), and a snapshot's digest is
        then checked once (snapshot.intact)."""
        key = (channel, data if type(data) is bytes else bytes(data))  # (a memoryview: hashable bytes)
        msg = self._decoded.get(key)
        if msg is None:
            msg = decode_counted(channel, data, self.wire)
            if msg is None:
                return []
            self._decoded[key] = msg
            if len(self._decoded) > DECODED_KEPT:
                self._decoded.popitem(last=False)
        return self.handle_msg(channel, msg, now)

    def handle_msg(self, channel: str, msg, now: float) -> list[Output]:
        zone, topic = parse_channel(channel)
        if topic == "LEADER":  # its zone's naming, or ours on a zone we lead (superleader._announce)
            mine = msg.zone == zone or msg.leader_id == self.robot
            return self._after(self._on_leader(msg, now) if mine else [], now)
        if zone is None:
            out = self._global(topic, msg, now)
        else:
            out = self._zone(zone, topic, msg, now)
        return self._after(out, now)

    def _zone(self, zone: int, topic: str, msg, now: float) -> list[Output]:
        a = self.agent
        if topic == "GLOBAL_TICK":
            return a.on_tick(msg, now) + self._hand_over(msg, now) if self.handover else a.on_tick(msg, now)
        if topic == "SNAPSHOT":
            return a.on_snapshot(msg, now)
        if topic == "JOBS":
            if self.super is not None:
                self.super.on_job(msg, now)
            ldr = self.leading.get(zone)
            return ldr.on_job(msg, now) if ldr is not None else []
        if topic == "LEASE":
            if msg.super_term < self.super_term_seen or msg.zone != zone:
                return []
            ldr = self.leading.get(zone)
            return ldr.on_lease(msg, now) if ldr is not None else []
        out: list[Output] = []
        if topic == "RESYNC" and msg.robot_id == self.robot and msg.leader_id != self.robot:
            out += a.on_resync(msg, now)
        if topic == "ROUND_DONE":
            if zone not in self.leaders and msg.term <= self.terms.get(zone, -1):
                return out  # from a leader of a zone since fallen vacant
            for ldr in self.leading.values():
                if zone in self.layout.neighbours(ldr.zone):
                    out += ldr.handle(topic, msg, now)
            return out
        ldr = self.leading.get(zone)
        if ldr is not None:
            out += ldr.handle(topic, msg, now)
        return out

    def _global(self, topic: str, msg, now: float) -> list[Output]:
        if topic == "DIRAC_SUPER_HEARTBEAT":
            if msg.term >= self.super_term_seen:
                self.super_term_seen = msg.term
            self.voter.on_heartbeat(msg, now)
            if self.super is not None and self.voter.elected != self.super.term:
                self._drop_super()  # a newer super-leader: step down
            return []
        if topic == "DIRAC_SUPER_VOTE_REQUEST":
            return self.voter.on_request(msg, now)
        if topic == "DIRAC_SUPER_VOTE":
            out = self.voter.on_vote(msg, now)
            self._maybe_become_super(now)
            return out
        if self.super is not None:
            if topic == "DIRAC_ZONE_SUMMARY":
                if msg.term >> TERM_SHIFT > self.super.term:
                    # a leader a later super-leader named: this one was deposed
                    # while cut off, and must not win its majority back on the
                    # heal's summaries (sweep seed 1458: its leases let its own
                    # old zone leader run rounds 23-26 again)
                    self.super_term_seen = max(self.super_term_seen, msg.term >> TERM_SHIFT)
                    self.cut_off_term = self.super.term
                    self._drop_super()
                    return []
                return self.super.on_summary(msg, now)
            if topic == "DIRAC_ELECTION":
                return self.super.on_report(msg, now)
            if topic == "DIRAC_MANDATE_ACK":
                return self.super.on_mandate_ack(msg)
        return []

    def _maybe_become_super(self, now: float) -> None:
        v = self.voter
        if v.elected is not None and (self.super is None or self.super.term != v.elected):
            self._drop_super()
            # the namings of a term we lost cut off, or of one we voted or
            # stood in but never followed, may be unknown to us
            self.super = SuperLeader(self.robot, v.elected, self.roster, self.layout, self.cfg, now, self.balance,
                                     cut_off_term=max(self.cut_off_term, v.unheard))

    def on_move_done(self, tick: int, cell: Cell, ok: bool, now: float) -> list[Output]:
        return self._after(self.agent.on_move_done(tick, cell, ok, now), now)

    # ----------------------------------------------------------- timers
    def next_deadline(self) -> float:
        t = self.agent.next_deadline()  # (comparisons, not min(): called after every input)
        if self.voter.elected is None:
            v = self.voter.deadline()
            if v < t:
                t = v
        for ldr in self.leading.values():
            d = ldr.next_deadline()
            if d < t:
                t = d
        if self.super is not None:
            d = self.super.next_deadline()
            if d < t:
                t = d
        return t

    def on_timer(self, now: float) -> list[Output]:
        out = self.agent.on_timer(now)
        out += self.voter.on_timer(now)
        self._maybe_become_super(now)
        for z in sorted(self.leading):
            out += self.leading[z].on_timer(now)
        if self.super is not None:
            if self.voter.elected != self.super.term:
                self._drop_super()
            else:
                out += self.super.on_timer(now)
                if self.super.abdicated:
                    self.cut_off_term = self.super.term
                    self.voter.abdicate(now)
                    self._drop_super()
        return self._after(out, now)

    def _after(self, out: list[Output], now: float) -> list[Output]:
        """The vote reaches stable storage before any message goes out;
        subscriptions follow memberships and roles."""
        if self.pending or self.outgoing or self.leading and self._renamed():
            out = out + self._handovers(now)
        if not self.voter.stable_is(self.stable):
            self.stable = vote = self.voter.stable()
            out = [Persist("vote", vote), *out]
        if self._roles_changed():
            out = out + self._resubscribe()
        return out

    def _renamed(self) -> bool:
        """A zone we lead renamed to another leader: with none (nor a hand-over
        pending or followed) ``_handovers`` has nothing to do (asked after every input)."""
        for ldr in self.leading.values():
            if ldr.retire_at is not None:
                return True
        return False

    def _roles_changed(self) -> bool:
        """``self._roles_key() != self._key``, without making the key (asked after every input)."""
        k, a = self._key, self.agent  # (a.memberships(): the table lookup, without the call)
        return (a.layout.membership_table[a.cell] != k[0] or (self.super is not None) != k[2]
                or (self.voter.candidate_term is not None) != k[3]
                or len(self.leading) != len(k[1]) or len(self.handover) != len(k[4])
                or bool(self.leading) and tuple(self.leading) != k[1]
                or bool(self.handover) and tuple(self.handover) != k[4]
                or self.super is not None and self.super.vacant_zones != k[5])

    # ----------------------------------------------------------- status
    def timing(self) -> dict[str, int]:
        """What timing decided in this robot's run: timeouts that fired and
        messages that came after their round. All zero: no decision of its
        roles depended on timing (the same run on any clock)."""
        t = dict(self.timed)
        a = self.agent.stats
        t["quiet_acts"] += a["quiet_acts"]
        t["skipped_rounds"] += a["skipped"]
        for ldr in self.leading.values():
            self._add_timing(t, ldr)
        if self.super is not None:
            t["unconfident_epochs"] += self.super.stats["unconfident_epochs"]
            t["unacked_mandates"] += self.super.stats["unacked_mandates"]
        return t

    @staticmethod
    def _add_timing(t: dict[str, int], ldr: ZoneLeader) -> None:
        t["absent_states"] += ldr.stats["absent"]
        t["exec_timeouts"] += ldr.stats["timeouts"]
        t["late_mandates"] += ldr.jobs.late_mandates
        t["late_jobs"] += ldr.jobs.late_jobs
        t["late_joins"] += ldr.stats["late_joins"]

    def _drop_super(self) -> None:
        """No longer the super-leader (its timing counters kept)."""
        if self.super is not None:
            self.timed["unconfident_epochs"] += self.super.stats["unconfident_epochs"]
            self.timed["unacked_mandates"] += self.super.stats["unacked_mandates"]
            self.super = None

    def _let_go(self, zone: int) -> ZoneLeader | None:
        """Stop leading ``zone`` (its counters kept)."""
        ldr = self.leading.pop(zone, None)
        if ldr is not None:
            self._add_timing(self.timed, ldr)
        return ldr

    def status(self) -> dict:
        a = self.agent
        return {
            "robot": self.robot, "cell": a.cell, "tick": a.committed, "status": a.status,
            "job": a.job_id, "leads": sorted(self.leading), "super": self.super is not None,
            "decoded": self.wire.decoded, "dropped": dict(self.wire.dropped),
        }
