"""A zone leader's membership (dirac/protocol/leader_members.py): joiners,
robots heard of too late or in another term, restarted robots joining."""
import dirac_msgs as m
import pytest

from dirac.protocol.leader import COLLECT
from test_leader import CFG, GRID, TERM, ack, msgs, run_round, started_leader, state


def test_a_joiner_far_outside_the_band_is_ignored():
    ldr = started_leader()
    far = state(3, GRID.cell(0, 7), 0)  # column 7: zone 1 only
    sn, _ = run_round(ldr, 310.0, [state(1, 9, 0), far])
    assert [s.robot_id for s in sn.states] == [1]


def test_a_robot_heard_too_late_for_a_round_is_expected_in_the_next():
    """Its state came after the decision (lost or slow first states): it
    stands in the band, so the next round waits for it and blocks its cell."""
    ldr = started_leader()
    t0 = ldr.opened_at
    ldr.handle("DB_UPDATE", state(1, 9, 0), t0)
    (sn,) = msgs(ldr.on_timer(t0 + CFG.join_wait_ms), "SNAPSHOT")
    assert [s.robot_id for s in sn.states] == [1]
    ldr.handle("DB_UPDATE", state(4, 17, 0), t0 + CFG.join_wait_ms + 1)  # robot 4, never heard of
    ldr.handle("TICK_ACK", ack(1, 0, sn.digest, 9), t0 + 20)
    ldr.on_timer(t0 + CFG.round_ms)
    assert ldr.phase == COLLECT and 4 in ldr.expected
    out = ldr.handle("DB_UPDATE", state(1, 9, 1), ldr.opened_at)
    (sn,) = msgs(out + ldr.on_timer(ldr.opened_at + CFG.state_timeout_ms), "SNAPSHOT")  # robot 4 silent
    assert (4, 17) in list(zip(sn.dead, sn.dead_cells))


def test_a_joining_robot_blocks_its_cell_until_it_reports():
    """A restarted robot stands where it stands: the next round treats it as
    a silent member (its cell blocked) even if the zone forgot it."""
    ldr = started_leader()
    run_round(ldr, 310.0, [state(1, 9, 0)])
    j = m.join_request_t()
    j.robot_id, j.zone, j.cell, j.committed_tick, j.incarnation = 3, 0, 10, -1, 1
    (r,) = msgs(ldr.handle("JOIN", j, 420.0), "RESYNC")
    assert r.robot_id == 3 and r.snapshot.tick == 0
    assert ldr.phase == COLLECT and 3 in ldr.expected
    out = ldr.handle("DB_UPDATE", state(1, 9, 1), 420.0)
    out += ldr.on_timer(ldr.opened_at + CFG.state_timeout_ms)  # robot 3 says nothing this round
    (sn,) = msgs(out, "SNAPSHOT")
    assert (3, 10) in list(zip(sn.dead, sn.dead_cells))


@pytest.mark.parametrize("term, tick", [(TERM - 1, 0), (TERM, -1), (TERM, 7)])
def test_a_robot_never_heard_whose_state_misfits_the_round_is_expected_and_blocked(term, tick):
    """Its state is of another term or tick (a joiner's first word; its
    states of this round lost): it stands in the band all the same, so the
    zone must not plan into its cell (sweep seed 9511: a collision at tick 5)."""
    ldr = started_leader()
    t0 = ldr.opened_at
    ldr.handle("DB_UPDATE", state(1, 9, 0), t0)
    stray = state(3, 11, tick)
    stray.term = term
    ldr.handle("DB_UPDATE", stray, t0 + 1)
    assert 3 in ldr.state.cells  # listed from its committed tick + 2, blocked till then (in the core)
    out = ldr.on_timer(t0 + CFG.state_timeout_ms)  # robot 3 stays silent
    (sn,) = msgs(out, "SNAPSHOT")
    assert [s.robot_id for s in sn.states] == [1]
    assert list(zip(sn.dead, sn.dead_cells)) == [(3, 11)]


def test_a_stray_state_from_outside_the_band_seats_nobody():
    ldr = started_leader()
    far = state(3, GRID.cell(0, 7), 0)
    far.term = TERM - 1
    ldr.handle("DB_UPDATE", far, ldr.opened_at)
    assert 3 not in ldr.expected and 3 not in ldr.state.cells
