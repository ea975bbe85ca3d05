"""The agent, driven by hand (dirac/protocol/agent.py): one move per tick,
acks, stale leaders ignored, jobs taken and reported, restart resync."""
import dirac_msgs as m
import numpy as np
import pytest

from dirac.protocol import snapshot as snap
from dirac.protocol.agent import Agent
from dirac.protocol.config import ProtocolConfig
from dirac.protocol.io import Move, Persist, Publish
from dirac.protocol.jobs import path_cost
from dirac.protocol.planner import ZonePlanner
from dirac.protocol.wire import decode
from dirac.world.distance import Distances
from dirac.world.grid import Grid
from dirac.world.zones import ZoneLayout

GRID = Grid(np.ones((6, 8), dtype=bool))
LAYOUT = ZoneLayout(6, 8, 1, 2, 1)
CFG = ProtocolConfig()
PLANNER = ZonePlanner(GRID, LAYOUT)
COST = path_cost(Distances(GRID))
T = 3


def agent(cell=9, robot=1, leaders=None, incarnation=0):
    return Agent(robot, cell, GRID, LAYOUT, CFG, PLANNER, COST, leaders or {0: (0, T), 1: (8, T)},
                 incarnation=incarnation)


def pub(outputs, topic):
    return [decode(o.channel, o.data) for o in outputs if isinstance(o, Publish) and o.channel.endswith(topic)]


def tick(k, zone=0, leader=0, term=T, members=(1,)):
    t = m.tick_t()
    t.zone, t.leader_id, t.term, t.tick, t.members, t.n_members = zone, leader, term, k, list(members), len(members)
    return t


def snapshot_of(states, k, zone=0, leader=0, assignments=()):
    return snap.build(zone, leader, T, k, states, [], assignments, [], [], [])


def test_one_move_per_tick_acked_with_the_snapshot_digest():
    a = agent()
    (st,) = pub(a.on_tick(tick(0), 0.0), "DB_UPDATE")
    assert (st.robot_id, st.tick, st.cell, st.committed_tick) == (1, 0, 9, -1)
    sn = snapshot_of([st], 0)
    out = a.on_snapshot(sn, 2.0)
    moves = [o for o in out if isinstance(o, Move)]
    assert pub(out, "STATE_ACK")[0].digest == sn.digest and moves == [Move(1, 0, 9)]
    assert [o for o in a.on_snapshot(sn, 3.0) if isinstance(o, Move)] == []  # a copy: no second move
    (ack,) = pub(a.on_move_done(0, 9, True, 5.0), "TICK_ACK")
    assert (ack.tick, ack.digest, ack.cell, ack.result) == (0, sn.digest, 9, m.tick_ack_t.WAITED)
    assert a.committed == 0
    (again,) = pub(a.on_snapshot(sn, 6.0), "TICK_ACK")  # retransmitted snapshot: the ack again
    assert again.encode() == ack.encode()


def test_messages_from_a_stale_or_unknown_leader_are_dropped():
    a = agent()
    assert a.on_tick(tick(0, term=T - 1), 0.0) == [] and a.on_tick(tick(0, leader=5), 0.0) == []
    assert a.stats["stale"] == 2
    (st,) = pub(a.on_tick(tick(0), 0.0), "DB_UPDATE")
    forged = snapshot_of([st], 0)
    forged.digest = bytes(32)
    assert a.on_snapshot(forged, 1.0) == []  # a digest that does not match its content


def test_waits_for_every_zone_it_belongs_to_then_acts_without_a_late_one():
    a = agent(cell=GRID.cell(2, 3))  # column 3: zones 0 and 1
    assert a.memberships() == (0, 1)
    (st,) = pub(a.on_tick(tick(0), 0.0), "DB_UPDATE")
    out = a.on_snapshot(snapshot_of([st], 0), 2.0)
    assert not any(isinstance(o, Move) for o in out)  # zone 1's tick may still come
    # zone 1 never heard from: quiet, waited for only tick_wait_quiet_ms
    assert not any(isinstance(o, Move) for o in a.on_timer(CFG.tick_wait_quiet_ms - 1))
    assert any(isinstance(o, Move) for o in a.on_timer(CFG.tick_wait_quiet_ms))
    late = a.on_tick(tick(0, zone=1, leader=8), CFG.tick_wait_quiet_ms + 1)
    assert not any(isinstance(o, Move) for o in late)


