"""The fleet simulator's event loop (a mixin of ``FleetSim``): every due
thing in (time, sequence) order — the world's feedback, the deliveries, the
nodes' timers, the controller's deadline — one step per time."""

from __future__ import annotations

import gc
import heapq
from typing import TYPE_CHECKING

import dirac_msgs as m

from ..controller import JobController
from .stale import stale_assignment

if TYPE_CHECKING:
    from .fleet import FleetSim

CONTROLLER = JobController.NODE
LeaderAssignment = m.leader_assignment_t
GC_STEPS = 1 << 22  # steps between garbage collections during a run (see EventLoop._loop)
SETTLE_MS = 5000.0  # after the last job, at most this long for every robot to reach its round (_settled)


class EventLoop:
    """``FleetSim``'s loop."""

    def _loop(self: FleetSim) -> None:
        """The events, in order, until the run ends. The cyclic garbage
        collector is off meanwhile (what was there before is frozen) and
        runs every GC_STEPS steps instead: the roles make next to no cyclic
        garbage, and its automatic passes over a large fleet's live objects
        cost a sixth of a 10,000-robot run. (It changes no decision.)
        With no fault pending, the steps in which a delivery alone is due
        take a shorter way (``_deliveries_alone``, tests/test_event_loop.py)."""
        sc = self.sc
        time_limit = sc.max_ticks * sc.step_ms * 20 + 60_000
        self._control(self.controller.on_timer(0.0))
        same, last, steps = 0, -1.0, 0
        while True:
            t = self._next_time()
            if t is None or t > time_limit:
                break
            same = same + 1 if t == last else 0
            if same > 100_000:  # a deadline that never moves: a bug, never a hang
                raise RuntimeError(f"simulator stuck at t={t} ms (a deadline does not advance)")
            last = self.now = t
            if self.pending_faults or self.open_windows:
                self._faults()
                self._world_dirty = True
            w = self._world_next() if self._world_dirty else self._world_due
            self._step(w is not None and w <= t)
            if (self._ctl_done and self._settled()) or self.rounds_run > sc.max_ticks:  # (rounds 0..max_ticks, skips counting one)
                # the faults due by the last tick happen (a round-number skip
                # can pass a restart's tick in this step; the robot's disk
                # holds its zones' jobs: sweep seed 9266)
                self._faults()
                break
            steps += 1
            if steps % GC_STEPS == 0:
                gc.collect()
            if not (self.pending_faults or self.open_windows):
                ran = self._deliveries_alone(time_limit, steps)
                if ran:
                    steps, same, last = steps + ran, 0, self.now
                if self._ctl_done and self._settled():
                    break

    def _settled(self: FleetSim) -> bool:
        """Every job done, and every live robot has executed the rounds up
        to the last job's (the digest's moves: a robot a round behind may not
        have made its move of that round yet when the last job is done),
        or SETTLE_MS have passed since the last job (a robot may be stuck)."""
        if self._settle_by is None:
            self._settle_by, self._settle_upto = self.now + SETTLE_MS, self.controller.makespan()
        if self.now >= self._settle_by:
            return True
        if self.now < self._settle_next:  # (a pass over the fleet at most every millisecond)
            return False
        self._settle_next = self.now + 1.0
        upto = self._settle_upto
        return all(n.agent.committed >= upto for n in self.nodes.values())

    def _deliveries_alone(self: FleetSim, time_limit: float, steps: int) -> int:
        """The next steps while a delivery alone is due first (no timer, world
        event or controller deadline at or before it): ``_step`` run without
        ``_loop``'s search for the next time and its fault checks, a step per
        delivery time, most of a run's (faults pending: none). The steps run."""
        events, timers, scheduled, pop = self.events, self.timers, self.scheduled, heapq.heappop
        ran = 0
        while events:
            t = events[0][0]
            if t > time_limit or t == self.now:  # (the same time again: _loop's stuck check)
                break
            while timers and scheduled[timers[0][2]] != timers[0][0]:
                pop(timers)  # stale entry
            if timers and timers[0][0] <= t:
                break
            w = self._world_next() if self._world_dirty else self._world_due
            c = self._ctl_due
            if (w is not None and w <= t) or (c is not None and c <= t):
                break
            self.now = t
            self._step(False)  # (no world feedback due: no poll)
            ran += 1
            if (steps + ran) % GC_STEPS == 0:
                gc.collect()
            if self._ctl_done:
                break
        return ran

    def _next_time(self: FleetSim) -> float | None:
        """The next time anything is due (``_loop``'s steps; not those ``_deliveries_alone`` runs)."""
        timers, scheduled = self.timers, self.scheduled
        while timers and scheduled[timers[0][2]] != timers[0][0]:
            heapq.heappop(timers)  # stale entry
        t = timers[0][0] if timers else None
        if self.events:
            e = self.events[0][0]
            if t is None or e < t:
                t = e
        w = self._world_next() if self._world_dirty else self._world_due
        if w is not None and (t is None or w < t):
            t = w
        c = self._ctl_due
        if c is not None and (t is None or c < t):
            t = c
        return t

    def _world_next(self: FleetSim) -> float | None:
        if self._world_dirty:
            self._world_due, self._world_dirty = self.world.next_event_time(), False
        return self._world_due

    def _step(self: FleetSim, poll: bool) -> None:
        """Everything due at ``now``: the world's feedback (``poll``: the world
        has some due; a poll with none due changes nothing), deliveries, timers."""
        now = self.now
        touched: list[int] = []
        if poll:
            self._world_dirty = True
            for fb in self.world.poll(now):
                node = self.nodes.get(fb.robot)
                if node is not None:
                    self._apply(fb.robot, node.on_move_done(fb.tick, fb.cell, fb.ok, now))
                    touched.append(fb.robot)
                if fb.tick > self.max_tick and fb.ok:
                    self._advance(fb.tick)
        events = self.events
        if events and events[0][0] <= now:
            self._deliver(now, touched)
        timers = self.timers
        if timers and timers[0][0] <= now:
            scheduled, nodes = self.scheduled, self._node
            while timers and timers[0][0] <= now:
                _, _, r = heapq.heappop(timers)
                if scheduled[r] is None or scheduled[r] > now:
                    continue
                scheduled[r] = None
                node = nodes[r]
                if node is not None:
                    self._apply(r, node.on_timer(now))
                    touched.append(r)
        c = self._ctl_due
        if c is not None and c <= now:
            self._control(self.controller.on_timer(now))
        if len(touched) == 1:
            self._reschedule(touched[0])
        elif touched:
            for r in sorted(set(touched)):
                self._reschedule(r)

    def _deliver(self: FleetSim, now: float, touched: list[int]) -> None:
        """Every delivery due at ``now``, in (time, seq) order (those it causes too)."""
        events, nodes, pop, apply, n = self.events, self._node, heapq.heappop, self._apply, self.n
        while events and events[0][0] <= now:
            ev = events[0]
            _, _, dst, channel, data, msg, rest = ev
            if rest:  # a stream's next copy takes its place (FleetSim._enqueue)
                heapq.heapreplace(events, rest.pop())
            else:
                pop(events)
            self.last_event = ev[:2]
            if dst == CONTROLLER:
                self._control(self.controller.handle(channel, data, now))
                continue
            node = nodes[dst] if 0 <= dst < n else None
            if node is None:
                continue
            out = node.handle_msg(channel, msg, now) if msg is not None else node.handle(channel, data, now)
            if type(msg) is LeaderAssignment and stale_assignment(node, msg):
                self.stale.known(msg)[dst] = True  # handled: from now on stale for this node
            if out:
                apply(dst, out)
            touched.append(dst)
