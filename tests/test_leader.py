"""The zone leader's round, driven by hand (dirac/protocol/leader.py)."""
import dirac_msgs as m
import pytest

from dirac.protocol import snapshot as snap
from dirac.protocol.agent_state import to_message
from dirac.protocol.config import ProtocolConfig
from dirac.protocol.io import Publish
from dirac.protocol.leader import COLLECT, DONE_ANSWER, DONE_FIRST, DONE_RESENT, EXECUTE, RECOVER, WAIT, ZoneLeader
from dirac.protocol.wire import decode
from dirac.planning.state import RobotState
from dirac.world.grid import Grid
from dirac.world.zones import ZoneLayout

import numpy as np

GRID = Grid(np.ones((6, 8), dtype=bool))
LAYOUT = ZoneLayout(6, 8, 1, 2, 1)  # zone 0: columns 0-3, zone 1: columns 4-7
CFG = ProtocolConfig()
TERM = 5


def msgs(outputs, topic):
    return [decode(o.channel, o.data) for o in outputs if isinstance(o, Publish) and o.channel.endswith(topic)]


def state(robot, cell, tick, committed=None, status=m.agent_state_t.IDLE, bids=(), reached=-1):
    """A member's state; ``bids``: (job, cost) pairs it carries, ``reached``: the job it reports done.
    Committed two rounds back unless said: a robot not yet expected is then
    listed in this round (ZoneLeader.admit lists a join from committed + 2)."""
    s = to_message(RobotState(robot, cell), 0, tick, TERM, cell, LAYOUT.memberships(cell),
                   committed_tick=tick - 2 if committed is None else committed, status=status)
    s.n_bids, s.bid_jobs, s.bid_costs = len(bids), [j for j, _ in bids], [c for _, c in bids]
    s.reached_job = reached
    return s


def lease(stamp):
    x = m.lease_t()
    x.zone, x.leader_id, x.leader_term, x.stamp = 0, 0, TERM, stamp
    return x


def ack(robot, tick, digest, cell):
    a = m.tick_ack_t()
    a.robot_id, a.zone, a.term, a.tick, a.digest, a.cell = robot, 0, TERM, tick, digest, cell
    return a


def started_leader():
    """A new leader with no history, through recovery, leased: round 0 open."""
    ldr = ZoneLeader(0, 0, TERM, GRID, LAYOUT, CFG, {0: (0, TERM)}, None, -1, 0.0, lambda: 0, vacant={1})
    assert ldr.phase == RECOVER
    out = ldr.on_timer(0.0)
    assert msgs(out, "GLOBAL_TICK") and msgs(out, "DIRAC_ZONE_SUMMARY")
    out = ldr.on_timer(2 * CFG.state_timeout_ms)
    assert msgs(out, "ROUND_DONE")[0].tick == -1
    # opened before any lease (only deciding needs one): members keep talking to it
    assert ldr.phase == COLLECT and ldr.tick == 0 and msgs(out, "GLOBAL_TICK")[0].tick == 0
    ldr.on_lease(lease(300), 300.0)
    return ldr


def run_round(ldr, now, states, moves=None, pace=True):
    """Feed states as the round opens, let joiners' time pass, ack every
    listed member (``now`` only orders the later inputs); ``pace``: then let
    the round's time (``round_ms``) pass, so the next may open."""
    t0 = ldr.opened_at
    out = []
    for s in states:
        out += ldr.handle("DB_UPDATE", s, t0)
    out += ldr.on_timer(t0 + CFG.join_wait_ms)
    now = t0 + CFG.join_wait_ms
    (sn,) = msgs(out, "SNAPSHOT")
    assert snap.intact(sn) and ldr.phase == EXECUTE
    done = []
    for st in sn.states:
        cell = (moves or {}).get(st.robot_id, st.cell)
        done += ldr.handle("TICK_ACK", ack(st.robot_id, sn.tick, sn.digest, cell), now + 20)
    if pace:
        done += ldr.on_timer(max(now + 20, t0 + CFG.round_ms))
    return sn, out + done


