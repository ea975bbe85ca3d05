"""The zone round's messages alone, through the fleet simulator: the scale bench's floor.

A ``NullNode`` is a robot reduced to the round of DESIGN §3 and nothing else:
each zone's leader (the lowest robot id among those whose cell the zone's
core owns) publishes the tick, every member answers with its agent_state,
the leader publishes the sealed snapshot of the states, every member acks
it (state_ack), waits in place once it has the snapshot of every zone it
belongs to (a world command), and acks the tick when the world reports the
wait done; the leader opens the next round when every member acked, paced
to the step time as the real leaders are. Robot 0 sends the super-leader's
heartbeat every ``heartbeat_ms``. No election, no jobs, no planner, no
faults: the same ``FleetSim`` (network, event loop, decode once per
publication, the world), the same LCM types, encoded and decoded, in about
the same number per robot and tick as the real protocol (the scale bench
prints both).

So its time per robot-tick is what the simulator and the wire cost for the
protocol's message pattern with the roles' own work taken out: a floor under
the real protocol's time on this simulator. If the floor alone is near the
target's 100 us, no work on the roles reaches the target; the simulator's
cost per message must come down first.

``floor(scenario)`` runs one (bench/scale_bench.py prints it beside each row).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import dirac_msgs as m

from ..protocol import snapshot
from ..protocol.io import Move, Output, Publish, Subscribe, publish
from ..protocol.wire import parse_channel, zone_channel
from ..world.grid import Cell
from ..world.zones import ZoneLayout
from .fleet import FleetSim, Scenario

HEARTBEAT = "DIRAC_SUPER_HEARTBEAT"
MEMBER_TOPICS = ("GLOBAL_TICK", "SNAPSHOT")
LEADER_TOPICS = ("DB_UPDATE", "STATE_ACK", "TICK_ACK")
INF = float("inf")


@dataclass
class Lead:
    """One zone's round, at its leader."""

    zone: int
    members: tuple[int, ...]
    k: int = 0
    open_at: float = 0.0  # when the next tick goes out (INF: a round is running)
    opened_at: float = 0.0
    states: dict[int, m.agent_state_t] = field(default_factory=dict)
    state_acks: set[int] = field(default_factory=set)  # (kept, not read: a real leader's re-sends read them)
    tick_acks: set[int] = field(default_factory=set)
    digest: bytes = b""


class NullNode:
    """A robot's node with only the round's messages (the interface ``FleetSim`` drives)."""

    def __init__(self, robot: int, cell: Cell, layout: ZoneLayout, leads: Sequence[Lead],
                 step_ms: float, heartbeat_ms: float | None) -> None:
        self.robot, self.cell, self.step_ms = robot, cell, step_ms
        self.zones = layout.membership_table[cell]
        self.k = 0
        self.snaps: dict[int, bytes] = {}  # zone -> digest of its snapshot of round k
        self.leads = {ld.zone: ld for ld in leads}
        self.heartbeat_ms = heartbeat_ms
        self.next_beat = 0.0 if heartbeat_ms is not None else INF
        self.heard = -INF  # the super-leader's last heartbeat

    def start(self, now: float) -> list[Output]:
        out: list[Output] = [Subscribe(HEARTBEAT)]
        out += [Subscribe(zone_channel(z, t)) for z in self.zones for t in MEMBER_TOPICS]
        out += [Subscribe(zone_channel(z, t)) for z in sorted(self.leads) for t in LEADER_TOPICS]
        return out

    def next_deadline(self) -> float:
        t = self.next_beat
        for ld in self.leads.values():
            if ld.open_at < t:
                t = ld.open_at
        return t

    def on_timer(self, now: float) -> list[Output]:
        out: list[Output] = []
        for z in sorted(self.leads):
            ld = self.leads[z]
            if ld.open_at <= now:
                ld.open_at, ld.opened_at = INF, now
                out.append(self._tick(ld))
        if self.next_beat <= now:
            self.next_beat = now + self.heartbeat_ms
            h = m.heartbeat_t()
            h.robot_id, h.role, h.zone, h.term, h.tick = self.robot, m.heartbeat_t.SUPER_LEADER, -1, 1, self.k
            out.append(publish(HEARTBEAT, h))
        return out

    def handle_msg(self, channel: str, msg, now: float) -> list[Output]:
        zone, topic = parse_channel(channel)
        if topic == "GLOBAL_TICK":
            return self._on_tick(msg) if msg.tick == self.k else []
        if topic == "SNAPSHOT":
            return self._on_snapshot(msg) if msg.tick == self.k and snapshot.intact(msg) else []
        if topic == HEARTBEAT:
            self.heard = now
            return []
        ld = self.leads.get(zone)
        if ld is None or msg.tick != ld.k:
            return []
        if topic == "DB_UPDATE":
            ld.states[msg.robot_id] = msg
            return [self._snapshot(ld)] if len(ld.states) == len(ld.members) else []
        if topic == "STATE_ACK":
            ld.state_acks.add(msg.robot_id)
        elif topic == "TICK_ACK" and msg.digest == ld.digest:
            ld.tick_acks.add(msg.robot_id)
            if len(ld.tick_acks) == len(ld.members):  # the round is over: the next, a step after it opened
                ld.k += 1
                ld.open_at = max(now, ld.opened_at + self.step_ms)
                ld.states, ld.state_acks, ld.tick_acks = {}, set(), set()
        return []

    def on_move_done(self, tick: int, cell: Cell, ok: bool, now: float) -> list[Output]:
        out: list[Output] = []
        for z in self.zones:
            a = m.tick_ack_t()
            a.robot_id, a.zone, a.term, a.tick, a.digest = self.robot, z, 1, tick, self.snaps[z]
            a.cell, a.result, a.blocked_cell = cell, m.tick_ack_t.WAITED, -1
            out.append(publish(zone_channel(z, "TICK_ACK"), a))
        self.k, self.snaps = tick + 1, {}
        return out

    # ----------------------------------------------------------- the round
    def _tick(self, ld: Lead) -> Publish:
        t = m.tick_t()
        t.zone, t.leader_id, t.term, t.tick = ld.zone, self.robot, 1, ld.k
        t.n_members, t.members = len(ld.members), list(ld.members)
        return publish(zone_channel(ld.zone, "GLOBAL_TICK"), t)

    def _on_tick(self, t: m.tick_t) -> list[Output]:
        s = m.agent_state_t()
        s.robot_id, s.zone, s.term, s.tick = self.robot, t.zone, t.term, t.tick
        s.cell = s.intent = s.goal = self.cell
        s.job_id = s.reached_job = -1
        s.committed_tick, s.status = self.k - 1, m.agent_state_t.IDLE
        s.n_zones, s.zones = len(self.zones), list(self.zones)
        s.evict_cell = s.evict_pusher = -1
        return [publish(zone_channel(t.zone, "DB_UPDATE"), s)]

    def _on_snapshot(self, snap: m.zone_snapshot_t) -> list[Output]:
        if snap.zone in self.snaps:
            return []
        self.snaps[snap.zone] = snap.digest
        a = m.state_ack_t()
        a.robot_id, a.zone, a.term, a.tick, a.digest = self.robot, snap.zone, snap.term, snap.tick, snap.digest
        out: list[Output] = [publish(zone_channel(snap.zone, "STATE_ACK"), a)]
        if len(self.snaps) == len(self.zones):
            out.append(Move(self.robot, self.k, self.cell))  # a wait in place
        return out

    def _snapshot(self, ld: Lead) -> Publish:
        s = m.zone_snapshot_t()
        s.zone, s.leader_id, s.term, s.tick = ld.zone, self.robot, 1, ld.k
        s.states = [ld.states[r] for r in ld.members]
        s.n_states = len(s.states)
        data = snapshot.seal(s)
        ld.digest = s.digest
        return Publish(zone_channel(ld.zone, "SNAPSHOT"), data)


