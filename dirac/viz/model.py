"""The fleet as a viewer sees it, from the LCM traffic alone: pure functions
and a small state machine (messages in, a JSON-able picture out), shared by
``dirac viz`` (live and replay) and ``dirac render``.

What each message tells (the newest word wins):

* a robot's cell, intent, goal, job and status: its ``agent_state_t``
  (DB_UPDATE), its ``tick_ack_t`` (the cell after the step) and, in a launched
  run, the world's ``hal_feedback_t`` (ground truth);
* a zone's leader, term and tick: ``tick_t`` (GLOBAL_TICK) and the
  super-leader's ``leader_assignment_t``; dead robots: the members a zone's
  latest snapshot declares dead (and a robot reporting FAULTY);
* the super-leader: its heartbeat (role SUPER_LEADER) and its assignments;
* jobs: published (``job_t``: open), assigned (``job_assignment_t``, or a
  snapshot's assignments), done (``job_done_t`` confirmed by a leader, or a
  snapshot's done list); migration mandates: ``migration_mandate_t``.

Robot rows are ``[id, cell, intent, status, zone, job, goal]`` (``zone``: the
owner of its cell; ``status`` one of STATUS), zone rows ``[zone, leader, term,
tick, robots, open jobs, assigned jobs, ticks/s]``, job rows ``[job, cell,
state, robot]`` (state 0 open, 1 assigned, 2 done), mandate rows ``[from, to,
count, tick]``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable

import dirac_msgs as m

from ..protocol.wire import DecodeError, decode, parse_channel
from ..world.zones import ZoneLayout
from .log import Event

STATUS = ("idle", "on job", "migrating", "parked", "faulty", "dead")
DEAD = 5
OPEN, ASSIGNED, DONE = 0, 1, 2
RATE_WINDOW_MS = 2000.0  # ticks/s counted over this much log time
MANDATE_SHOWN = 20  # ticks a mandate stays drawn after the round that carries it out
HAL_FEEDBACK = "DIRAC_HAL_FB_"  # hal/sim.py's channels
HAL_COMMANDS = "DIRAC_HAL_CMD"

Row = list


@dataclass
class FleetModel:
    layout: ZoneLayout
    robots: dict[int, Row] = field(default_factory=dict)
    zones: dict[int, Row] = field(default_factory=dict)
    jobs: dict[int, Row] = field(default_factory=dict)
    mandates: dict[int, Row] = field(default_factory=dict)  # mandate id -> row
    super_leader: list = field(default_factory=lambda: [-1, -1])  # [robot, term]
    declared: dict[int, frozenset[int]] = field(default_factory=dict)  # zone -> declared dead in its latest snapshot
    zone_ticks: dict[int, list[tuple[float, int]]] = field(default_factory=dict)  # zone -> [(t_ms, tick)] recent
    shown: dict[tuple[str, int], Row] = field(default_factory=dict)  # the rows last pictured (shared, never mutated)
    # robot -> the round its cell is from (k: at the start of round k, k + 0.5:
    # after its step): a late or re-sent state does not move a robot back
    placed: dict[int, float] = field(default_factory=dict)
    max_tick: int = -1
    t_ms: float = 0.0
    messages: int = 0
    undecodable: int = 0  # payloads on a DiRAC channel that did not decode
    foreign: int = 0  # events on channels that are not DiRAC's

    def apply(self, ev: Event) -> None:
        """One event of the traffic (any channel; what is not DiRAC's is counted and skipped)."""
        self.t_ms = max(self.t_ms, ev.t_ms)
        self.messages += 1
        if ev.channel.startswith(HAL_FEEDBACK):
            self._hal_feedback(ev.data)
            return
        if ev.channel == HAL_COMMANDS:
            return  # the feedback says where the robot went
        try:
            zone, topic = parse_channel(ev.channel)
        except KeyError:
            self.foreign += 1
            return
        handler = _HANDLERS.get(topic)
        if handler is None:
            return
        try:
            msg = decode(ev.channel, ev.data)
        except DecodeError:
            self.undecodable += 1
            return
        handler(self, msg)

    # -- robots ------------------------------------------------------------
    def _robot(self, rid: int) -> Row:
        row = self.robots.get(rid)
        if row is None:
            row = self.robots[rid] = [rid, -1, -1, 0, -1, -1, -1]
        return row

    def _at(self, row: Row, cell: int, when: float) -> None:
        if 0 <= cell < self.layout.height * self.layout.width and when >= self.placed.get(row[0], -1.0):
            self.placed[row[0]] = when
            row[1] = cell
            row[4] = self.layout.owner(cell)

    def _state(self, s) -> None:
        row = self._robot(s.robot_id)
        self._at(row, s.cell, float(s.tick))
        row[2] = s.intent
        if row[3] != DEAD:
            row[3] = s.status if 0 <= s.status < DEAD else 0
        row[5], row[6] = s.job_id, s.goal
        if s.job_id >= 0:
            self._job_assigned(s.job_id, s.robot_id, None)

    def _tick_ack(self, a) -> None:
        self._at(self._robot(a.robot_id), a.cell, a.tick + 0.5)
        self._tick(a.tick)

    def _hal_feedback(self, data: bytes) -> None:
        try:
            fb = m.hal_feedback_t.decode(data)
        except Exception:  # lcm raises ValueError or struct.error on garbage
            self.undecodable += 1
            return
        row = self._robot(fb.robot_id)
        # the world's word: where the robot is now, whatever the rounds said
        self._at(row, fb.cell, max(fb.tick + 0.5, self.placed.get(fb.robot_id, -1.0)))
        if fb.status == m.hal_feedback_t.FAULT:
            row[3] = m.agent_state_t.FAULTY

    # -- zones -------------------------------------------------------------
    def _zone(self, z: int) -> Row:
        row = self.zones.get(z)
        if row is None:
            row = self.zones[z] = [z, -1, -1, -1, 0, 0, 0, 0.0]
        return row

    def _tick(self, tick: int) -> None:
        self.max_tick = max(self.max_tick, tick)

    def _global_tick(self, t) -> None:
        row = self._zone(t.zone)
        if t.term >= row[2]:
            row[1], row[2] = t.leader_id, t.term
        if t.tick > row[3]:
            row[3] = t.tick
            hist = self.zone_ticks.setdefault(t.zone, [])
            hist.append((self.t_ms, t.tick))
            while hist and hist[0][0] < self.t_ms - RATE_WINDOW_MS:
                hist.pop(0)
        self._tick(t.tick)

    def _leader(self, a) -> None:
        row = self._zone(a.zone)
        if a.leader_term >= row[2]:
            row[1], row[2] = a.leader_id, a.leader_term
        if a.super_term >= self.super_leader[1]:
            self.super_leader = [a.super_leader_id, a.super_term]

    def _super_heartbeat(self, h) -> None:
        if h.role == m.heartbeat_t.SUPER_LEADER and h.term >= self.super_leader[1]:
            self.super_leader = [h.robot_id, h.term]

    def _snapshot(self, s) -> None:
        row = self._zone(s.zone)
        if s.tick < row[3] - 1 and s.term <= row[2]:
            return  # an old round's snapshot re-sent
        if s.term >= row[2]:
            row[1], row[2] = s.leader_id, s.term
        for st in s.states:
            self._state(st)
        for j in s.jobs:
            self._job_published(j.job_id, j.cell)
        for a in s.assignments:
            self._job_assigned(a.job_id, a.robot_id, a.cell)
        for job, robot in zip(s.done_jobs, s.done_robots):
            self._job_done(job, robot, None)
        old = self.declared.get(s.zone, frozenset())
        new = frozenset(s.declared)
        self.declared[s.zone] = new
        for r in new - old:
            self._robot(r)[3] = DEAD
        for r in old - new:  # back (a restart): its next state says what it does
            if self._robot(r)[3] == DEAD and not any(r in d for d in self.declared.values()):
                self.robots[r][3] = 0
        self._tick(s.tick)

    def _summary(self, s) -> None:
        row = self._zone(s.zone)
        if s.term >= row[2]:
            row[1], row[2] = s.leader_id, s.term

    # -- jobs and mandates -------------------------------------------------
    # Negative job ids are a mandate's migrations (zone_jobs.py): the robot's
    # status says it migrates; they are not the controller's jobs.
    def _job_published(self, job: int, cell: int) -> None:
        if job >= 0 and job not in self.jobs:
            self.jobs[job] = [job, cell, OPEN, -1]

    def _job_assigned(self, job: int, robot: int, cell: int | None) -> None:
        if job < 0:
            return
        row = self.jobs.get(job)
        if row is None:
            row = self.jobs[job] = [job, -1 if cell is None else cell, ASSIGNED, robot]
        if row[2] != DONE:
            row[2], row[3] = ASSIGNED, robot
        if cell is not None and row[1] < 0:
            row[1] = cell

    def _job_done(self, job: int, robot: int, cell: int | None) -> None:
        if job < 0:
            return
        row = self.jobs.get(job)
        if row is None:
            row = self.jobs[job] = [job, -1 if cell is None else cell, DONE, robot]
        row[2], row[3] = DONE, robot
        if cell is not None and row[1] < 0:
            row[1] = cell

    def _jobs_msg(self, j) -> None:
        self._job_published(j.job_id, j.cell)

    def _assignment(self, a) -> None:
        self._job_assigned(a.job_id, a.robot_id, a.cell)

    def _done(self, d) -> None:
        if d.term >= 0:  # confirmed by a leader (-1: the robot's own report)
            self._job_done(d.job_id, d.robot_id, d.cell)

    def _mandate(self, md) -> None:
        self.mandates[md.mandate_id] = [md.from_zone, md.to_zone, md.count, md.tick]

    # -- the picture -------------------------------------------------------
    def picture(self) -> dict:
        """The whole state now, JSON-able, rows sorted by id (see the module docstring)."""
        counts = [0] * len(self.layout)
        for r in self.robots.values():
            if r[4] >= 0 and r[3] != DEAD:
                counts[r[4]] += 1
        open_, assigned = [0] * len(self.layout), [0] * len(self.layout)
        for j in self.jobs.values():
            if 0 <= j[1] < self.layout.height * self.layout.width and j[2] != DONE:
                (open_ if j[2] == OPEN else assigned)[self.layout.owner(j[1])] += 1
        zones = []
        for z in range(len(self.layout)):
            row = list(self.zones.get(z, [z, -1, -1, -1, 0, 0, 0, 0.0]))
            row[4], row[5], row[6] = counts[z], open_[z], assigned[z]
            row[7] = round(_rate(self.zone_ticks.get(z, [])), 2)
            zones.append(row)
        shown = [row for _, row in sorted(self.mandates.items())
                 if self.zones.get(row[0], [0, 0, 0, -1])[3] <= row[3] + MANDATE_SHOWN]
        return {"t": round(self.t_ms, 1), "tick": self.max_tick, "super": list(self.super_leader),
                "robots": [self._shown("r", self.robots[r]) for r in sorted(self.robots)],
                "zones": zones, "jobs": [self._shown("j", self.jobs[j]) for j in sorted(self.jobs)],
                "mandates": [list(r) for r in shown],
                "counts": {"messages": self.messages, "undecodable": self.undecodable, "foreign": self.foreign}}


    def _shown(self, kind: str, row: Row) -> Row:
        """A copy of ``row``, the same object as in the last picture when it did
        not change: a long replay's frames share their unchanged rows."""
        key = (kind, row[0])
        last = self.shown.get(key)
        if last != row:
            last = self.shown[key] = list(row)
        return last


def _rate(hist: list[tuple[float, int]]) -> float:
    if len(hist) < 2 or hist[-1][0] <= hist[0][0]:
        return 0.0
    return (hist[-1][1] - hist[0][1]) * 1000.0 / (hist[-1][0] - hist[0][0])


_HANDLERS = {
    "DB_UPDATE": FleetModel._state,
    "TICK_ACK": FleetModel._tick_ack,
    "GLOBAL_TICK": FleetModel._global_tick,
    "SNAPSHOT": FleetModel._snapshot,
    "MANDATE": FleetModel._mandate,
    "LEADER": FleetModel._leader,
    "DIRAC_SUPER_HEARTBEAT": FleetModel._super_heartbeat,
    "DIRAC_ZONE_SUMMARY": FleetModel._summary,
    "JOBS": FleetModel._jobs_msg,
    "DIRAC_ASSIGNMENTS": FleetModel._assignment,
    "DIRAC_JOB_DONE": FleetModel._done,
}


def frames(events: Iterable[Event], layout: ZoneLayout, step_ms: float = 100.0) -> list[dict]:
    """The run as pictures, one per ``step_ms`` of log time in which anything
    came (each the state after that span's events), numbered from 0."""
    model = FleetModel(layout)
    out: list[dict] = []
    end = None
    for ev in events:
        if end is not None and ev.t_ms >= end:
            out.append(_numbered(model.picture(), len(out)))
            end = None
        if end is None:
            end = (ev.t_ms // step_ms + 1) * step_ms
        model.apply(ev)
    if end is not None:
        out.append(_numbered(model.picture(), len(out)))
    return out


def _numbered(pic: dict, i: int) -> dict:
    pic["i"] = i
    return pic


def delta(prev: dict, cur: dict) -> dict:
    """What changed from ``prev`` to ``cur``: the rows of robots and jobs that
    differ (whole lists of zones and mandates: a few rows)."""
    old_r = {r[0]: r for r in prev["robots"]}
    old_j = {j[0]: j for j in prev["jobs"]}
    return {"i": cur.get("i"), "t": cur["t"], "tick": cur["tick"], "super": cur["super"],
            "robots": [r for r in cur["robots"] if old_r.get(r[0]) != r],
            "jobs": [j for j in cur["jobs"] if old_j.get(j[0]) != j],
            "zones": cur["zones"], "mandates": cur["mandates"], "counts": cur["counts"]}
