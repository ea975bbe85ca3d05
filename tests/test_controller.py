"""The job controller: validation, release, retransmission, acks, dones, summary."""

from __future__ import annotations

import math
import dirac_msgs as m
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dirac.controller import Assignment, Done, JobController, JobError, JobSpec
from dirac.protocol.io import Publish
from dirac.world.grid import Grid
from dirac.world.zones import ZoneLayout

ACK, DONE, ASSIGN, JOBS = "DIRAC_JOB_ACK", "DIRAC_JOB_DONE", "DIRAC_ASSIGNMENTS", "DIRAC_Z0_JOBS"  # one zone


def grid_of(*rows: str) -> Grid:
    """'.' free, '@' obstacle."""
    return Grid(np.array([[ch == "." for ch in row] for row in rows]))


GRID = grid_of("....", ".@..", "....")  # 3x4, cell 5 (x=1, y=1) blocked


def ack(job_id: int, status: int = m.job_ack_t.ACCEPTED, reason: str = "") -> bytes:
    msg = m.job_ack_t()
    msg.job_id, msg.zone, msg.leader_id, msg.term, msg.status, msg.reason = job_id, 0, 3, 1, status, reason
    return msg.encode()


def done(job_id: int, robot: int, cell: int, tick: int = 10, term: int = 1) -> bytes:
    msg = m.job_done_t()
    msg.job_id, msg.robot_id, msg.zone, msg.term, msg.tick, msg.cell = job_id, robot, 0, term, tick, cell
    return msg.encode()


def assignment(job_id: int, robot: int, cell: int, term: int = 1, tick: int = 4) -> bytes:
    msg = m.job_assignment_t()
    msg.job_id, msg.robot_id, msg.zone, msg.term, msg.tick = job_id, robot, 0, term, tick
    msg.cell, msg.priority, msg.cost = cell, 0, 3
    return msg.encode()


def sent(out: list[Publish]) -> list[tuple[int, int, int, int]]:
    """(job_id, cell, priority, attempt) of each publication (all on zone 0's jobs channel)."""
    assert all(p.channel == JOBS for p in out)
    msgs = [m.job_t.decode(p.data) for p in out]
    return [(j.job_id, j.cell, j.priority, j.attempt) for j in msgs]


# -- validation ----------------------------------------------------------------


def test_job_on_obstacle_names_id_coordinates_and_cell() -> None:
    with pytest.raises(JobError, match=r"job 7: cell 5 \(x=1, y=1\) is on an obstacle"):
        JobController(GRID, [JobSpec(0, 0), JobSpec(7, 5)])


@pytest.mark.parametrize("cell", [-1, 12, 99])
def test_job_off_map_names_id_and_cell(cell: int) -> None:
    with pytest.raises(JobError, match=rf"job 4: cell {cell} is off the 3x4 map"):
        JobController(GRID, [JobSpec(4, cell)])


def test_job_error_is_a_value_error() -> None:
    assert issubclass(JobError, ValueError)


def test_duplicate_ids_rejected() -> None:
    with pytest.raises(ValueError, match="duplicate job id 2"):
        JobController(GRID, [JobSpec(2, 0), JobSpec(3, 1), JobSpec(2, 4)])


@pytest.mark.parametrize("bad", [0.0, -5.0, float("nan"), float("inf")])
def test_retransmit_ms_must_be_positive(bad: float) -> None:
    with pytest.raises(ValueError, match="retransmit_ms"):
        JobController(GRID, [JobSpec(0, 0)], retransmit_ms=bad)


def test_no_jobs_is_done_at_once() -> None:
    c = JobController(GRID, [], poll_ms=math.inf)
    assert c.deadline() is None and c.on_timer(0.0) == [] and c.done()


# -- release and retransmission -------------------------------------------------