@pytest.mark.parametrize("tick_comes", [True, False])
def test_waits_for_a_zone_heard_lately_until_it_has_gone_quiet(tick_comes):
    """Zone 1's tick comes first; zone 0 was heard lately (its leader is
    alive): its tick is waited for, however late (so timing changes no
    decision), until zone 0 has been quiet for leader_timeout_ms / 2."""
    a = agent(cell=GRID.cell(2, 3))  # zones 0 and 1
    a.on_tick(tick(0, zone=0), 0.0)  # round 0: it answers both zones
    a.on_tick(tick(0, zone=1, leader=8), 0.0)
    out = a.on_snapshot(snapshot_of([a._state(0, 0, T)], 0), 1.0)
    out += a.on_snapshot(snapshot_of([a._state(1, 0, T)], 0, zone=1, leader=8), 1.0)
    (mv,) = [o for o in out if isinstance(o, Move)]
    a.on_move_done(0, mv.cell, True, 5.0)
    t0 = 100.0  # round 1: zone 1 first
    (st,) = pub(a.on_tick(tick(1, zone=1, leader=8), t0), "DB_UPDATE")
    a.on_snapshot(snapshot_of([st], 1, zone=1, leader=8), t0 + 2)
    quiet_at = a.heard[0] + CFG.leader_timeout_ms / 2  # zone 0 last heard in round 0
    assert not any(isinstance(o, Move) for o in a.on_timer(t0 + CFG.tick_wait_quiet_ms))
    if tick_comes:  # answered, and planned there too
        out = a.on_tick(tick(1, zone=0), quiet_at - 1)
        assert pub(out, "DB_UPDATE") and not any(isinstance(o, Move) for o in out)
    else:  # it waits no longer than that
        assert a.next_deadline() <= quiet_at
        assert not any(isinstance(o, Move) for o in a.on_timer(quiet_at - 1))
        assert any(isinstance(o, Move) for o in a.on_timer(quiet_at))


def test_a_tick_of_a_zone_left_that_still_lists_us_is_told_where_we_are():
    """Zone 0's leader (recovering, or expecting us) ticks with us listed; we
    stand in zone 1 only: our state, from outside zone 0, ends its wait. A
    tick that does not list us, or from a leader not zone 0's, is not answered."""
    a = agent(cell=GRID.cell(2, 6))  # column 6: zone 1 only
    assert a.memberships() == (1,)
    (st,) = pub(a.on_tick(tick(4, zone=0, members=(1, 2)), 10.0), "DB_UPDATE")
    assert (st.zone, st.robot_id, st.tick, st.term, st.cell) == (0, 1, 4, T, GRID.cell(2, 6))
    assert not LAYOUT.in_band(0, st.cell)
    assert a.on_tick(tick(4, zone=0, members=(2,)), 11.0) == []
    assert a.on_tick(tick(4, zone=0, leader=5, members=(1,)), 12.0) == []
    assert a.sent == set() and a.first_tick_at is None  # no round of ours begun


def test_a_recovery_tick_is_answered_with_the_freshest_snapshot_to_the_leader_alone():
    """A new leader asks at a round we hold a snapshot of: our state and that
    snapshot go to it on RECOVER_STATE, which only a leader hears, not on
    RESYNC, which every member hears (a zone's members would otherwise get
    one another's snapshots, each retransmission)."""
    a = agent()
    (st,) = pub(a.on_tick(tick(0), 0.0), "DB_UPDATE")
    sn = snapshot_of([st], 0)
    a.on_snapshot(sn, 1.0)
    a.on_move_done(0, 9, True, 2.0)
    a.leaders[0] = (4, T + 1)  # a new leader, recovering at round 0
    out = a.on_tick(tick(0, leader=4, term=T + 1), 10.0)
    assert [o.channel for o in out] == ["DIRAC_Z0_DB_UPDATE", "DIRAC_Z0_RECOVER_STATE"]
    (r,) = pub(out, "RECOVER_STATE")
    assert (r.robot_id, r.leader_id, r.term, r.tick, r.handover) == (1, 4, T + 1, 0, 0)
    assert r.snapshot.encode() == sn.encode()
    assert pub(a.on_tick(tick(1, leader=4, term=T + 1), 11.0), "RECOVER_STATE") == []  # a round past ours


