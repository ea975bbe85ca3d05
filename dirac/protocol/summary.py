"""The summary a zone leader sends the super-leader (``DIRAC_ZONE_SUMMARY``):
its population, idle robots and open jobs (for balancing), the robots it
heard lately (the super-leader's majority) and its best leader candidate."""

from __future__ import annotations

from typing import TYPE_CHECKING

import dirac_msgs as m

from .leader_members import RECOVER

if TYPE_CHECKING:
    from .leader import ZoneLeader


def zone_summary(ldr: "ZoneLeader", now: float, undecided: bool) -> m.zone_summary_t:
    """``undecided``: the leader holds states of a round it has not decided
    yet (waiting for a lease, say); their robots count too. The balancing
    counts are the latest epoch's (``ldr.epoch_counts``), in every summary:
    one lost does not lose the epoch."""
    s = m.zone_summary_t()
    s.zone, s.leader_id, s.term, s.tick = ldr.zone, ldr.me, ldr.term, ldr.tick
    if ldr.phase == RECOVER:  # its recovery tick is what it knows; it starts past its floor
        s.tick = max(ldr.tick, ldr.floor + 1, ldr.raised + 1)
        if ldr.floorless:  # it knows nothing: the super-leader must not take its stale
            s.tick = -1    # snapshot's round for the zone's (sweep seed 7807: round 49 run twice)
    members = {st.robot_id: st for st in ldr.snapshot.states} \
        if ldr.snapshot is not None and ldr.snapshot.zone == ldr.zone else {}
    if undecided:
        members.update(ldr.states)
    home = [members[r] for r in sorted(members) if ldr.layout.owner(members[r].cell) == ldr.zone]
    s.population = len(home)
    # robots standing in the zone that it heard lately, listed in its rounds
    # or not (one always a tick ahead through its other zone is never listed):
    # a leader cut off must not vouch for robots it lost
    s.home_robots = sorted(r for r, t in ldr.last_heard.items() if now - t <= ldr.cfg.confidence_ms
                           and r in ldr.last_cell and ldr.layout.owner(ldr.last_cell[r]) == ldr.zone)
    s.n_home = len(s.home_robots)
    s.epoch, idle, s.open_jobs, s.assigned_jobs, s.migrating = ldr.epoch_counts
    s.idle, s.idle_robots, s.n_idle = len(idle), list(idle), len(idle)
    zone = ldr.layout.zones[ldr.zone]
    best = min(((zone.centroid_dist4(*ldr.grid.coord(st.cell)), st.robot_id) for st in home), default=None)
    s.candidate_id, s.candidate_dist4 = (best[1], best[0]) if best else (-1, -1)
    s.leader_dist4 = zone.centroid_dist4(*ldr.grid.coord(ldr.my_cell()))
    s.stamp = int(now)
    return s


NO_EPOCH = (-1, (), 0, 0, 0)


def epoch_counts(ldr: "ZoneLeader") -> tuple[int, tuple[int, ...], int, int, int]:
    """(epoch, idle home members, open jobs, assigned jobs, migrating) as the
    round just committed left them: what the super-leader balances on."""
    z = ldr.state
    members = {st.robot_id: st for st in ldr.snapshot.states} \
        if ldr.snapshot is not None and ldr.snapshot.zone == ldr.zone else {}
    busy = {a.robot_id for a in z.assigned.values()}
    idle = tuple(sorted(r for r, st in members.items() if ldr.layout.owner(st.cell) == ldr.zone
                        and st.status == m.agent_state_t.IDLE and r not in busy))
    open_jobs = sum(1 for j in z.pool if j not in z.assigned)
    return (ldr.tick, idle, open_jobs, sum(1 for j in z.assigned if j >= 0), sum(1 for j in z.assigned if j < 0))
