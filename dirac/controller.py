"""The independent job controller (``dirac-jobs``), sans-I/O.

It knows the map, its zones and its job list, and nothing of the fleet's
state (DESIGN §1.4). It publishes each job (a cell plus a priority) on the
channel of the zone holding the cell (``DIRAC_Z4_JOBS``: its leader, and
the super-leader, hear it; not every leader of the fleet, which made a
job cost O(zones) deliveries) once its release time has come, and retransmits it every
``retransmit_ms`` until a leader holds it, so no job is lost. From the
leaders' replies it keeps, per job, the record that the §4 invariant is
checked against: assigned at most once, completed exactly once, or open.

* ``DIRAC_JOB_ACK``: ACCEPTED or DUPLICATE -> acknowledged; REFUSED_* ->
  refused, with the reason. Either stops retransmission. The first decisive
  answer stands; a later contradicting one is counted (``conflicting_ack``).
* ``DIRAC_ASSIGNMENTS``: who was assigned the job, when. A leader only
  assigns a job it holds, so an assignment also stops retransmission (the
  ACCEPTED ack may have been lost).
* ``DIRAC_JOB_DONE`` with ``term >= 0`` (confirmed by a leader): the
  completion. Repeats by the same robot are idempotent; a confirmation by
  another robot marks the job *duplicated* (a §4 violation). A done also
  stops retransmission.

Nothing here raises on what arrives: undecodable payloads are dropped and
counted in ``wire`` (a :class:`WireStats`); decodable messages that make no
sense (a job never published, an unknown status, an unconfirmed done, a
done at a cell that is not the job's) are counted in ``ignored`` by reason.

Time is whatever the caller passes as ``now`` (milliseconds); the caller
calls :meth:`JobController.on_timer` at :meth:`JobController.deadline`.
Iteration is in job-id order, so a run is deterministic.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import dirac_msgs as m
import numpy as np

from .protocol.io import Publish, publish
from .protocol.wire import WireStats, decode_counted, zone_channel
from .world.grid import Cell, Grid
from .world.zones import ZoneLayout

JOB_ACK = "DIRAC_JOB_ACK"
JOB_DONE = "DIRAC_JOB_DONE"
ASSIGNMENTS = "DIRAC_ASSIGNMENTS"

_INT32 = (-(2**31), 2**31 - 1)
_INT64_MAX = 2**63 - 1

_ACK_STATUS = {
    m.job_ack_t.ACCEPTED: "ACCEPTED",
    m.job_ack_t.DUPLICATE: "DUPLICATE",
    m.job_ack_t.REFUSED_OFF_MAP: "REFUSED_OFF_MAP",
    m.job_ack_t.REFUSED_OBSTACLE: "REFUSED_OBSTACLE",
}
_HELD = (m.job_ack_t.ACCEPTED, m.job_ack_t.DUPLICATE)


class JobError(ValueError):
    """A job off the map or on an obstacle; the message names the job and its cell."""


@dataclass(frozen=True)
class JobSpec:
    """A job: go to ``cell`` (``row * width + col``), published at ``release_ms``."""

    job_id: int
    cell: Cell
    priority: int = 0
    release_ms: float = 0.0


def check_job(grid: Grid, job: JobSpec) -> None:
    """Raise JobError if ``job``'s cell is off ``grid`` or on an obstacle,
    ValueError if a field does not fit its wire type."""
    if not 0 <= job.job_id <= _INT64_MAX:
        raise ValueError(f"job id {job.job_id} is not in 0..{_INT64_MAX}")
    if not _INT32[0] <= job.priority <= _INT32[1]:
        raise ValueError(f"job {job.job_id}: priority {job.priority} does not fit int32")
    if not math.isfinite(job.release_ms):
        raise ValueError(f"job {job.job_id}: release_ms must be finite, got {job.release_ms}")
    if not grid.on_map(job.cell):
        raise JobError(f"job {job.job_id}: cell {job.cell} is off the {grid.height}x{grid.width} map")
    if not grid.is_free(job.cell):
        row, col = grid.coord(job.cell)
        raise JobError(f"job {job.job_id}: cell {job.cell} (x={col}, y={row}) is on an obstacle")


class Assignment(NamedTuple):
    robot: int
    term: int
    tick: int


class Done(NamedTuple):
    robot: int
    tick: int
    ms: float  # when the controller received the confirmation


@dataclass(frozen=True)
class JobRecord:
    """What the controller knows of one job (a snapshot: changing it changes nothing)."""

    job: JobSpec
    published_ms: float | None = None  # first publication
    attempts: int = 0  # publications so far: 1 + retransmissions
    acked_ms: float | None = None  # first ACCEPTED / DUPLICATE
    refused: str | None = None  # "REFUSED_OBSTACLE: <leader's reason>"
    assigned_ms: float | None = None  # first assignment seen
    assignments: tuple[Assignment, ...] = ()  # every distinct (robot, term, tick), in arrival order
    done: Done | None = None  # the first confirmed completion
    duplicated: bool = False  # confirmed done by more than one robot

    @property
    def latency_ms(self) -> float | None:
        if self.done is None or self.published_ms is None:
            return None
        return self.done.ms - self.published_ms


@dataclass
class _State:
    job: JobSpec
    published_ms: float | None = None
    last_sent_ms: float = 0.0
    attempts: int = 0
    acked_ms: float | None = None
    refused: str | None = None
    assigned_ms: float | None = None
    assignments: list[Assignment] = field(default_factory=list)
    done: Done | None = None
    duplicated: bool = False

    @property
    def held(self) -> bool:
        """Nothing more to send: a leader holds it, refused it, or it is done."""
        return (
            self.acked_ms is not None
            or self.refused is not None
            or self.assigned_ms is not None
            or self.done is not None
        )

    def record(self) -> JobRecord:
        return JobRecord(
            job=self.job,
            published_ms=self.published_ms,
            attempts=self.attempts,
            acked_ms=self.acked_ms,
            refused=self.refused,
            assigned_ms=self.assigned_ms,
            assignments=tuple(self.assignments),
            done=self.done,
            duplicated=self.duplicated,
        )


START_TICK = 5  # the round jobs released at 0 ms enter at: past the elections and first rounds


def release_tick(release_ms: float, step_ms: float) -> int:
    """The round a job released at ``release_ms`` enters its zone's state at.
    The fleet's rounds follow its robots' steps and start after elections,
    so round START_TICK + release_ms / step_ms comes after the release:
    the job is at its leader by then, and its entry does not depend on timing."""
    return START_TICK + int(release_ms // step_ms)


class JobController:
    """Publishes jobs until a leader holds them and records their fate."""

    NODE = -1  # its node id on the network

    def __init__(self, grid: Grid, jobs: Sequence[JobSpec], retransmit_ms: float = 200.0,
                 poll_ms: float = 500.0, step_ms: float = 100.0, layout: ZoneLayout | None = None):
        """``layout``: the fleet's zones (the same as the robots'; None: one zone, the whole map)."""
        if not (math.isfinite(retransmit_ms) and retransmit_ms > 0):
            raise ValueError(f"retransmit_ms must be a positive number, got {retransmit_ms}")
        if not poll_ms > 0:  # math.inf: never poll
            raise ValueError(f"poll_ms must be a positive number, got {poll_ms}")
        self.grid = grid
        self.layout = layout if layout is not None else ZoneLayout(grid.height, grid.width, 1, 1, 1)
        if (self.layout.height, self.layout.width) != (grid.height, grid.width):
            raise ValueError(f"zones of a {self.layout.height}x{self.layout.width} map for a "
                             f"{grid.height}x{grid.width} map")
        self.retransmit_ms = float(retransmit_ms)
        self.step_ms = float(step_ms)
        # a held job not yet done is published again this often: its leader
        # answers with the completion if the confirmation was lost
        self.poll_ms = float(poll_ms)
        # every job's due time (_due) and a heap of them, stale entries
        # dropped as they surface: the deadline without a pass over all jobs
        self._due_of: dict[int, float | None] = {}
        self._dues: list[tuple[float, int]] = []
        self._settled: set[int] = set()  # jobs released and done or refused (for good)
        states: dict[int, _State] = {}
        for job in jobs:
            check_job(grid, job)
            if job.job_id in states:
                raise ValueError(f"duplicate job id {job.job_id}")
            states[job.job_id] = _State(job)
        self._jobs: dict[int, _State] = {i: states[i] for i in sorted(states)}
        for st in self._jobs.values():
            self._changed(st)
        self.wire = WireStats()
        self.ignored: dict[str, int] = {}

    # -- timers --------------------------------------------------------------

    def deadline(self) -> float | None:
        """When on_timer must next be called: the next release or retransmission
        (possibly already past); None when nothing is pending."""
        dues, due_of = self._dues, self._due_of
        while dues and due_of.get(dues[0][1]) != dues[0][0]:
            heapq.heappop(dues)
        return dues[0][0] if dues else None

    def _changed(self, s: _State) -> None:
        """``s`` may have changed: its due time and whether it is settled."""
        job_id, due = s.job.job_id, self._due(s)
        if job_id not in self._due_of or self._due_of[job_id] != due:
            self._due_of[job_id] = due
            if due is not None:
                heapq.heappush(self._dues, (due, job_id))
        if s.published_ms is not None and (s.done is not None or s.refused is not None):
            self._settled.add(job_id)

    def _due(self, s: _State) -> float | None:
        if s.published_ms is None:
            return s.job.release_ms
        if not s.held:
            return s.last_sent_ms + self.retransmit_ms
        if s.done is None and s.refused is None and math.isfinite(self.poll_ms):
            return s.last_sent_ms + self.poll_ms
        return None

    def on_timer(self, now: float) -> list[Publish]:
        """Publish every job whose release time has come (attempt 0) and
        retransmit every job not yet held whose last send is at least
        ``retransmit_ms`` old (attempt + 1), in job-id order."""
        out: list[Publish] = []
        for job_id in self._due_by(now):
            s = self._jobs[job_id]
            if s.published_ms is None:
                s.published_ms = now
            out.append(self._send(s, now))
            self._changed(s)
        return out

    def _due_by(self, now: float) -> list[int]:
        """The jobs due at or before ``now``, ascending, taken off the heap
        (``_changed`` keeps every job's due time there: no pass over all jobs,
        which cost a 10,000-robot fleet's 834 jobs 4 % of its run)."""
        dues, due_of, pop = self._dues, self._due_of, heapq.heappop
        due: set[int] = set()
        while dues and dues[0][0] <= now:
            t, job_id = pop(dues)
            if due_of.get(job_id) == t:  # (else stale: the job's due time moved since)
                due.add(job_id)
        return sorted(due)

    def _send(self, s: _State, now: float) -> Publish:
        msg = m.job_t()
        msg.job_id = s.job.job_id
        msg.cell = s.job.cell
        msg.priority = s.job.priority
        msg.attempt = s.attempts
        msg.held = m.job_t.ASSIGNED if s.assignments else m.job_t.ACCEPTED if s.held else m.job_t.NEW
        msg.release_tick = release_tick(s.job.release_ms, self.step_ms)
        s.attempts += 1
        s.last_sent_ms = now
        return publish(self.channel(s.job.cell), msg)

    def channel(self, cell: Cell) -> str:
        """The jobs channel of the zone holding ``cell`` (off the map: zone 0's, whose leader refuses it)."""
        return zone_channel(self.layout.owner(cell) if self.grid.on_map(cell) else 0, "JOBS")

    # -- messages ------------------------------------------------------------

    def handle(self, channel: str, data: bytes, now: float) -> list[Publish]:
        """Take one message; the controller never answers, so the list is empty."""
        if channel == JOB_ACK:
            handler = self._on_ack
        elif channel == ASSIGNMENTS:
            handler = self._on_assignment
        elif channel == JOB_DONE:
            handler = self._on_done
        else:
            return []  # not ours (including our own jobs, looped back)
        msg = decode_counted(channel, data, self.wire)
        if msg is not None:
            handler(msg, now)
            s = self._jobs.get(msg.job_id)  # (the one job a message can change)
            if s is not None:
                self._changed(s)
        return []

    def _count(self, reason: str) -> None:
        self.ignored[reason] = self.ignored.get(reason, 0) + 1

    def _published(self, job_id: int, what: str) -> _State | None:
        s = self._jobs.get(job_id)
        if s is None or s.published_ms is None:
            self._count(f"unknown_{what}")
            return None
        return s

    def _on_ack(self, msg: m.job_ack_t, now: float) -> None:
        status = _ACK_STATUS.get(msg.status)
        if status is None:
            self._count("bad_status")
            return
        s = self._published(msg.job_id, "ack")
        if s is None:
            return
        if msg.status in _HELD:
            if s.refused is not None:
                self._count("conflicting_ack")
            elif s.acked_ms is None:
                s.acked_ms = now
        else:
            if s.acked_ms is not None:
                self._count("conflicting_ack")
            elif s.refused is None:
                s.refused = f"{status}: {msg.reason}" if msg.reason else status

    def _on_assignment(self, msg: m.job_assignment_t, now: float) -> None:
        s = self._published(msg.job_id, "assignment")
        if s is None:
            return
        if msg.cell != s.job.cell:
            self._count("assignment_wrong_cell")
            return
        a = Assignment(msg.robot_id, msg.term, msg.tick)
        if a not in s.assignments:
            s.assignments.append(a)
        if s.assigned_ms is None:
            s.assigned_ms = now

    def _on_done(self, msg: m.job_done_t, now: float) -> None:
        if msg.term < 0:
            self._count("unconfirmed_done")  # a robot's own report, not a leader's
            return
        s = self._published(msg.job_id, "done")
        if s is None:
            return
        if msg.cell != s.job.cell:
            self._count("done_wrong_cell")
            return
        if s.done is None:
            s.done = Done(msg.robot_id, msg.tick, now)
        elif s.done.robot != msg.robot_id:
            s.duplicated = True

    # -- results -------------------------------------------------------------

    @property
    def unknown_done(self) -> int:
        """Confirmed dones for a job this controller never published."""
        return self.ignored.get("unknown_done", 0)

    def records(self) -> dict[int, JobRecord]:
        """Per job id (ascending), a snapshot of its record."""
        return {i: s.record() for i, s in self._jobs.items()}

    def summary(self) -> dict:
        states = list(self._jobs.values())
        published = [s for s in states if s.published_ms is not None]
        latencies = [s.done.ms - s.published_ms for s in published if s.done is not None]
        return {
            "jobs_total": len(states),
            "jobs_published": len(published),
            "jobs_acked": sum(s.acked_ms is not None for s in states),
            "jobs_refused": sum(s.refused is not None for s in states),
            "jobs_assigned": sum(s.assigned_ms is not None for s in states),
            "jobs_done": len(latencies),
            "jobs_duplicated": sum(s.duplicated for s in states),
            # open: published, neither done nor refused (a refused job never will be)
            "jobs_open": sum(s.done is None and s.refused is None for s in published),
            "retransmissions": sum(max(0, s.attempts - 1) for s in states),
            "unknown_done": self.unknown_done,
            "wire_dropped": self.wire.dropped_total,
            "latency_mean_ms": float(np.mean(latencies)) if latencies else None,
            "latency_p95_ms": float(np.percentile(latencies, 95)) if latencies else None,
        }

    def done(self) -> bool:
        """Every job released, and each is done or refused (neither is ever undone)."""
        return len(self._settled) == len(self._jobs)

    def makespan(self) -> int:
        """The tick of the last job done (0: none)."""
        return max((s.done.tick for s in self._jobs.values() if s.done is not None), default=0)