def test_a_round_tick_states_snapshot_acks_done():
    ldr = started_leader()
    t0 = ldr.opened_at
    sn, out = run_round(ldr, 310.0, [state(1, 9, 0), state(2, 10, 0)], pace=False)
    assert [s.robot_id for s in sn.states] == [1, 2] and sn.tick == 0 and sn.term == TERM
    assert msgs(out, "ROUND_DONE")[0].tick == 0
    assert ldr.phase == WAIT  # rounds open round_ms apart, moves or not (a bound: rounds_seen.py)
    ldr.on_timer(t0 + CFG.round_ms)
    assert ldr.phase == COLLECT and ldr.tick == 1  # the neighbour is vacant: the next round opens
    assert ldr.expected == {1, 2}


def test_a_zone_with_nobody_in_it_opens_rounds_no_faster_than_robots_step():
    ldr = started_leader()
    t0 = ldr.opened_at
    out = ldr.on_timer(t0 + CFG.join_wait_ms)  # nobody came: decided and done at once
    assert msgs(out, "ROUND_DONE") and ldr.phase == WAIT
    assert ldr.next_deadline() <= t0 + CFG.round_ms
    ldr.on_timer(t0 + CFG.round_ms - 1)
    assert ldr.phase == WAIT
    ldr.on_timer(t0 + CFG.round_ms)
    assert ldr.phase == COLLECT and ldr.tick == 1


def test_after_a_round_where_every_member_waited_the_next_is_paced_too():
    ldr = started_leader()
    t0 = ldr.opened_at
    ldr.handle("DB_UPDATE", state(1, 9, 0), t0)
    (sn,) = msgs(ldr.on_timer(t0 + CFG.join_wait_ms), "SNAPSHOT")
    a = ack(1, 0, sn.digest, 9)
    a.result = m.tick_ack_t.WAITED  # a wait ends at once: rounds would race
    ldr.handle("TICK_ACK", a, t0 + 20)
    assert ldr.phase == WAIT
    ldr.on_timer(t0 + CFG.round_ms)
    assert ldr.phase == COLLECT and ldr.tick == 1


def test_no_decision_without_a_lease():
    ldr = started_leader()
    ldr.handle("DB_UPDATE", state(1, 9, 0), 305.0)  # before joiners had their time
    assert msgs(ldr.on_timer(1000.0), "SNAPSHOT") == []  # the lease (300 + 600) ran out
    out = ldr.on_lease(lease(1000), 1000.0)
    assert len(msgs(out, "SNAPSHOT")) == 1


def test_absent_member_is_blocked_then_declared_dead():
    ldr = started_leader()
    run_round(ldr, 310.0, [state(1, 9, 0), state(2, 10, 0)])
    now = 400.0
    for k in range(1, 1 + CFG.dead_after):
        ldr.on_lease(lease(ldr.opened_at), ldr.opened_at)
        out = ldr.handle("DB_UPDATE", state(1, 9, k), ldr.opened_at)
        out += ldr.on_timer(ldr.opened_at + CFG.state_timeout_ms)  # robot 2 stays silent
        sn = msgs(out, "SNAPSHOT")[0]
        assert [s.robot_id for s in sn.states] == [1]
        assert list(zip(sn.dead, sn.dead_cells)) == [(2, 10)]  # its cell stays blocked
        assert (2 in sn.declared) == (k == CFG.dead_after)
        ldr.handle("TICK_ACK", ack(1, k, sn.digest, 9), ldr.opened_at + CFG.state_timeout_ms + 5)
        now = ldr.opened_at
    assert 2 not in ldr.expected
    ldr.handle("DB_UPDATE", state(2, 10, ldr.tick), now)  # it comes back
    assert 2 not in ldr.state.declared


def test_unacked_member_may_be_anywhere_it_could_reach():
    ldr = started_leader()
    out = ldr.handle("DB_UPDATE", state(1, 9, 0), 310.0)
    (sn,) = msgs(out + ldr.on_timer(320.0), "SNAPSHOT")
    out = ldr.on_timer(320.0 + CFG.exec_timeout_ms)
    assert msgs(out, "ROUND_DONE") and ldr.stats["timeouts"] == 1
    assert ldr.state.cells[1] == frozenset((9, *GRID.neighbors(9)))


