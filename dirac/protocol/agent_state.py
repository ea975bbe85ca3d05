"""A robot's planning state on the wire: RobotState <-> agent_state_t.

Everything a zone's resolver reads of a member travels in the member's
``agent_state_t`` (the paper's db_update), so every member of the zone can
run the resolver on the agreed snapshot: cell, goal, priority order,
stuck counter, a committed route, and an eviction asked last round.
"""

from __future__ import annotations

from dirac_msgs import agent_state_t

from ..planning.state import NO_GOAL, Eviction, RobotState, inherited

NONE = -1


def to_message(
    s: RobotState,
    zone: int,
    tick: int,
    term: int,
    intent: int,
    zones: tuple[int, ...],
    job_id: int = NONE,
    committed_tick: int = NONE,
    status: int = agent_state_t.IDLE,
    incarnation: int = 0,
) -> agent_state_t:
    m = agent_state_t()
    m.robot_id, m.zone, m.term, m.tick = s.robot, zone, term, tick
    m.cell, m.intent, m.goal = s.cell, intent, s.goal
    m.job_id, m.job_priority, m.waiting, m.stuck, m.rank = job_id, s.job_priority, s.waiting, s.stuck, s.rank
    m.committed_tick, m.status, m.incarnation = committed_tick, status, incarnation
    m.n_zones, m.zones = len(zones), list(zones)
    m.n_route, m.route = len(s.route), list(s.route)
    ev = s.evict
    if ev is None:
        m.evict_cell = m.evict_job_priority = m.evict_waiting = m.evict_rank = m.evict_pusher = NONE
    else:  # the inherited key is (job, waiting, rank, -pusher, 0, -robot): see state.inherited
        m.evict_cell = ev.cell
        m.evict_job_priority, m.evict_waiting, m.evict_rank = ev.key[0], ev.key[1] - 1, ev.key[2]
        m.evict_pusher = -ev.key[3]
    m.n_bids, m.bid_jobs, m.bid_costs, m.reached_job = 0, [], [], NONE
    return m


def from_message(m: agent_state_t) -> RobotState:
    evict = None
    if m.evict_cell != NONE:
        root = (m.evict_job_priority, m.evict_waiting, m.evict_rank, -m.evict_pusher, 1, -m.evict_pusher)
        evict = Eviction(m.evict_cell, inherited(root, m.robot_id))
    return RobotState(
        m.robot_id, m.cell, m.goal if m.goal != NO_GOAL else NO_GOAL, m.job_priority,
        m.waiting, m.stuck, evict, tuple(m.route), m.rank,
    )
