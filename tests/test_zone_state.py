"""A zone's job bookkeeping between rounds (dirac/protocol/zone_state.py):
the job lease, the quarantine of held jobs a zone does not know, adoption."""
import dirac_msgs as m
import pytest
from hypothesis import settings, strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, rule

from dirac.protocol.zone_state import NO_HOLDER, ZoneState, assignment

LEASE = 40
ZONE, TERM = 4, 7
JOB_CELL = 55
S = m.agent_state_t


def job(job_id: int, held: int = 0) -> m.job_t:
    j = m.job_t()
    j.job_id, j.cell, j.priority, j.held = job_id, JOB_CELL, 0, held
    return j


def member(robot: int, status: int = S.IDLE, job_id: int = -1) -> m.agent_state_t:
    s = m.agent_state_t()
    s.robot_id, s.cell, s.status, s.job_id = robot, 10 + robot, status, job_id
    return s


def in_band(cell: int) -> bool:
    return True


def zone_with(job_id: int, robot: int, tick: int) -> ZoneState:
    z = ZoneState()
    z.pool[job_id] = job(job_id)
    z.assigned[job_id] = assignment(ZONE, TERM, tick, job_id, robot, JOB_CELL, 0, 3)
    z.cells[robot] = frozenset((10 + robot,))
    return z


def holder(z: ZoneState, job_id: int) -> tuple[int, int] | None:
    a = z.assigned.get(job_id)
    return None if a is None else (a.robot_id, a.tick)


def test_a_listed_holder_renews_its_lease_every_round():
    z = zone_with(1, robot=3, tick=5)
    for k in (6, 7, 30):
        z.drop_ended({3: member(3, S.ON_JOB, 1)}, k, in_band, LEASE)
        assert holder(z, 1) == (3, k)


@pytest.mark.parametrize("since, kept", [(1, True), (LEASE - 1, True), (LEASE, False), (LEASE + 9, False)])
def test_a_dead_declared_holder_keeps_its_job_for_the_lease(since, kept):
    z = zone_with(1, robot=3, tick=20)
    z.declared.add(3)
    z.drop_ended({}, 20 + since, in_band, LEASE)
    assert holder(z, 1) == ((3, 20) if kept else None)
    assert 1 in z.pool  # back to the pool, never lost


def test_an_absent_holder_not_yet_declared_keeps_its_job():
    z = zone_with(1, robot=3, tick=20)
    z.drop_ended({}, 20 + 5 * LEASE, in_band, LEASE)
    assert holder(z, 1) == (3, 20)


def test_a_migration_of_a_dead_robot_ends_at_once():
    z = zone_with(-5, robot=3, tick=20)
    z.declared.add(3)
    z.drop_ended({}, 21, in_band, LEASE)
    assert -5 not in z.assigned


def test_an_unknown_held_job_is_quarantined_for_the_lease_then_free():
    z = ZoneState()
    held = {1: job(1, m.job_t.ASSIGNED), 2: job(2, m.job_t.NEW), 3: job(3, m.job_t.ACCEPTED)}
    assert z.hold(held, ZONE, TERM, 50) == [1, 2, 3]
    assert holder(z, 1) == (NO_HOLDER, 50) and holder(z, 2) is None and holder(z, 3) is None
    assert z.idle({0: member(0)}, in_band) == {0}  # a quarantine keeps no robot busy
    z.drop_ended({0: member(0)}, 50 + LEASE - 1, in_band, LEASE)
    assert holder(z, 1) == (NO_HOLDER, 50)  # never renewed by anyone listed
    z.drop_ended({0: member(0)}, 50 + LEASE, in_band, LEASE)
    assert holder(z, 1) is None and 1 in z.pool


def test_a_known_or_done_held_job_changes_nothing():
    z = zone_with(1, robot=3, tick=20)
    z.done[2] = (4, 10)
    z.hold({1: job(1, m.job_t.ASSIGNED), 2: job(2, m.job_t.ASSIGNED)}, ZONE, TERM, 30)
    assert holder(z, 1) == (3, 20) and 2 not in z.pool and 2 not in z.assigned


def test_the_robot_on_a_quarantined_job_adopts_it():
    z = ZoneState()
    z.hold({1: job(1, m.job_t.ASSIGNED)}, ZONE, TERM, 50)
    z.adopt({0: member(0), 2: member(2, S.ON_JOB, 1)}, ZONE, TERM + 1, 53)
    a = z.assigned[1]
    assert (a.robot_id, a.tick, a.term, a.zone, a.cell) == (2, 53, TERM + 1, ZONE, JOB_CELL)