def test_job_held_acked_after_commit_assigned_to_cheapest_bidder_and_confirmed():
    ldr = started_leader()
    j = m.job_t()
    j.job_id, j.cell, j.priority = 42, GRID.cell(2, 2), 1
    assert ldr.on_job(j, 310.0) == []  # no ack before it is agreed
    sn, out = run_round(ldr, 310.0, [state(1, 9, 0), state(2, 10, 0)])
    assert [x.job_id for x in sn.jobs] == [42] and list(sn.assignments) == []
    assert [(a.job_id, a.status) for a in msgs(out, "DIRAC_JOB_ACK")] == [(42, m.job_ack_t.ACCEPTED)]
    assert msgs(ldr.on_job(j, 400.0), "DIRAC_JOB_ACK")[0].status == m.job_ack_t.DUPLICATE
    # the bids come in the states: cheapest (robot 2) wins
    sn, out = run_round(ldr, 400.0, [state(1, 9, 1, bids=[(42, 4)]), state(2, 10, 1, bids=[(42, 3)])])
    assert [(a.job_id, a.robot_id) for a in sn.assignments] == [(42, 2)]
    assert [a.robot_id for a in msgs(out, "DIRAC_ASSIGNMENTS")] == [2]
    # robot 1 reports job 42 done: not its job, ignored
    sn, out = run_round(ldr, 500.0, [state(1, 9, 2, reached=42), state(2, 10, 2, status=m.agent_state_t.ON_JOB)])
    assert [a.job_id for a in sn.assignments] == [42] and msgs(out, "DIRAC_JOB_DONE") == []
    sn, out = run_round(ldr, 600.0, [state(1, 9, 3), state(2, 10, 3, reached=42)])
    assert list(sn.jobs) == [] and list(sn.done_jobs) == [42] and list(sn.done_robots) == [2]
    (done,) = msgs(out, "DIRAC_JOB_DONE")
    assert (done.job_id, done.robot_id, done.term, done.cell) == (42, 2, TERM, j.cell)


@pytest.mark.parametrize("cell, status, reason", [
    (GRID.height * GRID.width + 3, m.job_ack_t.REFUSED_OFF_MAP, "off"),
])
def test_jobs_off_the_map_are_refused(cell, status, reason):
    ldr = started_leader()
    j = m.job_t()
    j.job_id, j.cell = 1, cell
    (a,) = msgs(ldr.on_job(j, 310.0), "DIRAC_JOB_ACK")
    assert a.status == status and reason in a.reason


def test_waits_for_neighbours_before_the_next_round():
    leaders = {0: (0, TERM), 1: (9, 3)}
    ldr = ZoneLeader(0, 0, TERM, GRID, LAYOUT, CFG, leaders, None, -1, 0.0, lambda: 0)
    ldr.on_timer(0.0)
    ldr.on_timer(2 * CFG.state_timeout_ms)
    ldr.on_lease(lease(300), 300.0)
    assert ldr.phase == COLLECT and ldr.tick == 0
    sn, out = run_round(ldr, 310.0, [state(1, 9, 0)])
    assert ldr.phase == WAIT  # until zone 1 finishes round 0
    (again,) = msgs(ldr.on_timer(ldr.resend_at), "ROUND_DONE")  # re-sent while it waits, as a re-send
    assert (again.tick, list(again.waiting), again.resent) == (0, [1], DONE_RESENT)
    d = m.round_done_t()
    d.zone, d.leader_id, d.term, d.tick = 1, 9, 3, 0
    ldr.handle("ROUND_DONE", d, 400.0)
    assert ldr.phase == COLLECT and ldr.tick == 1


def round_done(zone, tick, waiting=(), resent=DONE_FIRST):
    d = m.round_done_t()
    d.zone, d.leader_id, d.term, d.tick = zone, 9, 3, tick
    d.waiting, d.n_waiting, d.resent = list(waiting), len(waiting), resent
    return d