def leads_of(layout: ZoneLayout, starts: Sequence[Cell]) -> dict[int, list[Lead]]:
    """Robot -> the zones it leads: each zone with members is led by the
    lowest id among the robots its core holds (or among its members, if its
    core holds none)."""
    members: dict[int, list[int]] = {}
    for r, c in enumerate(starts):
        for z in layout.membership_table[c]:
            members.setdefault(z, []).append(r)
    out: dict[int, list[Lead]] = {}
    for z in sorted(members):
        home = [r for r in members[z] if layout.owner(starts[r]) == z]
        leader = min(home or members[z])
        out.setdefault(leader, []).append(Lead(z, tuple(members[z])))
    return out


class NullFleet(FleetSim):
    """``FleetSim`` with every robot a ``NullNode`` (and no jobs: the run ends at max_ticks)."""

    def __init__(self, sc: Scenario, heartbeat_ms: float = 100.0) -> None:
        self.plan, self.heartbeat_ms = leads_of(sc.layout, sc.starts), heartbeat_ms
        self.first_move: tuple[float, float, int, int] | None = None  # (wall, CPU, sends, copies) at tick 0
        super().__init__(sc)

    def _spawn(self, r: int) -> None:
        sc = self.sc
        node = NullNode(r, sc.starts[r], sc.layout, self.plan.get(r, ()), sc.step_ms,
                        self.heartbeat_ms if r == 0 else None)
        self.nodes[r] = self._node[r] = node  # type: ignore[assignment]
        self._apply(r, node.start(self.now))
        self._reschedule(r)

    def _control(self, outputs) -> None:
        super()._control(outputs)
        self._ctl_done = False  # (no jobs: not a reason to stop)

    def _advance(self, tick: int) -> None:
        if self.first_move is None:
            stats = self.net.stats
            self.first_move = (time.perf_counter(), time.process_time(), stats.messages, stats.deliveries)
        super()._advance(tick)

    def _result(self, wall: float):  # type: ignore[override]
        return wall


@dataclass(frozen=True)
class Floor:
    """A null-round run's figures, over the ticks after the first move (as the scale bench counts)."""

    robots: int
    ticks: int
    us_per_robot_tick: float
    cpu_us_per_robot_tick: float
    msgs_per_robot_tick: float
    heard_per_robot_tick: float
    collisions: int


def floor(sc: Scenario) -> Floor:
    """Run ``sc``'s robots (its jobs and faults unused) as null nodes to ``sc.max_ticks``."""
    sim = NullFleet(Scenario(sc.grid, sc.layout, sc.starts, [], seed=sc.seed, max_ticks=sc.max_ticks,
                             step_ms=sc.step_ms))
    sim.run()
    wall, cpu = time.perf_counter(), time.process_time()
    if sim.first_move is None:
        raise RuntimeError("the null round never moved (no robot, or no zone)")
    wall0, cpu0, sent0, heard0 = sim.first_move
    ticks = max(1, sim.max_tick)  # (the ticks after the first move, tick 0)
    k = ticks * sim.n
    stats = sim.net.stats
    return Floor(sim.n, ticks, (wall - wall0) / k * 1e6, (cpu - cpu0) / k * 1e6,
                 (stats.messages - sent0) / k, (stats.deliveries - heard0) / k, sim.world.collisions())
