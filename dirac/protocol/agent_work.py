"""What a robot works at: the job or migration mandate its zones assigned it.

A robot takes the highest assignment its zone lists for it (jobs before
migrations), drops it when the zone that owns its goal stops listing it
(done, or taken while it was away), and keeps count of its progress toward
the goal (``best``, ``stuck``, ``waiting``: what its priority in the
resolver grows with). Mixed into ``Agent``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import dirac_msgs as m

from ..planning.state import NO_GOAL, Eviction
from ..world.grid import Cell

if TYPE_CHECKING:
    from .agent import Agent

S = m.agent_state_t
NO_HOLDER = -1  # (zone_state.NO_HOLDER) a job a zone holds for nobody: a lost state may have it
COMPLETED_KEPT = 32  # confirmed jobs a robot remembers, to report again to a zone that lost them


class Work:
    """``Agent``'s job and migration bookkeeping."""

    def _bookkeep(self: Agent, moved: bool, ev: Eviction | None, route: tuple[Cell, ...]) -> None:
        if self.goal == NO_GOAL:
            self.stuck = 0
        else:
            d = self.planner.distance(self.goal, self.cell)
            if d < self.best:
                self.best, self.stuck = d, 0
            else:
                self.stuck += 1
        # an idle robot is where it wants to be: it never outranks one with work to do
        self.waiting = 0 if self.cell == self.goal or self.goal == NO_GOAL else self.waiting + 1
        self.evict = ev if not moved else None
        if route:
            route = route[1:] if route[0] == self.cell else ()
        self.route = route
        if self.status == S.ON_JOB and self.cell == self.goal and self.reporting is None:
            self.reporting = self.job_id
        if self.status == S.MIGRATING and self.layout.owner(self.cell) == self.layout.owner(self.goal):
            self.finished.add(self.job_id)
            self._idle()

    def _completed(self: Agent, job: int, zone: int) -> None:
        self.completed[job] = zone
        if len(self.completed) > COMPLETED_KEPT:
            del self.completed[next(iter(self.completed))]

    def _recheck(self: Agent, s: m.zone_snapshot_t) -> None:
        """A zone whose state was lost since (its leader cut off with it, say)
        holds a job we completed for nobody: we report it done again, or it
        would be given out and done twice."""
        if s.zone in self.rereport and self.rereport[s.zone] in s.done_jobs:
            del self.rereport[s.zone]
        for a in s.assignments:
            if a.robot_id == NO_HOLDER and self.completed.get(a.job_id) == s.zone:
                self.rereport[s.zone] = a.job_id

    def _idle(self: Agent) -> None:
        self.goal, self.job_id, self.job_priority, self.status = NO_GOAL, -1, 0, S.IDLE
        self.reporting, self.best, self.waiting, self.route = None, 1 << 30, 0, ()

    def _take_assignments(self: Agent, snaps: list[m.zone_snapshot_t]) -> None:
        for s in snaps:
            self._recheck(s)
            mine = [a for a in s.assignments if a.robot_id == self.robot]
            if self.job_id >= 0 and self.layout.owner(self.goal) == s.zone:
                held = any(a.job_id == self.job_id for a in mine)
                if not held:  # confirmed done, or taken from us while we were away
                    if self.job_id in s.done_jobs:
                        self.stats["jobs"] += 1
                        self._completed(self.job_id, s.zone)
                    self._idle()
            if self.status != S.IDLE:
                continue
            for a in sorted(mine, key=lambda a: a.job_id, reverse=True):  # jobs before migrations
                if a.job_id in s.done_jobs or a.job_id in self.finished:
                    continue
                self.goal, self.job_id, self.job_priority = a.cell, a.job_id, a.priority
                self.status = S.ON_JOB if a.job_id >= 0 else S.MIGRATING
                self.best, self.waiting, self.route = 1 << 30, 0, ()
                if self.cell == self.goal and a.job_id >= 0:
                    self.reporting = a.job_id
                break