def test_a_round_done_is_answered_only_where_ours_was_lost():
    """Zone 0 finished round 0 and waits for zone 1; its done went out as
    the round completed (waiting: [1]). Zone 1's first done lists zone 0
    and comes a moment after: they crossed, ours is in flight; no answer.
    Once zone 0 runs round 1, a re-send of zone 1's done that lists zone 0,
    or a first done long after ours, means ours was lost: answered, as an
    answer, at most every 4 retransmit_ms. A done that lists other zones
    only gets none; nor does anything while zone 0 waits itself (its own
    re-sends answer then)."""
    ldr = ZoneLeader(0, 0, TERM, GRID, LAYOUT, CFG, {0: (0, TERM), 1: (9, 3)}, None, -1, 0.0, lambda: 0)
    ldr.on_timer(0.0)
    ldr.on_timer(2 * CFG.state_timeout_ms)
    ldr.on_lease(lease(300), 300.0)
    sn, out = run_round(ldr, 310.0, [state(1, 9, 0)], pace=False)
    (first,) = msgs(out, "ROUND_DONE")
    assert (first.tick, list(first.waiting), first.resent) == (0, [1], DONE_FIRST) and ldr.phase == WAIT
    t = ldr.done_at
    resent = round_done(1, 0, waiting=[0], resent=DONE_RESENT)
    assert msgs(ldr.handle("ROUND_DONE", round_done(1, 0, waiting=[0]), t + 1), "ROUND_DONE") == []  # crossed
    assert msgs(ldr.handle("ROUND_DONE", resent, t + 2), "ROUND_DONE") == []  # we wait ourselves
    assert ldr.nbr_done[1] == 0 and ldr.phase == WAIT  # (paced: round 1 opens round_ms after round 0)
    ldr.on_timer(ldr.opened_at + CFG.round_ms)
    assert ldr.phase == COLLECT and ldr.tick == 1
    t = ldr.opened_at
    (answer,) = msgs(ldr.handle("ROUND_DONE", resent, t + 1), "ROUND_DONE")
    assert (answer.tick, list(answer.waiting), answer.resent) == (0, [], DONE_ANSWER)
    assert msgs(ldr.handle("ROUND_DONE", resent, t + 2), "ROUND_DONE") == []  # answered just now
    later = t + 1 + 4 * CFG.retransmit_ms
    assert msgs(ldr.handle("ROUND_DONE", round_done(1, 0, waiting=[2], resent=DONE_RESENT), later), "ROUND_DONE") == []
    (answer,) = msgs(ldr.handle("ROUND_DONE", round_done(1, 0, waiting=[0]), later), "ROUND_DONE")  # long after ours
    assert answer.resent == DONE_ANSWER


@pytest.mark.parametrize("vacant, opens", [({1}, True), (set(), False)])
def test_a_neighbour_not_declared_vacant_is_waited_for(vacant, opens):
    """Even one this node never heard of: it may be newly led and running."""
    ldr = ZoneLeader(0, 0, TERM, GRID, LAYOUT, CFG, {0: (0, TERM)}, None, -1, 0.0, lambda: 0, vacant=vacant)
    ldr.on_timer(0.0)
    ldr.on_timer(2 * CFG.state_timeout_ms)
    ldr.on_lease(lease(300), 300.0)
    run_round(ldr, 310.0, [state(1, 9, 0)])
    assert (ldr.phase, ldr.tick) == ((COLLECT, 1) if opens else (WAIT, 0))


def test_a_move_that_failed_blocks_the_cell_until_a_robot_stands_there():
    """Something the zone never heard of (a robot that died unseen) stands
    in the cell robot 1 was granted: it is blocked from the next round on."""
    ldr = started_leader()
    t0 = ldr.opened_at
    ldr.handle("DB_UPDATE", state(1, 9, 0), t0)
    (sn,) = msgs(ldr.on_timer(t0 + CFG.join_wait_ms), "SNAPSHOT")
    a = ack(1, 0, sn.digest, 9)
    a.result, a.blocked_cell = m.tick_ack_t.FAILED, 10
    ldr.handle("TICK_ACK", a, t0 + 20)
    ldr.on_timer(t0 + CFG.round_ms)
    out = ldr.handle("DB_UPDATE", state(1, 9, 1), ldr.opened_at)
    (sn,) = msgs(out + ldr.on_timer(ldr.opened_at + CFG.join_wait_ms), "SNAPSHOT")
    assert 10 in list(sn.dead_cells)
    ldr.handle("TICK_ACK", ack(1, 1, sn.digest, 9), ldr.opened_at + 20)
    ldr.on_timer(ldr.opened_at + CFG.round_ms)
    out = ldr.handle("DB_UPDATE", state(1, 10, 2), ldr.opened_at)  # it stands there now
    (sn,) = msgs(out + ldr.on_timer(ldr.opened_at + CFG.join_wait_ms), "SNAPSHOT")
    assert 10 not in list(sn.dead_cells)