def test_released_at_release_ms_only() -> None:
    c = JobController(GRID, [JobSpec(0, 6, priority=2, release_ms=50.0)], poll_ms=math.inf)
    assert c.deadline() == 50.0
    assert c.on_timer(0.0) == [] and c.on_timer(49.9) == []
    assert sent(c.on_timer(50.0)) == [(0, 6, 2, 0)]
    assert c.records()[0].published_ms == 50.0
    assert c.summary()["jobs_published"] == 1


def test_late_timer_publishes_at_now() -> None:
    c = JobController(GRID, [JobSpec(0, 6, release_ms=50.0)], poll_ms=math.inf)
    assert sent(c.on_timer(80.0)) == [(0, 6, 0, 0)]
    assert c.records()[0].published_ms == 80.0
    assert c.deadline() == 280.0


def test_jobs_go_out_in_id_order_whatever_the_input_order() -> None:
    c = JobController(GRID, [JobSpec(9, 1), JobSpec(3, 2), JobSpec(5, 3)], poll_ms=math.inf)
    assert [j[0] for j in sent(c.on_timer(0.0))] == [3, 5, 9]
    assert list(c.records()) == [3, 5, 9]


def test_retransmitted_every_period_until_accepted() -> None:
    c = JobController(GRID, [JobSpec(0, 6)], retransmit_ms=200.0, poll_ms=math.inf)
    assert sent(c.on_timer(0.0)) == [(0, 6, 0, 0)]
    assert c.deadline() == 200.0
    assert c.on_timer(199.0) == []
    assert sent(c.on_timer(200.0)) == [(0, 6, 0, 1)]
    assert c.deadline() == 400.0
    assert sent(c.on_timer(450.0)) == [(0, 6, 0, 2)]  # late call: the next period counts from the send
    assert c.deadline() == 650.0
    assert c.handle(ACK, ack(0), 500.0) == []
    assert c.deadline() is None
    assert c.on_timer(10_000.0) == []
    rec = c.records()[0]
    assert (rec.attempts, rec.acked_ms, rec.refused) == (3, 500.0, None)
    assert c.summary()["retransmissions"] == 2


def test_calling_at_deadline_always_fires_despite_float_rounding() -> None:
    c = JobController(GRID, [JobSpec(0, 6, release_ms=0.1)], retransmit_ms=0.2, poll_ms=math.inf)
    for _ in range(20):
        d = c.deadline()
        assert d is not None and len(c.on_timer(d)) == 1
    assert c.records()[0].attempts == 20


def test_duplicate_ack_also_stops_retransmission() -> None:
    c = JobController(GRID, [JobSpec(0, 6)], poll_ms=math.inf)
    c.on_timer(0.0)
    c.on_timer(200.0)
    c.handle(ACK, ack(0, m.job_ack_t.DUPLICATE), 210.0)
    assert c.deadline() is None and c.on_timer(1000.0) == []
    assert c.records()[0].acked_ms == 210.0


def test_first_ack_time_kept() -> None:
    c = JobController(GRID, [JobSpec(0, 6)], poll_ms=math.inf)
    c.on_timer(0.0)
    c.handle(ACK, ack(0), 10.0)
    c.handle(ACK, ack(0, m.job_ack_t.DUPLICATE), 30.0)
    assert c.records()[0].acked_ms == 10.0


@pytest.mark.parametrize(
    "status, name",
    [(m.job_ack_t.REFUSED_OBSTACLE, "REFUSED_OBSTACLE"), (m.job_ack_t.REFUSED_OFF_MAP, "REFUSED_OFF_MAP")],
)
def test_refusal_recorded_with_reason_and_stops(status: int, name: str) -> None:
    c = JobController(GRID, [JobSpec(0, 6), JobSpec(1, 7)], poll_ms=math.inf)
    c.on_timer(0.0)
    c.handle(ACK, ack(0, status, "cell 6 blocked here"), 20.0)
    rec = c.records()[0]
    assert rec.refused == f"{name}: cell 6 blocked here" and rec.acked_ms is None
    assert sent(c.on_timer(200.0)) == [(1, 7, 0, 1)]  # only the other job
    s = c.summary()
    assert (s["jobs_refused"], s["jobs_acked"], s["jobs_open"]) == (1, 0, 1)
    assert not c.done()
    c.handle(ACK, ack(1), 210.0)
    c.handle(DONE, done(1, robot=4, cell=7), 300.0)
    assert c.done()


