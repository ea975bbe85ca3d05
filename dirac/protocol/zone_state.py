"""A zone's agreed state between rounds, and the job bookkeeping on it.

Everything here travels in the zone's snapshot (``ZoneState.from_snapshot``
rebuilds it), so a new leader inherits the pool, the assignments and the
completed jobs exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

import dirac_msgs as m

from ..world.grid import Cell

InZone = Callable[[Cell], bool]


def assignment(zone: int, term: int, tick: int, job_id: int, robot: int, cell: Cell,
               priority: int, cost: int) -> m.job_assignment_t:
    a = m.job_assignment_t()
    a.job_id, a.robot_id, a.zone, a.term, a.tick = job_id, robot, zone, term, tick
    a.cell, a.priority, a.cost = cell, priority, cost
    return a


NO_HOLDER = -1  # an assignment with no known robot: a held job quarantined for the job lease


def obstacle_key(cell: Cell) -> int:
    """The key of an unknown obstacle among a zone's blocked cells (robot ids are >= 0)."""
    return -2 - cell


@dataclass
class ZoneState:
    """What a leader carries from round to round (all of it in the snapshot)."""

    pool: dict[int, m.job_t] = field(default_factory=dict)  # open + assigned jobs
    assigned: dict[int, m.job_assignment_t] = field(default_factory=dict)  # jobs and migrations
    done: dict[int, tuple[int, int]] = field(default_factory=dict)  # job -> (robot, tick)
    cells: dict[int, frozenset[Cell]] = field(default_factory=dict)  # where each member may stand
    declared: set[int] = field(default_factory=set)  # declared dead
    members: set[int] = field(default_factory=set)  # listed in the last snapshot

    @classmethod
    def from_snapshot(cls, s: m.zone_snapshot_t) -> "ZoneState":
        z = cls()
        z.pool = {j.job_id: j for j in s.jobs}
        z.assigned = {a.job_id: a for a in s.assignments}
        z.done = {j: (r, t) for j, r, t in zip(s.done_jobs, s.done_robots, s.done_ticks)}
        for st in s.states:
            z.cells[st.robot_id] = frozenset((st.cell,))
            z.members.add(st.robot_id)
        for r, c in zip(s.dead, s.dead_cells):
            z.cells[r] = z.cells.get(r, frozenset()) | {c} if r not in z.members else z.cells[r]
        z.declared = set(s.declared)
        return z

    def block_obstacle(self, cell: Cell) -> None:
        """A granted move into ``cell`` failed: something the zone does not
        know of (a robot that died where no live one saw it) stands there.
        It is blocked like a dead robot, under its own key, until a robot
        reports standing there (``clear_obstacle``)."""
        if any(cell in cells for r, cells in self.cells.items() if r >= 0 and len(cells) == 1):
            return  # a robot it knows of: nothing new
        self.cells[obstacle_key(cell)] = frozenset((cell,))
        self.declared.add(obstacle_key(cell))

    def clear_obstacle(self, cell: Cell) -> None:
        key = obstacle_key(cell)
        if key in self.cells:
            del self.cells[key]
            self.declared.discard(key)

    def settle_reports(self, reports: Mapping[int, int], tick: int) -> list[tuple[int, int, Cell]]:
        """Done reports from the robots that hold the jobs: (job, robot, cell) completed."""
        done = []
        for job_id, robot in sorted(reports.items()):
            a = self.assigned.get(job_id)
            # (held for nobody: a state this zone lost gave it to the robot that reports it done)
            if a is not None and a.robot_id in (robot, NO_HOLDER) and job_id >= 0:
                self.done[job_id] = (robot, tick)
                del self.assigned[job_id]
                self.pool.pop(job_id, None)
                done.append((job_id, robot, a.cell))
        return done

    def drop_ended(self, listed: Mapping[int, m.agent_state_t], tick: int, in_band: InZone,
                   lease: int) -> None:
        """A job's assignment is a lease its holder renews by being listed
        (its tick is the last round that heard the holder): a holder declared
        dead keeps its job until ``lease`` ticks after that, so a robot only
        cut off — its side stops — finds its job still its own when the
        partition heals, and is not given to a second robot. A migration ends
        when its robot dies, leaves the zone's band or stops migrating."""
        for job_id, a in list(self.assigned.items()):
            if job_id >= 0:
                if a.robot_id in listed and a.tick < tick:  # (NO_HOLDER is never listed)
                    self.assigned[job_id] = assignment(a.zone, a.term, tick, job_id, a.robot_id, a.cell,
                                                       a.priority, a.cost)
                elif (a.robot_id in self.declared or a.robot_id == NO_HOLDER) and tick - a.tick >= lease:
                    del self.assigned[job_id]
                continue
            s = listed.get(a.robot_id)
            if a.robot_id in self.declared or a.robot_id not in self.cells or (s is not None and (
                    not in_band(s.cell) or (s.status != m.agent_state_t.MIGRATING and tick > a.tick + 1))):
                del self.assigned[job_id]

    def hold(self, new_jobs: Mapping[int, m.job_t], zone: int, term: int, tick: int) -> list[int]:
        """New jobs into the pool (never a done one twice); the ids to ack.
        A job some leader assigned before (``held`` ASSIGNED) that this zone
        does not know was in a state this zone lost: it may be a cut-off
        robot's, so it is given to nobody (NO_HOLDER) for the job lease,
        unless its holder turns up (``adopt``). One only accepted is free: a
        robot given it, unknown to the controller, was listed in the snapshot
        that gave it, and a new leader recovers from its members' snapshots."""
        for job_id, job in sorted(new_jobs.items()):
            if job_id not in self.done and job_id not in self.pool:
                self.pool[job_id] = job
                if job.held == m.job_t.ASSIGNED:
                    self.assigned[job_id] = assignment(zone, term, tick, job_id, NO_HOLDER, job.cell,
                                                       job.priority, 0)
        return sorted(new_jobs)

    def adopt(self, listed: Mapping[int, m.agent_state_t], zone: int, term: int, tick: int) -> None:
        """A listed robot on a job of the pool that nobody holds is its holder
        (it took it under a state this zone lost), if it holds nothing else here."""
        busy = {a.robot_id for a in self.assigned.values()}
        for r, s in sorted(listed.items()):
            j = s.job_id
            if s.status != m.agent_state_t.ON_JOB or j not in self.pool or r in busy:
                continue
            a = self.assigned.get(j)
            if a is None or a.robot_id == NO_HOLDER:
                job = self.pool[j]
                self.assigned[j] = assignment(zone, term, tick, j, r, job.cell, job.priority, 0)
                busy.add(r)

    def idle(self, listed: Mapping[int, m.agent_state_t], home: InZone) -> set[int]:
        """Listed home members that are idle and hold no assignment."""
        busy = {a.robot_id for a in self.assigned.values()}
        return {r for r, s in listed.items()
                if s.status == m.agent_state_t.IDLE and r not in busy and home(s.cell)}