def test_new_leader_starts_from_the_freshest_snapshot_a_member_holds():
    old = started_leader()
    j = m.job_t()
    j.job_id, j.cell = 7, GRID.cell(1, 1)
    old.on_job(j, 310.0)
    sn, _ = run_round(old, 310.0, [state(1, 9, 0), state(2, 10, 0)])
    # robot 1 takes over in a later term, knowing nothing; robot 2 holds snapshot 0
    new = ZoneLeader(0, 1, TERM + 1, GRID, LAYOUT, CFG, {0: (1, TERM + 1)}, None, -1, 1000.0, lambda: 9)
    out = new.on_timer(1000.0)
    assert msgs(out, "GLOBAL_TICK")[0].term == TERM + 1
    r = m.resync_response_t()
    r.robot_id, r.zone, r.leader_id, r.term, r.tick, r.accepted, r.snapshot = 2, 0, 1, TERM + 1, 0, True, sn
    new.handle("RECOVER_STATE", r, 1005.0)
    new.on_timer(1000.0 + 2 * CFG.state_timeout_ms)
    assert new.tick == 0 and sorted(new.state.pool) == [7]
    assert new.state.cells[1] == frozenset((9, *GRID.neighbors(9)))  # silent in recovery: anywhere near


def test_a_later_floor_before_the_first_decision_moves_the_first_round_past_it():
    """Named again in the same term with a later floor (the super-leader
    heard since of rounds the zone ran under a leader cut off): no round
    number is run twice (sweep seed 2227)."""
    ldr = started_leader()  # round 0 open, undecided
    assert ldr.phase == COLLECT and ldr.tick == 0
    t0 = ldr.opened_at
    out = ldr.raise_floor(7, t0 + 1)
    assert msgs(out, "ROUND_DONE")[0].tick == 7 and ldr.phase == WAIT
    out = ldr.on_timer(t0 + CFG.round_ms)  # paced as after any round
    assert ldr.phase == COLLECT and ldr.tick == 8 and msgs(out, "GLOBAL_TICK")[0].tick == 8
    assert ldr.raise_floor(3, t0 + CFG.round_ms) == [] and ldr.tick == 8  # an older floor: nothing
    sn, _ = run_round(ldr, 0.0, [state(1, 9, 8)])
    assert sn.tick == 8
    assert ldr.raise_floor(20, ldr.opened_at + 1) == [] and ldr.tick == 9  # decided once: too late


def test_a_later_floor_during_recovery_is_where_recovery_ends():
    ldr = ZoneLeader(0, 0, TERM, GRID, LAYOUT, CFG, {0: (0, TERM)}, None, -1, 0.0, lambda: 0, vacant={1})
    assert ldr.phase == RECOVER
    assert ldr.raise_floor(12, 1.0) == []
    ldr.on_timer(0.0)
    out = ldr.on_timer(2 * CFG.state_timeout_ms)
    assert msgs(out, "ROUND_DONE")[0].tick == 12 and ldr.tick == 13


def test_the_snapshot_is_re_sent_soon_to_who_lacks_it_not_while_every_member_moves():
    """A member that has not acked the snapshot may have lost it: re-sent
    after retransmit_ms. Once every member acked it, only tick acks are
    missing, and those come after a move (a step, and a neighbour zone's
    round at most): no re-send before two steps passed."""
    ldr = started_leader()
    t0 = ldr.opened_at
    for s in (state(1, 9, 0), state(2, 10, 0)):
        ldr.handle("DB_UPDATE", s, t0)
    (sn,) = msgs(ldr.on_timer(t0 + CFG.join_wait_ms), "SNAPSHOT")
    decided = t0 + CFG.join_wait_ms
    sa = m.state_ack_t()
    sa.robot_id, sa.zone, sa.term, sa.tick, sa.digest = 1, 0, TERM, 0, sn.digest
    ldr.handle("STATE_ACK", sa, decided + 1)
    assert len(msgs(ldr.on_timer(decided + CFG.retransmit_ms), "SNAPSHOT")) == 1  # robot 2 may lack it
    sa.robot_id = 2
    ldr.handle("STATE_ACK", sa, decided + CFG.retransmit_ms + 1)
    t = decided + 2 * CFG.retransmit_ms
    while t < decided + 2 * CFG.round_ms:
        assert msgs(ldr.on_timer(t), "SNAPSHOT") == []  # both move: nothing to re-send
        t += 5.0
    assert ldr.next_deadline() <= decided + 2 * CFG.round_ms
    assert len(msgs(ldr.on_timer(decided + 2 * CFG.round_ms), "SNAPSHOT")) == 1  # a tick ack may be lost