def test_refusal_without_reason_names_the_status() -> None:
    c = JobController(GRID, [JobSpec(0, 6)], poll_ms=math.inf)
    c.on_timer(0.0)
    c.handle(ACK, ack(0, m.job_ack_t.REFUSED_OBSTACLE), 1.0)
    assert c.records()[0].refused == "REFUSED_OBSTACLE"


def test_first_decisive_answer_stands() -> None:
    c = JobController(GRID, [JobSpec(0, 6), JobSpec(1, 7)], poll_ms=math.inf)
    c.on_timer(0.0)
    c.handle(ACK, ack(0), 1.0)
    c.handle(ACK, ack(0, m.job_ack_t.REFUSED_OBSTACLE), 2.0)
    c.handle(ACK, ack(1, m.job_ack_t.REFUSED_OBSTACLE), 3.0)
    c.handle(ACK, ack(1), 4.0)
    r = c.records()
    assert (r[0].acked_ms, r[0].refused) == (1.0, None)
    assert (r[1].acked_ms, r[1].refused) == (None, "REFUSED_OBSTACLE")
    assert c.ignored == {"conflicting_ack": 2}


def test_unknown_status_and_unknown_job_acks_ignored() -> None:
    c = JobController(GRID, [JobSpec(0, 6), JobSpec(1, 7, release_ms=100.0)], poll_ms=math.inf)
    c.on_timer(0.0)
    c.handle(ACK, ack(0, status=9), 1.0)
    c.handle(ACK, ack(42), 1.0)  # never heard of
    c.handle(ACK, ack(1), 1.0)  # not yet published
    assert c.ignored == {"bad_status": 1, "unknown_ack": 2}
    assert c.records()[0].acked_ms is None and c.records()[1].acked_ms is None
    assert sent(c.on_timer(100.0)) == [(1, 7, 0, 0)]


# -- assignments ----------------------------------------------------------------


def test_assignments_recorded_and_stop_retransmission() -> None:
    c = JobController(GRID, [JobSpec(0, 6)], poll_ms=math.inf)
    c.on_timer(0.0)
    c.handle(ASSIGN, assignment(0, robot=3, cell=6, term=1, tick=4), 50.0)
    c.handle(ASSIGN, assignment(0, robot=3, cell=6, term=1, tick=4), 60.0)  # repeat
    c.handle(ASSIGN, assignment(0, robot=8, cell=6, term=2, tick=9), 70.0)  # new leader's
    rec = c.records()[0]
    assert rec.assigned_ms == 50.0
    assert rec.assignments == (Assignment(3, 1, 4), Assignment(8, 2, 9))
    assert rec.acked_ms is None  # lost ack: the assignment says a leader holds it
    assert c.deadline() is None and c.on_timer(1000.0) == []
    assert c.summary()["jobs_assigned"] == 1


def test_assignment_for_unknown_job_or_wrong_cell_ignored() -> None:
    c = JobController(GRID, [JobSpec(0, 6)], poll_ms=math.inf)
    c.on_timer(0.0)
    c.handle(ASSIGN, assignment(5, robot=3, cell=6), 1.0)
    c.handle(ASSIGN, assignment(0, robot=3, cell=7), 1.0)
    assert c.ignored == {"unknown_assignment": 1, "assignment_wrong_cell": 1}
    assert c.records()[0].assignments == ()


# -- completions ----------------------------------------------------------------