def test_a_resent_recovery_tick_is_answered_when_it_asks_or_with_news():
    """The leader lists whom it lacks (leader_recovery._unheard): a re-sent
    tick that does not list us gets nothing we said already, one that lists
    us or a change (a newer snapshot, another state) gets it all again."""
    a = agent()
    (st,) = pub(a.on_tick(tick(0), 0.0), "DB_UPDATE")
    sn = snapshot_of([st], 0)
    a.on_snapshot(sn, 1.0)
    a.on_move_done(0, 9, True, 2.0)
    a.leaders[0] = (4, T + 1)
    asked = tick(0, leader=4, term=T + 1, members=(1, 2))
    not_us = tick(0, leader=4, term=T + 1, members=(2,))
    assert len(a.on_tick(asked, 10.0)) == 2  # the state and the snapshot
    assert a.on_tick(not_us, 20.0) == []  # heard: nothing new
    assert len(a.on_tick(asked, 30.0)) == 2  # asked again (a copy was lost)
    a.latest[0] = snapshot_of([st], 1)  # a fresher snapshot since (a late copy)
    (r,) = pub(a.on_tick(not_us, 40.0), "RECOVER_STATE")
    assert r.snapshot.tick == 1
    assert a.on_tick(not_us, 50.0) == []


def test_a_silent_home_zone_is_waited_for_no_longer_than_another():
    a = agent(cell=GRID.cell(2, 3))
    t0 = CFG.leader_timeout_ms + 1  # zone 0 never heard
    (st,) = pub(a.on_tick(tick(0, zone=1, leader=8), t0), "DB_UPDATE")
    a.on_snapshot(snapshot_of([st], 0, zone=1, leader=8), t0 + 2)
    assert any(isinstance(o, Move) for o in a.on_timer(t0 + CFG.tick_wait_quiet_ms))


def test_rounds_it_missed_count_as_waits():
    """Waited through; counted as timing's doing only if a zone listed it in
    the round it was in (that zone waits for it): a robot first heard of at
    the fleet's start is listed from round 1, and may hear round 1 first."""
    a = agent()
    (st,) = pub(a.on_tick(tick(7), 0.0), "DB_UPDATE")
    assert st.tick == 7 and a.committed == 6 and a.stats["skipped"] == 0
    b = agent()
    b.on_tick(tick(0), 0.0)  # listed in round 0 ...
    (st,) = pub(b.on_tick(tick(3), 10.0), "DB_UPDATE")  # ... and round 3 is the next it hears
    assert st.tick == 3 and b.committed == 2 and b.stats["skipped"] == 3


def test_a_restarted_robot_asks_for_a_resync_and_resumes_its_job():
    a = agent(incarnation=1)
    joins = pub(a.start(0.0), "JOIN")
    assert [(j.zone, j.incarnation) for j in joins] == [(0, 1)]
    asg = m.job_assignment_t()
    asg.job_id, asg.robot_id, asg.zone, asg.cell = 4, 1, 0, 20
    r = m.resync_response_t()
    r.robot_id, r.zone, r.leader_id, r.term, r.accepted = 1, 0, 0, T, True
    r.snapshot = snapshot_of([], 12, assignments=[asg])
    a.on_resync(r, 1.0)
    assert a.committed == 12 and (a.job_id, a.goal) == (4, 20)


def test_a_move_is_on_disk_before_it_is_acked_and_a_restart_resumes_from_it():
    a = agent(cell=9)
    (st,) = pub(a.on_tick(tick(0), 0.0), "DB_UPDATE")
    asg = m.job_assignment_t()
    asg.job_id, asg.robot_id, asg.zone, asg.cell, asg.priority = 11, 1, 0, 20, 2
    sn = snapshot_of([st], 0, assignments=[asg])
    (mv,) = [o for o in a.on_snapshot(sn, 1.0) if isinstance(o, Move)]
    out = a.on_move_done(0, mv.cell, True, 2.0)
    assert [type(o) for o in out] == [Persist, Publish]  # written, then the tick ack
    disk = out[0].value
    assert out[0].key == "agent" and disk.committed == 0 and disk.latest == (sn,)
    back = Agent(1, mv.cell, GRID, LAYOUT, CFG, PLANNER, COST, {0: (0, T), 1: (8, T)}, incarnation=1, disk=disk)
    assert (back.committed, back.job_id, back.goal) == (0, 11, 20)
    (j,) = pub(back.start(3.0), "JOIN")
    assert j.committed_tick == 0  # it will not run tick 0 again
    assert a.on_move_done(0, mv.cell, True, 4.0) == []  # a repeated report: nothing written or sent


