"""A zone leader's job traffic (dirac/protocol/zone_jobs.py): refusals and
duplicates, the round's job step, acks and completions only once committed."""
import dirac_msgs as m
import numpy as np
import pytest

from dirac.protocol.config import ProtocolConfig
from dirac.protocol.io import Publish
from dirac.protocol.wire import decode
from dirac.protocol.zone_jobs import MIGRATIONS_PER_MANDATE, VERIFY_ROUNDS, ZoneJobs
from dirac.protocol.zone_state import ZoneState
from dirac.world.grid import Grid
from dirac.world.zones import ZoneLayout

FREE = np.ones((6, 8), dtype=bool)
FREE[4, 2] = False  # an obstacle in zone 0
GRID = Grid(FREE)
LAYOUT = ZoneLayout(6, 8, 1, 2, 1)  # zone 0: columns 0-3, zone 1: columns 4-7
CFG = ProtocolConfig()
ZONE, ME, TERM = 0, 7, 12
S = m.agent_state_t


def jobs(zone=ZONE):
    return ZoneJobs(zone, ME, TERM, GRID, LAYOUT, CFG)


def job(job_id, cell, held=0):
    j = m.job_t()
    j.job_id, j.cell, j.priority, j.held = job_id, cell, 0, held
    return j


def member(robot, cell, status=S.IDLE, bids=(), reached=-1):
    s = m.agent_state_t()
    s.robot_id, s.cell, s.status, s.job_id = robot, cell, status, -1
    s.n_bids, s.bid_jobs, s.bid_costs = len(bids), [j for j, _ in bids], [c for _, c in bids]
    s.reached_job = reached
    return s


def heard_step(zj, z, listed, tick):
    """The round's step as the leader runs it: what the states carry, then the step."""
    zj.heard(listed)
    return zj.step(z, listed, tick)


def said(out, channel):
    return [decode(o.channel, o.data) for o in out if isinstance(o, Publish) and o.channel == channel]


def test_off_the_map_is_refused_once_by_zone_zero():
    off = job(1, GRID.height * GRID.width + 5)
    (ack,) = said(jobs(0).on_job(off, ZoneState(), True), "DIRAC_JOB_ACK")
    assert (ack.job_id, ack.status, ack.leader_id, ack.term) == (1, m.job_ack_t.REFUSED_OFF_MAP, ME, TERM)
    assert "off the 6x8 map" in ack.reason
    assert jobs(1).on_job(off, ZoneState(), True) == []  # one answer, not one per zone


def test_an_obstacle_is_refused_with_its_coordinates():
    (ack,) = said(jobs().on_job(job(2, GRID.cell(4, 2)), ZoneState(), True), "DIRAC_JOB_ACK")
    assert ack.status == m.job_ack_t.REFUSED_OBSTACLE and "(x=2, y=4)" in ack.reason


@pytest.mark.parametrize("leased, cell, taken", [(True, 9, True), (False, 9, True), (True, GRID.cell(0, 6), False)])
def test_a_job_is_taken_only_in_its_own_zone_leased_or_not(leased, cell, taken):
    """Unleased too: a leader just named, whose zone's state died with its
    only holder, keeps the job the controller's poll brought back (sweep
    seed 3605); only a decision, under a lease, holds and acks it."""
    zj = jobs()
    assert zj.on_job(job(3, cell), ZoneState(), leased) == []
    assert (3 in zj.new_jobs) == taken


def test_unleased_it_answers_nothing_and_takes_no_job_it_holds_done_or_on_an_obstacle():
    z = ZoneState()
    z.done[4] = (2, 30)
    z.pool[5] = job(5, 10)
    zj = jobs()
    for j in (job(4, 9), job(5, 10), job(2, GRID.cell(4, 2))):
        assert zj.on_job(j, z, False) == []
    assert zj.new_jobs == {}


def test_a_done_job_is_a_duplicate_confirmed_again_and_a_held_one_a_duplicate():
    z = ZoneState()
    z.done[4] = (2, 30)
    z.pool[5] = job(5, 10)
    out = jobs().on_job(job(4, 9), z, True)
    assert [(a.job_id, a.status, a.reason) for a in said(out, "DIRAC_JOB_ACK")] == [(4, m.job_ack_t.DUPLICATE, "done")]
    (d,) = said(out, "DIRAC_JOB_DONE")
    assert (d.job_id, d.robot_id, d.tick, d.cell, d.term) == (4, 2, 30, 9, TERM)
    (held,) = said(jobs().on_job(job(5, 10), z, True), "DIRAC_JOB_ACK")
    assert (held.status, held.reason) == (m.job_ack_t.DUPLICATE, "held")