def test_done_recorded_once_and_repeat_is_idempotent() -> None:
    c = JobController(GRID, [JobSpec(0, 6)], poll_ms=math.inf)
    c.on_timer(0.0)
    c.handle(DONE, done(0, robot=3, cell=6, tick=12), 400.0)
    c.handle(DONE, done(0, robot=3, cell=6, tick=13, term=2), 450.0)  # a resend, a new leader
    rec = c.records()[0]
    assert rec.done == Done(robot=3, tick=12, ms=400.0)
    assert not rec.duplicated and rec.latency_ms == 400.0
    s = c.summary()
    assert (s["jobs_done"], s["jobs_duplicated"], s["jobs_open"]) == (1, 0, 0)
    assert c.done()
    assert c.deadline() is None  # done: nothing more to send, even unacknowledged


def test_done_by_another_robot_marks_duplicated() -> None:
    c = JobController(GRID, [JobSpec(0, 6)], poll_ms=math.inf)
    c.on_timer(0.0)
    c.handle(DONE, done(0, robot=3, cell=6), 400.0)
    c.handle(DONE, done(0, robot=4, cell=6), 410.0)
    rec = c.records()[0]
    assert rec.duplicated and rec.done == Done(3, 10, 400.0)
    assert c.summary()["jobs_duplicated"] == 1 and c.summary()["jobs_done"] == 1


def test_unknown_done_counted_and_ignored() -> None:
    c = JobController(GRID, [JobSpec(0, 6), JobSpec(1, 7, release_ms=500.0)], poll_ms=math.inf)
    c.on_timer(0.0)
    c.handle(DONE, done(77, robot=3, cell=6), 1.0)
    c.handle(DONE, done(1, robot=3, cell=7), 2.0)  # known but never published
    assert c.unknown_done == 2 and c.summary()["unknown_done"] == 2
    assert c.records()[1].done is None and c.summary()["jobs_done"] == 0


def test_unconfirmed_or_wrong_cell_done_ignored() -> None:
    c = JobController(GRID, [JobSpec(0, 6)], poll_ms=math.inf)
    c.on_timer(0.0)
    c.handle(DONE, done(0, robot=3, cell=6, term=-1), 1.0)  # the robot's own report
    c.handle(DONE, done(0, robot=3, cell=2), 2.0)
    assert c.ignored == {"unconfirmed_done": 1, "done_wrong_cell": 1}
    assert c.records()[0].done is None and not c.done()


# -- bad input ------------------------------------------------------------------


def test_truncated_and_padded_ack_dropped_and_counted() -> None:
    c = JobController(GRID, [JobSpec(0, 6)], poll_ms=math.inf)
    c.on_timer(0.0)
    good = ack(0, reason="fine")
    c.handle(ACK, good[:-2], 1.0)
    c.handle(ACK, good + b"\x00", 1.0)
    c.handle(ACK, done(0, 3, 6), 1.0)  # another type's fingerprint
    c.handle(ACK, b"", 1.0)
    assert c.wire.dropped == {"payload": 4} and c.wire.decoded == 0
    assert c.records()[0].acked_ms is None
    c.handle(ACK, good, 2.0)
    assert c.wire.decoded == 1 and c.records()[0].acked_ms == 2.0
    assert c.summary()["wire_dropped"] == 4


def test_other_channels_ignored_without_decoding() -> None:
    c = JobController(GRID, [JobSpec(0, 6)], poll_ms=math.inf)
    out = c.on_timer(0.0)
    assert c.handle(JOBS, out[0].data, 1.0) == []  # our own publication, looped back
    assert c.handle("DIRAC_Z0_TICK_ACK", b"junk", 1.0) == []
    assert c.handle("SOMETHING_ELSE", b"junk", 1.0) == []
    assert c.wire.decoded == 0 and c.wire.dropped == {} and c.ignored == {}