def test_adoption_takes_no_job_held_by_another_robot_and_no_second_job():
    z = zone_with(1, robot=3, tick=20)
    z.pool[2] = job(2)
    z.adopt({5: member(5, S.ON_JOB, 1), 3: member(3, S.ON_JOB, 2)}, ZONE, TERM, 21)
    assert holder(z, 1) == (3, 20)  # robot 5's claim loses to the agreed holder
    assert 2 not in z.assigned  # robot 3 holds job 1 here already


def test_adoption_only_of_jobs_in_the_pool():
    z = ZoneState()
    z.adopt({2: member(2, S.ON_JOB, 9)}, ZONE, TERM, 5)
    assert z.assigned == {}


# ------------------------------------------------------------ stateful
class JobLease(RuleBasedStateMachine):
    """A zone's job bookkeeping round after round, as a leader runs it
    (reports settled, ended assignments dropped, holders adopted, idle robots
    assigned), with any robot silent, declared dead, back or claiming any job
    in any round: a job never passes from a robot to another before that
    robot was declared dead and its lease ran out, never to one robot twice
    over, and is never lost."""

    ROBOTS = range(4)

    def __init__(self):
        super().__init__()
        self.z, self.tick = ZoneState(), 0
        self.published: set[int] = set()
        self.heard: dict[int, int] = {}  # robot -> last tick it was listed
        self.since: dict[int, int] = {}  # quarantined job -> tick it was quarantined

    @rule(job_id=st.integers(0, 5), held=st.sampled_from([m.job_t.NEW, m.job_t.ACCEPTED, m.job_t.ASSIGNED]))
    def publish(self, job_id, held):
        self.published.add(job_id)
        before = set(self.z.pool)
        self.z.hold({job_id: job(job_id, held)}, ZONE, TERM, self.tick)
        if held == m.job_t.ASSIGNED and job_id not in before and job_id not in self.z.done:
            self.since[job_id] = self.tick

    @rule(listed=st.sets(st.sampled_from(ROBOTS)), declare=st.sets(st.sampled_from(ROBOTS)),
          claims=st.dictionaries(st.sampled_from(ROBOTS), st.integers(0, 5)),
          reports=st.dictionaries(st.integers(0, 5), st.sampled_from(ROBOTS)))
    def round(self, listed, declare, claims, reports):
        self.tick += 1
        z, k = self.z, self.tick
        z.declared = (z.declared | declare) - listed
        for r in listed:
            z.cells[r] = frozenset((10 + r,))
        states = {r: member(r, S.ON_JOB, claims[r]) if r in claims else member(r) for r in listed}
        before = {j: a.robot_id for j, a in z.assigned.items()}
        done_before = set(z.done)
        z.settle_reports(reports, k)
        z.drop_ended(states, k, in_band, LEASE)
        z.adopt(states, ZONE, TERM, k)
        idle = sorted(z.idle(states, in_band))
        open_jobs = sorted(j for j in z.pool if j not in z.assigned)
        for j, r in zip(open_jobs, idle):
            z.assigned[j] = assignment(ZONE, TERM, k, j, r, JOB_CELL, 0, 1)
        for j, a in z.assigned.items():
            old = before.get(j)
            if old is not None and old != a.robot_id:
                if old == NO_HOLDER:  # its holder turned up, or the quarantine ran out
                    assert claims.get(a.robot_id) == j or k - self.since[j] >= LEASE, (j, old, a.robot_id)
                else:
                    assert old in z.declared and k - self.heard.get(old, -1) > LEASE - 1, (j, old, a.robot_id)
        assert done_before <= set(z.done)
        for r in listed:
            self.heard[r] = k

    @invariant()
    def each_job_open_assigned_or_done_once(self):
        z = self.z
        assert not set(z.pool) & set(z.done)
        assert set(z.assigned) <= set(z.pool)
        assert set(z.pool) | set(z.done) == self.published  # none lost
        holders = [a.robot_id for a in z.assigned.values() if a.robot_id != NO_HOLDER]
        assert len(holders) == len(set(holders))  # one job per robot


TestJobLease = JobLease.TestCase
TestJobLease.settings = settings(max_examples=150, stateful_step_count=40, deadline=None)