def test_a_restarted_robot_still_bounds_its_zones_clocks():
    """Where its zones' clocks were, and when, is on disk: named leader after
    a restart, it starts past every round the zone can have run meanwhile,
    not at its own next round (10,000-sweep seed 26314: round 51 run twice)."""
    a = agent(cell=9)
    (st,) = pub(a.on_tick(tick(50), 0.0), "DB_UPDATE")
    sn = snapshot_of([st], 50)
    (mv,) = [o for o in a.on_snapshot(sn, 10.0) if isinstance(o, Move)]
    disk = a.on_move_done(50, mv.cell, True, 80.0)[0].value
    assert a.seen.bound(0, 4000.0) == 50 + 40 + 1
    back = Agent(1, mv.cell, GRID, LAYOUT, CFG, PLANNER, COST, {}, incarnation=1, disk=disk)
    assert back.seen.bound(0, 4000.0) == -1  # heard nothing since it started...
    assert back.seen_before.bound(0, 4000.0) == a.seen.bound(0, 4000.0)  # ... but knows where the zone was
    assert back.committed == 50 and back._kept() == a.seen.kept()  # and the next disk keeps it


def test_a_restarted_robot_asks_again_until_its_zone_answers():
    a = agent(incarnation=1)
    assert len(pub(a.start(0.0), "JOIN")) == 1
    assert a.next_deadline() <= CFG.report_ms
    assert [j.zone for j in pub(a.on_timer(CFG.report_ms), "JOIN")] == [0]  # the first one may be lost
    r = m.resync_response_t()
    r.robot_id, r.zone, r.leader_id, r.term, r.accepted = 1, 0, 0, T, True
    r.snapshot = snapshot_of([], 5)
    a.on_resync(r, CFG.report_ms + 1)
    assert pub(a.on_timer(3 * CFG.report_ms), "JOIN") == []


def test_a_robot_ahead_of_its_jobs_zone_still_reports_the_job_done():
    """Its other zone is always a tick ahead, so it answers this zone's
    ticks as late: the report must go out there too, or nobody confirms it."""
    a = agent(cell=9)
    a.goal, a.job_id, a.status, a.reporting, a.committed = 9, 11, m.agent_state_t.ON_JOB, 11, 5
    out = a.on_tick(tick(5), 100.0)  # tick 5 < k = 6: late
    assert [s.reached_job for s in pub(out, "DB_UPDATE")] == [11]


def test_a_zone_left_hears_farewells_every_round_then_ever_more_rarely():
    """Gone from zone 0 (now in zone 1 only): it tells zone 0 where it is at
    its rounds 1-10, 16, 32, 64 and 128 after leaving, then never again; a
    partition may have eaten the first ten (sweep seed 331: zone 0 kept the
    cells of a robot long gone blocked for ever)."""
    a = agent(cell=GRID.cell(2, 5), leaders={0: (0, T), 1: (8, T)})
    assert a.memberships() == (1,)
    a.leaving[0] = 0  # it has just left zone 0
    told = []
    for k in range(140):
        out = a.on_tick(tick(k, zone=1, leader=8), 100.0 * k)
        told += [k + 1 for s in pub(out, "DB_UPDATE") if s.zone == 0]
        (st,) = [s for s in pub(out, "DB_UPDATE") if s.zone == 1]
        out = a.on_snapshot(snapshot_of([st], k, zone=1, leader=8), 100.0 * k + 2)
        (mv,) = [o for o in out if isinstance(o, Move)]
        a.on_move_done(k, mv.cell, True, 100.0 * k + 5)
    assert told == [*range(1, 11), 16, 32, 64, 128]
    assert 0 not in a.leaving