@settings(max_examples=300, deadline=None)
@given(st.sampled_from([ACK, DONE, ASSIGN]), st.binary(max_size=80))
def test_random_bytes_never_crash(channel: str, data: bytes) -> None:
    c = JobController(GRID, [JobSpec(0, 6)], poll_ms=math.inf)
    c.on_timer(0.0)
    assert c.handle(channel, data, 1.0) == []
    assert c.wire.decoded + c.wire.dropped_total == 1
    c.summary()
    c.records()


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=1, max_size=40), st.integers(0, 60))
def test_garbled_valid_ack_never_crashes(noise: bytes, at: int) -> None:
    good = ack(0, reason="ok")
    at = min(at, len(good))
    data = good[:at] + noise + good[at + len(noise) :]
    c = JobController(GRID, [JobSpec(0, 6)], poll_ms=math.inf)
    c.on_timer(0.0)
    c.handle(ACK, data, 1.0)
    assert c.wire.decoded + c.wire.dropped_total == 1
    assert c.deadline() in (None, 200.0)


# -- a scripted run -------------------------------------------------------------


def test_scripted_run_summary_and_deadlines_exact() -> None:
    jobs = [JobSpec(0, 0, 1, 0.0), JobSpec(1, 2, 0, 100.0), JobSpec(2, 3, 2, 100.0)]
    c = JobController(GRID, jobs, retransmit_ms=200.0, poll_ms=math.inf)
    assert c.deadline() == 0.0
    assert sent(c.on_timer(0.0)) == [(0, 0, 1, 0)]
    assert c.deadline() == 100.0
    assert sent(c.on_timer(100.0)) == [(1, 2, 0, 0), (2, 3, 2, 0)]
    assert c.deadline() == 200.0
    c.handle(ACK, ack(0), 150.0)
    assert c.deadline() == 300.0
    assert c.on_timer(200.0) == []
    assert sent(c.on_timer(300.0)) == [(1, 2, 0, 1), (2, 3, 2, 1)]
    assert c.deadline() == 500.0
    c.handle(ACK, ack(1), 310.0)
    assert c.deadline() == 500.0
    c.handle(ACK, ack(2, m.job_ack_t.DUPLICATE), 320.0)
    assert c.deadline() is None
    mid = c.summary()
    assert mid["jobs_open"] == 3 and mid["latency_mean_ms"] is None and mid["latency_p95_ms"] is None
    c.handle(DONE, done(0, robot=1, cell=0), 400.0)  # latency 400
    c.handle(DONE, done(1, robot=2, cell=2), 600.0)  # 500
    assert not c.done()
    c.handle(DONE, done(2, robot=1, cell=3), 1100.0)  # 1000
    assert c.done()
    s = c.summary()
    assert s == {
        "jobs_total": 3,
        "jobs_published": 3,
        "jobs_acked": 3,
        "jobs_refused": 0,
        "jobs_assigned": 0,
        "jobs_done": 3,
        "jobs_duplicated": 0,
        "jobs_open": 0,
        "retransmissions": 2,
        "unknown_done": 0,
        "wire_dropped": 0,
        "latency_mean_ms": pytest.approx(1900.0 / 3),
        "latency_p95_ms": pytest.approx(950.0),  # linear: 500 + 0.9 * (1000 - 500)
    }
    r = c.records()
    assert [r[i].attempts for i in range(3)] == [1, 2, 2]
    assert [r[i].latency_ms for i in range(3)] == [400.0, 500.0, 1000.0]


def test_records_are_snapshots() -> None:
    c = JobController(GRID, [JobSpec(0, 6)], poll_ms=math.inf)
    c.on_timer(0.0)
    before = c.records()[0]
    c.handle(ASSIGN, assignment(0, 3, 6), 1.0)
    assert before.assignments == () and c.records()[0].assignments == (Assignment(3, 1, 4),)


def test_held_job_polled_until_done():
    """A held job is published again every poll_ms until its completion is
    confirmed, so a lost confirmation is asked for again; then it stops."""
    c = JobController(GRID, [JobSpec(0, 6)], retransmit_ms=200.0, poll_ms=1000.0)
    assert len(c.on_timer(0.0)) == 1
    c.handle(ACK, ack(0, m.job_ack_t.ACCEPTED), 10.0)
    assert c.deadline() == 1000.0
    assert c.on_timer(999.0) == []
    (again,) = c.on_timer(1000.0)
    assert m.job_t.decode(again.data).attempt == 1
    c.handle(DONE, done(0, robot=3, cell=6), 1100.0)
    assert c.deadline() is None