def test_new_jobs_are_acked_only_when_their_round_commits():
    zj, z = jobs(), ZoneState()
    zj.on_job(job(6, 9), z, True)
    out = zj.step(z, {1: member(1, 10)}, 3)
    assert 6 in z.pool and said(out, "DIRAC_JOB_ACK") == []
    assert said(out, "DIRAC_ASSIGNMENTS") == []  # nobody bid
    (ack,) = said(zj.committed(z), "DIRAC_JOB_ACK")
    assert (ack.job_id, ack.status) == (6, m.job_ack_t.ACCEPTED)
    assert zj.committed(z) == []  # once


def test_the_cheapest_bidder_gets_the_job_and_its_report_is_confirmed_at_commit():
    zj, z = jobs(), ZoneState()
    zj.on_job(job(8, 9), z, True)
    zj.step(z, {}, 1)
    zj.committed(z)
    zj.new_round()
    listed = {1: member(1, 10, bids=[(8, 5)]), 2: member(2, 11, bids=[(8, 3)])}
    (a,) = said(heard_step(zj, z, listed, 2), "DIRAC_ASSIGNMENTS")
    assert (a.job_id, a.robot_id, a.cost, a.tick, a.term) == (8, 2, 3, 2, TERM)
    zj.new_round()
    heard_step(zj, z, {2: member(2, 9, S.ON_JOB, reached=8)}, 3)
    assert z.done[8] == (2, 3) and 8 not in z.pool
    (d,) = said(zj.committed(z), "DIRAC_JOB_DONE")
    assert (d.job_id, d.robot_id, d.tick) == (8, 2, 3)


def test_a_mandate_sends_the_idle_robot_nearest_the_target_once():
    zj, z = jobs(), ZoneState()
    md = m.migration_mandate_t()
    md.mandate_id, md.from_zone, md.to_zone, md.count, md.tick = 3, 0, 1, 1, 5
    zj.on_mandate(md)
    near, far = GRID.cell(2, 3), GRID.cell(2, 0)
    zj.step(z, {1: member(1, far), 2: member(2, near)}, 4)  # its round is 5: held till then
    assert not [j for j in z.assigned if j < 0] and 3 in zj.mandates
    zj.step(z, {1: member(1, far), 2: member(2, near)}, 5)
    (mid,) = [j for j in z.assigned if j < 0]
    assert mid == -1 - 3 * MIGRATIONS_PER_MANDATE and z.assigned[mid].robot_id == 2
    assert LAYOUT.owner(z.assigned[mid].cell) == 1
    zj.on_mandate(md)  # a repeat of a mandate carried out: ignored
    assert zj.mandates == {}


@pytest.mark.parametrize("held, again", [(m.job_t.ACCEPTED, True), (m.job_t.ASSIGNED, False)])
def test_a_poll_of_an_assigned_job_the_controller_did_not_hear_assigned_gets_the_assignment(held, again):
    z = ZoneState()
    z.pool[9] = job(9, 10)
    z.assigned[9] = m.job_assignment_t()
    z.assigned[9].job_id, z.assigned[9].robot_id, z.assigned[9].cell = 9, 3, 10
    out = jobs().on_job(job(9, 10, held), z, True)
    assert [a.status for a in said(out, "DIRAC_JOB_ACK")] == [m.job_ack_t.DUPLICATE]
    assert [(a.job_id, a.robot_id) for a in said(out, "DIRAC_ASSIGNMENTS")] == ([(9, 3)] if again else [])


def test_an_inherited_open_job_is_given_out_only_once_the_controller_names_it_again():
    """The snapshot a new leader starts from may predate rounds its old
    leader ran before dying: a job done in those must not be done again
    (10,000-seed sweep seed 746). The controller polls every undone job."""
    zj, z = jobs(), ZoneState()
    z.pool[1] = job(1, 9)  # inherited
    assert said(heard_step(zj, z, {2: member(2, 10, bids=[(1, 4)])}, 5), "DIRAC_ASSIGNMENTS") == []
    zj.new_round()
    zj.on_job(job(1, 9, m.job_t.ACCEPTED), z, True)  # polled: not done yet
    (a,) = said(heard_step(zj, z, {2: member(2, 10, bids=[(1, 4)])}, 6), "DIRAC_ASSIGNMENTS")
    assert (a.job_id, a.robot_id) == (1, 2)


def test_an_inherited_job_never_named_again_is_dropped_after_verify_rounds():
    zj, z = jobs(), ZoneState()
    z.pool[1] = job(1, 9)  # done elsewhere: the controller never polls it
    for k in range(VERIFY_ROUNDS - 1):
        zj.step(z, {}, k)
    assert 1 in z.pool
    zj.step(z, {}, VERIFY_ROUNDS)
    assert 1 not in z.pool and 1 not in z.done
