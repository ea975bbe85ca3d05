"""The seeded fleet simulator: every robot's node, the job controller and
the world in one process, over a simulated network, on a simulated clock.

Events run in (time, sequence) order; nothing waits for real time. The
world (``sim_backend.world``) is the ground truth and the safety monitor;
the controller's records are the ground truth of jobs.

Shortcuts (``share=True``, the default; printed in the output): a payload
is decoded once per publication and the decoded message handed to every
receiver (and to the receivers of a byte-identical payload re-sent while
it is among the latest DECODED_PER_ROBOT x N: the roles never modify a
message they receive), and the robots share one ``ZonePlanner`` that
resolves each (zone, tick, digest) once, and a leader assignment a robot
already holds is not queued for it (``stale.py``: its handler would drop
it untouched). Every payload is still encoded by its sender and strictly
decoded. With ``share=False`` each robot decodes its own copy, runs its
own planner and gets every copy; the digest is the same (a test checks).

Not shortcuts (nothing any role sees changes): the network draws its
random numbers ahead in blocks (the same stream), a re-announcement's
copies are fanned out with numpy, a send to many subscribers is queued as
one stream of its copies in (time, seq) order (``_enqueue``), the cyclic
garbage collector is paused during ``run()``, a step in which a delivery
alone is due skips the loop's other checks (event_loop.py), a snapshot's
digest is checked on the bytes it came in (snapshot.decoded) and the
hottest messages are packed by fastcodec (lcm-gen's bytes).
"""

from __future__ import annotations

import gc
import heapq
import time as wallclock
from collections import OrderedDict
from dataclasses import dataclass, field
from itertools import repeat
from typing import Callable

import numpy as np

from sim_backend.world import World

from ..controller import JobController, JobSpec
from ..planning.decision import PlannerConfig
from ..protocol.config import ProtocolConfig
from ..protocol.io import Move, Persist, Publish, Subscribe, Unsubscribe
from ..protocol.jobs import path_cost
from ..protocol.node import Node
from ..protocol.planner import ZonePlanner
from ..protocol.wire import DecodeError, decode, parse_channel
from ..world.distance import Distances
from ..world.grid import Cell, Grid
from ..world.zones import ZoneLayout
from .event_loop import CONTROLLER, EventLoop
from .fault_driver import FaultDriver
from .faults import FaultEvent, FaultPlan
from .network import SimNetwork
from .results import SimResult
from .stale import Parked, StaleMemo, stale_assignment

OBSERVED = ("TICK_ACK", "LEADER", "DIRAC_SUPER_HEARTBEAT")
FANOUT = 8  # a send with more copies than this is queued as one stream (FleetSim._enqueue)
DECODED_PER_ROBOT = 8  # share=True: decoded payloads kept for byte-identical re-sends, per robot
Progress = Callable[[int, int, int], None]  # (tick, jobs done, jobs total)


@dataclass
class Scenario:
    grid: Grid
    layout: ZoneLayout
    starts: list[Cell]
    jobs: list[JobSpec]
    seed: int = 0
    faults: FaultPlan = field(default_factory=FaultPlan)
    balance: bool = True
    max_ticks: int = 2000
    step_ms: float = 100.0
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig.lifelong)
    share: bool = True

    def __post_init__(self) -> None:
        if self.max_ticks < 0:
            raise ValueError(f"max_ticks must be >= 0, got {self.max_ticks}")
        self.faults.check_fleet(len(self.starts), len(self.layout))


def follow_timeout_ms(cfg: ProtocolConfig, step_ms: float) -> float:
    """How long the world lets a robot wait for its cell's occupant to move
    on: longer than a robot may wait for its zones' ticks before it moves,
    so that the occupant's lateness changes no outcome."""
    return cfg.tick_wait_ms + 4 * step_ms


def random_starts(grid: Grid, n: int, rng: np.random.Generator) -> list[Cell]:
    free = grid.free_cells()
    if n > len(free):
        raise ValueError(f"{n} robots do not fit the map's {len(free)} free cells")
    return [int(c) for c in rng.choice(free, size=n, replace=False)]