def test_held_says_what_the_controller_heard_of_the_job():
    """``held`` tells a leader that lost its zone's state whether the job may
    already be a robot's (it quarantines it then, see ZoneState.hold)."""
    c = JobController(GRID, [JobSpec(0, 6)], retransmit_ms=200.0, poll_ms=1000.0)
    (first,) = c.on_timer(0.0)
    (retry,) = c.on_timer(200.0)
    c.handle(ACK, ack(0, m.job_ack_t.ACCEPTED), 210.0)
    (poll,) = c.on_timer(1210.0)
    c.handle(ASSIGN, assignment(0, robot=4, cell=6), 1300.0)
    (again,) = c.on_timer(2210.0)
    got = [m.job_t.decode(p.data).held for p in (first, retry, poll, again)]
    assert got == [m.job_t.NEW, m.job_t.NEW, m.job_t.ACCEPTED, m.job_t.ASSIGNED]


def test_poll_ms_must_be_positive():
    with pytest.raises(ValueError, match="poll_ms"):
        JobController(GRID, [JobSpec(0, 6)], poll_ms=0)


# -- zones: a job goes to the zone holding its cell ----------------------------


def test_each_job_on_the_channel_of_the_zone_holding_its_cell() -> None:
    layout = ZoneLayout(GRID.height, GRID.width, 1, 2, 1)
    cells = [c for c in range(GRID.height * GRID.width) if GRID.is_free(c)]
    west = next(c for c in cells if layout.owner(c) == 0)
    east = next(c for c in cells if layout.owner(c) == 1)
    c = JobController(GRID, [JobSpec(0, west), JobSpec(1, east)], poll_ms=math.inf, layout=layout)
    out = c.on_timer(0.0)
    assert [(p.channel, m.job_t.decode(p.data).job_id) for p in out] == [("DIRAC_Z0_JOBS", 0), ("DIRAC_Z1_JOBS", 1)]


def test_zones_of_another_map_are_refused() -> None:
    with pytest.raises(ValueError, match="zones of a 9x9 map"):
        JobController(GRID, [], layout=ZoneLayout(9, 9, 3, 3, 1))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 2000), min_size=1, max_size=12), st.data())
def test_timer_sends_what_a_pass_over_every_job_finds_due(releases: list[int], data) -> None:
    """``on_timer`` takes the due jobs off its heap: exactly those a pass
    over every job finds due (release, retransmission or poll), in id order,
    whatever acks, assignments and dones came between the calls."""
    free = [c for c in range(12) if c != 5]
    specs = [JobSpec(i, free[i % len(free)], release_ms=float(r)) for i, r in enumerate(releases)]
    ctl = JobController(GRID, specs, retransmit_ms=150.0, poll_ms=400.0)
    now = 0.0
    for _ in range(data.draw(st.integers(1, 25))):
        now += data.draw(st.sampled_from([0.0, 1.0, 50.0, 150.0, 400.0, 700.0]))
        states = list(ctl._jobs.values())
        due = [s.job.job_id for s in states if (d := ctl._due(s)) is not None and now >= d]
        attempts = {s.job.job_id: s.attempts for s in states}
        out = ctl.on_timer(now)
        assert [j for j, _, _, _ in sent(out)] == due
        assert [a for _, _, _, a in sent(out)] == [attempts[j] for j in due]
        published = [s.job.job_id for s in states if s.published_ms is not None]
        if published:
            j = data.draw(st.sampled_from(published))
            cell = specs[j].cell
            heard = data.draw(st.sampled_from([None, (ACK, ack(j)), (ASSIGN, assignment(j, 1, cell)),
                                               (DONE, done(j, 1, cell))]))
            if heard is not None:
                ctl.handle(*heard, now)
        d = ctl.deadline()
        pending = [t for s in ctl._jobs.values() if (t := ctl._due(s)) is not None]
        assert d == (min(pending) if pending else None)
