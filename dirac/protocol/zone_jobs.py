"""A zone leader's job traffic: what it hears between decisions (jobs,
migration mandates; bids and done reports come in the members' states), the round's job step on the zone's
agreed state, and what it says once the round commits (acks, completions).

A job is acked only once the snapshot that holds it has committed, and a
completion confirmed only once the snapshot that records it has: a new
leader starting from the freshest snapshot then never forgets an acked job
nor confirms a done one twice.
"""

from __future__ import annotations

from typing import Mapping

import dirac_msgs as m

from ..world.grid import Cell, Grid
from ..world.zones import ZoneLayout
from .config import ProtocolConfig
from .io import Output, publish
from .jobs import assign
from .migration import migration_targets
from .zone_state import ZoneState, assignment

MIGRATIONS_PER_MANDATE = 64  # migration ids: -1 - (mandate id x this + i)
# rounds an inherited open job waits for the controller to name it again
# (it polls undone jobs every 500 ms) before it is dropped as done elsewhere
VERIFY_ROUNDS = 20


class ZoneJobs:
    """The jobs side of one zone leader, for one term."""

    def __init__(self, zone: int, me: int, term: int, grid: Grid, layout: ZoneLayout,
                 config: ProtocolConfig) -> None:
        self.zone, self.me, self.term = zone, me, term
        self.grid, self.layout, self.cfg = grid, layout, config
        self.new_jobs: dict[int, m.job_t] = {}
        self.to_ack: list[int] = []  # jobs in the current snapshot, acked when it commits
        self.confirm: list[tuple[int, int, Cell]] = []  # (job, robot, cell) done in the current snapshot
        self.mandates: dict[int, m.migration_mandate_t] = {}
        self.mandates_done: set[int] = set()
        self.bids: dict[int, dict[int, int]] = {}  # this round's: robot -> job -> cost
        self.reports: dict[int, int] = {}  # this round's: job -> robot that reports it done
        # jobs the controller named in this term (or first held by it): only
        # these are given out. An inherited snapshot may be older than the
        # zone's last rounds (its leader died with them), and a job done in
        # those would be done twice (10,000-seed sweep seed 746)
        self.verified: set[int] = set()
        self.rounds = 0
        self.late_mandates = 0
        self.late_jobs = 0  # jobs taken in after their release round (came late: timing mattered)

    # ----------------------------------------------------------- heard
    def new_round(self) -> None:
        self.bids, self.reports = {}, {}

    def heard(self, states: Mapping[int, m.agent_state_t]) -> None:
        """The round's bids and done reports: what its states carry."""
        self.bids = {r: dict(zip(s.bid_jobs, s.bid_costs)) for r, s in states.items() if s.n_bids}
        self.reports = {}
        for r in sorted(states):
            if states[r].reached_job >= 0:
                self.reports.setdefault(states[r].reached_job, r)

    def on_mandate(self, md: m.migration_mandate_t) -> None:
        if md.mandate_id not in self.mandates_done:
            self.mandates[md.mandate_id] = md

    def on_job(self, job: m.job_t, z: ZoneState, leased: bool) -> list[Output]:
        """Refused (off the map: zone 0 answers; on an obstacle), a
        duplicate (done: confirmed again; held), or taken for the next
        decision. Unleased, it answers nothing (it may be deposed) but still
        takes a job it does not hold: a leader just named, whose zone's
        state died with its only holder, would otherwise drop the job the
        controller's poll brought back and wait for the next poll (sweep
        seed 3605: the run ended 0.4 ms before it, the job on the controller
        alone). Only a decision, under a lease, holds and acks it."""
        if not self.grid.on_map(job.cell):
            if self.zone != 0:
                return []
            return [self._ack(job.job_id, m.job_ack_t.REFUSED_OFF_MAP,
                              f"cell {job.cell} is off the {self.grid.height}x{self.grid.width} map")]
        if self.layout.owner(job.cell) != self.zone:
            return []
        if not leased:
            if self.grid.is_free(job.cell) and job.job_id not in z.done and job.job_id not in z.pool:
                self.new_jobs.setdefault(job.job_id, job)
            return []
        if not self.grid.is_free(job.cell):
            row, col = self.grid.coord(job.cell)
            return [self._ack(job.job_id, m.job_ack_t.REFUSED_OBSTACLE,
                              f"cell {job.cell} (x={col}, y={row}) is an obstacle")]
        if job.job_id in z.done:
            return [self._ack(job.job_id, m.job_ack_t.DUPLICATE, "done"),
                    self._done(z, job.job_id, z.done[job.job_id][0], job.cell)]
        if job.job_id in z.pool:
            self.verified.add(job.job_id)
            out = [self._ack(job.job_id, m.job_ack_t.DUPLICATE, "held")]
            a = z.assigned.get(job.job_id)
            if a is not None and a.robot_id >= 0 and job.held != m.job_t.ASSIGNED:
                out.append(publish("DIRAC_ASSIGNMENTS", a))  # its first publication was lost
            return out
        self.new_jobs.setdefault(job.job_id, job)
        return []

    # ----------------------------------------------------------- decided
    def step(self, z: ZoneState, listed: Mapping[int, m.agent_state_t], tick: int) -> list[Output]:
        """The round's job step, into ``z``: completions, ended assignments,
        new jobs, adopted holders, migrations, then the cheapest idle bidder
        for each open job. Publishes the new assignments."""
        self.confirm = z.settle_reports(self.reports, tick)
        z.drop_ended(listed, tick, lambda c: self.layout.in_band(self.zone, c), self.cfg.job_lease)
        due = {j: job for j, job in self.new_jobs.items() if job.release_tick <= tick}  # the others wait
        self.late_jobs += sum(1 for job in due.values() if job.release_tick < tick)
        self.to_ack = z.hold(due, self.zone, self.term, tick)
        self.verified.update(due)
        z.adopt(listed, self.zone, self.term, tick)
        self.new_jobs = {j: job for j, job in self.new_jobs.items() if j not in due}
        self.rounds += 1
        if self.rounds % VERIFY_ROUNDS == 0:
            self._drop_unverified(z)
        idle = z.idle(listed, self._home)
        due = sorted((md for md in self.mandates.values() if md.tick <= tick), key=lambda x: x.mandate_id)
        for mandate in due:
            moves = migration_targets(self.grid, self.layout, mandate.to_zone,
                                      {r: listed[r].cell for r in idle}, mandate.count)
            for i, (robot, cell) in enumerate(moves):
                mid = -1 - (mandate.mandate_id * MIGRATIONS_PER_MANDATE + i)  # migrations: negative ids
                z.assigned[mid] = assignment(self.zone, self.term, tick, mid, robot, cell, 0, 0)
                idle.discard(robot)
            self.mandates_done.add(mandate.mandate_id)
            del self.mandates[mandate.mandate_id]
            if mandate.tick < tick:  # came after its round: its effect depends on timing
                self.late_mandates += 1
        out: list[Output] = []
        open_jobs = [j for j in z.pool.values() if j.job_id not in z.assigned and j.job_id in self.verified]
        for job_id, robot, cost in assign(open_jobs, idle, self.bids):
            job = z.pool[job_id]
            z.assigned[job_id] = a = assignment(self.zone, self.term, tick, job_id, robot, job.cell,
                                                job.priority, cost)
            out.append(publish("DIRAC_ASSIGNMENTS", a))
        return out

    def _drop_unverified(self, z: ZoneState) -> None:
        """Inherited open jobs the controller never named again: done (or
        refused) as far as it knows. Should one not be, its next poll brings
        it back as a new job."""
        for j in sorted(z.pool):
            if j not in self.verified and j not in z.assigned:
                del z.pool[j]

    def committed(self, z: ZoneState) -> list[Output]:
        """The round committed: ack its new jobs, confirm its completions."""
        out = [self._ack(j, m.job_ack_t.ACCEPTED, "") for j in self.to_ack]
        out += [self._done(z, j, robot, cell) for j, robot, cell in self.confirm]
        self.to_ack, self.confirm = [], []
        return out

    # ----------------------------------------------------------- messages
    def _home(self, c: Cell) -> bool:
        return self.layout.owner(c) == self.zone

    def _ack(self, job_id: int, status: int, reason: str) -> Output:
        a = m.job_ack_t()
        a.job_id, a.zone, a.leader_id, a.term, a.status, a.reason = job_id, self.zone, self.me, self.term, status, reason
        return publish("DIRAC_JOB_ACK", a)

    def _done(self, z: ZoneState, job_id: int, robot: int, cell: Cell) -> Output:
        d = m.job_done_t()
        d.job_id, d.robot_id, d.zone, d.term = job_id, robot, self.zone, self.term
        d.tick, d.cell = z.done[job_id][1], cell
        return publish("DIRAC_JOB_DONE", d)