def test_re_sends_in_a_row_back_off_up_to_the_configured_factor():
    """Each re-send of one phase's message waits twice the one before, up to
    resend_backoff x the base; a new phase (or round) starts from the base."""
    from dataclasses import replace
    fixed = started_leader()
    assert [fixed._gap(15.0) for _ in range(4)] == [15.0] * 4  # the default: no back-off
    ldr = started_leader()
    ldr.cfg = replace(CFG, resend_backoff=4)
    assert [ldr._gap(15.0) for _ in range(5)] == [15.0, 30.0, 60.0, 60.0, 60.0]
    ldr.tick += 1  # the next round
    assert ldr._gap(15.0) == 15.0
    ldr.phase = EXECUTE
    assert [ldr._gap(60.0) for _ in range(3)] == [60.0, 120.0, 240.0]


def mandate(mid, tick, zone=0):
    md = m.migration_mandate_t()
    md.super_term, md.super_leader_id, md.mandate_id, md.from_zone, md.to_zone, md.count, md.tick = 1, 3, mid, zone, 1, 1, tick
    return md


def test_a_mandate_for_its_zone_is_acknowledged_each_copy():
    """Every copy is answered (a lost ack: the next copy's), once carried out too;
    a mandate for another zone is neither kept nor answered."""
    ldr = started_leader()
    md = mandate(7, 9)
    for _ in range(2):
        (a,) = msgs(ldr.handle("MANDATE", md, 100.0), "DIRAC_MANDATE_ACK")
        # signed by the leader: the super-leader counts it from the one that runs round 9 alone
        assert (a.mandate_id, a.zone, a.tick, a.super_term, a.leader_id, a.term) == (7, 0, 9, 1, 0, TERM)
    assert 7 in ldr.jobs.mandates
    other = m.migration_mandate_t()
    other.mandate_id, other.from_zone, other.to_zone, other.tick = 8, 1, 0, 9
    assert ldr.handle("MANDATE", other, 100.0) == [] and 8 not in ldr.jobs.mandates


def test_a_renamed_leader_answers_only_the_mandates_of_its_own_rounds():
    """Handing over at round 9, it leads rounds 0-8: a mandate of round 9 or
    later is its successor's (not handed over: an ack would have the
    super-leader drop it), left unanswered and not kept; one of round 8 is
    its own."""
    ldr = started_leader()  # round 0 open
    ldr.retire(9)
    for mid, tick in ((7, 9), (8, 12)):
        assert ldr.handle("MANDATE", mandate(mid, tick), 100.0) == [] and mid not in ldr.jobs.mandates
    (a,) = msgs(ldr.handle("MANDATE", mandate(6, 8), 100.0), "DIRAC_MANDATE_ACK")
    assert a.mandate_id == 6 and 6 in ldr.jobs.mandates


def test_a_late_mandate_is_answered_by_the_leader_that_decides_the_next_round():
    """Come after its round (5), a mandate is carried out at the next round
    the leader decides: round 8 while 8 collects, 9 once 8 is decided, which
    a leader handing over at 9 never decides. One already carried out is
    answered again (its ack was lost) even then; a deposed leader answers none."""
    ldr = started_leader()
    ldr.retire(9)
    ldr.tick, ldr.phase = 8, COLLECT
    assert msgs(ldr.handle("MANDATE", mandate(5, 5), 100.0), "DIRAC_MANDATE_ACK")
    ldr.phase = EXECUTE
    assert ldr.handle("MANDATE", mandate(4, 5), 100.0) == []
    ldr.jobs.mandates_done.add(3)
    assert msgs(ldr.handle("MANDATE", mandate(3, 5), 100.0), "DIRAC_MANDATE_ACK")
    ldr.stop()
    assert ldr.handle("MANDATE", mandate(2, 20), 100.0) == []