class FleetSim(FaultDriver, EventLoop):
    fanout = FANOUT  # (a class attribute: the nodes publish while __init__ spawns them)

    def __init__(self, sc: Scenario, progress: Progress | None = None) -> None:
        self.sc, self.progress = sc, progress
        self.tap: Callable[[float, str, bytes], None] | None = None  # sees every publication (dirac sim --record)
        self.n = len(sc.starts)
        self.rng = np.random.default_rng([sc.seed, 7])
        self.world = World(sc.grid, dict(enumerate(sc.starts)), step_ms=sc.step_ms,
                           follow_timeout_ms=follow_timeout_ms(sc.protocol, sc.step_ms))
        self.net = SimNetwork(sc.seed, sc.faults.link)
        self.distances = Distances(sc.grid)
        self.cost = path_cost(self.distances)
        self.shared = ZonePlanner(sc.grid, sc.layout, sc.planner, self.distances, cache=4096) if sc.share else None
        self.controller = JobController(sc.grid, sc.jobs, step_ms=sc.step_ms, layout=sc.layout)
        self.now = 0.0
        self.seq = 0
        self.events: list = []  # (time, seq, dst, channel, data, msg, rest): see _enqueue
        self.last_event: tuple = (-1.0, -1)  # (time, seq) of the latest event taken off the queue
        # (channel, payload) -> decoded, the latest kept (re-sends come within a
        # few rounds: about 8 publications per robot)
        self._decoded: OrderedDict[tuple[str, bytes], object] = OrderedDict()
        self._decoded_kept = DECODED_PER_ROBOT * self.n + 4096
        self.parked = Parked()  # deliveries not queued (share=True): see stale.py
        self.stale = StaleMemo(self.n, 4 * len(sc.layout) + 64)  # who is known to find an assignment stale
        self._ctl_done = False  # controller.done(), recomputed after each controller call
        self._settle_by: float | None = None  # when the run ends at the latest once every job is done
        self._settle_upto, self._settle_next = 0, 0.0  # the last job's tick; the next check (EventLoop._settled)
        self._ctl_due: float | None = None  # controller.deadline(), the same (set in __init__ below)
        self._world_due: float | None = None  # world.next_event_time(), valid unless _world_dirty
        self._world_dirty = True  # set by a command or a poll (nothing else changes the world)
        self.timers: list = []  # (time, seq, node)
        self.scheduled: list[float | None] = [None] * self.n  # robot -> its timer's time (None: none)
        self.nodes: dict[int, Node] = {}
        self._node: list[Node | None] = [None] * self.n  # the same as nodes, by robot id (hot lookups)
        self.incarnation = [0] * self.n
        self.stable: dict[int, dict[str, object]] = {}  # robot -> its disk (what it persisted), kept across crashes
        self.crashed: set[int] = set()
        self.max_tick = -1  # the highest round number any robot has completed
        self.rounds_run = 0  # new highest rounds reached, a skip of round numbers counting one (the tick budget)
        self.tick_times: list[float] = []  # time the fleet first reached each tick
        self.digests: dict[tuple[int, int], set[bytes]] = {}
        self.digest_splits = 0
        self.leader_of: dict[int, int] = {}
        self.leader_changes = 0
        self.super_terms: set[int] = set()
        self.supers_by_term: dict[int, set[int]] = {}
        self.fault_log: list[str] = []
        self.pending_faults = sorted(sc.faults.events, key=lambda e: e.sort_key())
        self.open_windows: list[FaultEvent] = []
        self.healed_at_tick = 0
        self._ctl_due = self.controller.deadline()
        for ch in ("DIRAC_JOB_ACK", "DIRAC_JOB_DONE", "DIRAC_ASSIGNMENTS"):
            self.net.subscribe(CONTROLLER, ch)
        for r in range(self.n):
            self._spawn(r)

    # ----------------------------------------------------------- nodes
    def _spawn(self, r: int) -> None:
        sc = self.sc
        planner = self.shared or ZonePlanner(sc.grid, sc.layout, sc.planner, self.distances)
        node = Node(r, self.world.cell_of(r), sc.grid, sc.layout, sc.protocol, planner, self.cost, self.n,
                    incarnation=self.incarnation[r], now=self.now, balance=sc.balance,
                    stable=self.stable.get(r))
        self.nodes[r] = self._node[r] = node
        self._apply(r, node.start(self.now))
        self._reschedule(r)

    def _crash(self, r: int, why: str) -> None:
        if r in self.crashed or r not in self.nodes:
            return
        del self.nodes[r]
        self._node[r] = None
        self.crashed.add(r)
        self.net.unsubscribe_all(r)
        self.scheduled[r] = None
        self.fault_log.append(f"t={self.now:.0f}ms tick {self.max_tick}: crash robot {r} ({why})")

    def _restart(self, r: int) -> None:
        if r not in self.crashed:
            return
        self.crashed.discard(r)
        self.incarnation[r] += 1
        self.fault_log.append(f"t={self.now:.0f}ms tick {self.max_tick}: restart robot {r}")
        self.stale.forget(r)
        for ev in self.parked.take(r, self.last_event):  # a new node: what it would have been sent
            heapq.heappush(self.events, ev)
        self._spawn(r)

    def _reschedule(self, r: int) -> None:
        node = self._node[r]
        if node is None:
            return
        t, now = node.next_deadline(), self.now
        if now > t:  # (max(t, now))
            t = now
        if self.scheduled[r] != t:
            self.scheduled[r] = t
            self.seq = seq = self.seq + 1
            heapq.heappush(self.timers, (t, seq, r))

    # ----------------------------------------------------------- outputs
    def _apply(self, src: int, outputs) -> None:
        for o in outputs:
            if type(o) is Publish or isinstance(o, Publish):  # (the exact type first: hot)
                self._publish(src, o)
            elif isinstance(o, Move):
                self.world.command(self.now, o.robot, o.tick, o.cell)
                self._world_dirty = True
            elif isinstance(o, Persist):
                self.stable.setdefault(src, {})[o.key] = o.value
            elif isinstance(o, Subscribe):
                self.net.subscribe(src, o.channel)
            elif isinstance(o, Unsubscribe):
                self.net.unsubscribe(src, o.channel)

    def _publish(self, src: int, p: Publish) -> None:
        if self.tap is not None:
            self.tap(self.now, p.channel, p.data)
        msg = self._decode_shared(p) if self.sc.share else None
        _, topic = parse_channel(p.channel)
        if topic in OBSERVED:
            self._observe(topic, p, msg)
        if topic == "LEADER" and msg is not None:
            self._publish_assignment(src, p.channel, p.data, msg)
            return
        seq, channel, data = self.seq, p.channel, p.data
        times, dsts = self.net.send_arrays(self.now, src, channel, data)  # copy k has seq seq + 1 + k
        self._enqueue(times, range(seq + 1, seq + 1 + len(times)), dsts, channel, data, msg)
        self.seq = seq + len(times)

    def _enqueue(self, times, seqs, dsts, channel: str, data: bytes, msg) -> None:
        """Queue a send's copies (parallel sequences). A send to more than
        ``fanout`` subscribers goes in as one stream: its copies sorted by
        (time, seq), each entry's ``rest`` the copies after it, reversed, so
        the queue holds only the earliest copy not yet delivered and each
        delivery brings in the next (``_deliver``): the same (time, seq) order
        as an entry per copy, in a queue the size of the sends in flight, not
        of their copies (a 10,000-robot fleet's first namings: 1.3 million)."""
        events, n = self.events, len(times)
        if n <= self.fanout:
            for e in zip(times, seqs, dsts, repeat(channel), repeat(data), repeat(msg), repeat(None)):
                heapq.heappush(events, e)
            return
        rest: list = []  # (descending: (time, seq) is unique, so the sort never compares further)
        rest.extend(sorted(zip(times, seqs, dsts, repeat(channel), repeat(data), repeat(msg), repeat(rest)),
                           reverse=True))
        heapq.heappush(events, rest.pop())

    def _publish_assignment(self, src: int, channel: str, data: bytes, msg) -> None:
        """A leader assignment to the zone's neighbourhood: only the copies
        that may change their receiver are queued, the others parked (stale.py)."""
        seq, nodes = self.seq, self._node
        times, dsts = self.net.send_numpy(self.now, src, channel, data)  # copy k has seq seq + 1 + k
        known = self.stale.known(msg)
        if len(dsts) and 0 <= dsts.min() and dsts.max() < self.n:
            maybe = np.flatnonzero(~known[dsts])
        else:  # (not robots only: check every copy)
            maybe = np.arange(len(dsts))
        qi, qt, qd = [], [], []  # the copies queued: positions, times, destinations
        for i, dst, t in zip(maybe.tolist(), dsts[maybe].tolist(), times[maybe].tolist()):
            node = nodes[dst] if 0 <= dst < self.n else None
            if node is None or not stale_assignment(node, msg):
                qi.append(i)
                qt.append(t)
                qd.append(dst)
            elif 0 <= dst < self.n:
                known[dst] = True
        self._enqueue(qt, [seq + 1 + i for i in qi], qd, channel, data, msg)
        self.parked.park(self.now, times, dsts, seq, set(qi), channel, data, msg)
        self.seq = seq + len(times)

    def _decode_shared(self, p: Publish):
        """The payload decoded once for all its receivers, and for those of
        any byte-identical payload sent since (re-sends: snapshots, acks); None
        when it does not decode (each receiver then drops its copy itself)."""
        key = (p.channel, p.data)
        memo = self._decoded
        msg = memo.get(key)
        if msg is None:
            try:
                msg = decode(p.channel, p.data)
            except DecodeError:
                return None
            memo[key] = msg
            if len(memo) > self._decoded_kept:
                memo.popitem(last=False)
        return msg

    def _observe(self, topic: str, p: Publish, msg) -> None:
        """The simulator's own view of what was said: invariants and counts
        (``msg``: the payload already decoded, or None); topic is one of OBSERVED."""
        a = msg if msg is not None else decode(p.channel, p.data)
        if topic == "TICK_ACK":
            s = self.digests.setdefault((a.zone, a.tick), set())
            s.add(bytes(a.digest))
            if len(s) == 2:
                self.digest_splits += 1
        elif topic == "LEADER":
            prev = self.leader_of.get(a.zone)
            if prev != a.leader_id:
                if prev is not None:
                    self.leader_changes += 1
                self.leader_of[a.zone] = a.leader_id
        else:  # DIRAC_SUPER_HEARTBEAT
            self.super_terms.add(a.term)
            self.supers_by_term.setdefault(a.term, set()).add(a.robot_id)

    # ----------------------------------------------------------- the loop
    def run(self) -> "SimResult":
        start = wallclock.perf_counter()
        was_enabled = gc.isenabled()
        gc.disable()  # see _loop
        gc.freeze()
        try:
            self._loop()
            # before the collector resumes: its first pass over a large fleet's
            # objects, out of the freeze, made this 0.48 s instead of 0.04 s
            # at 10,000 robots
            return self._result(wallclock.perf_counter() - start)
        finally:
            gc.unfreeze()
            if was_enabled:
                gc.enable()

    def _control(self, outputs) -> None:
        """The controller's outputs; its done() and deadline() change only when it is called."""
        self._apply(CONTROLLER, outputs)
        self._ctl_done = self.controller.done()
        self._ctl_due = self.controller.deadline()

    def _advance(self, tick: int) -> None:
        self.rounds_run += 1
        while self.max_tick < tick:
            self.max_tick += 1
            self.tick_times.append(self.now)
        if self.progress and tick % 50 == 0:
            s = self.controller.summary()
            self.progress(tick, s["jobs_done"], len(self.sc.jobs))

    # ----------------------------------------------------------- results
    def _result(self, wall: float) -> SimResult:
        return SimResult.of(self, wall)

