"""A zone leader's recovery (dirac/protocol/leader_recovery.py): it starts
from the freshest snapshot anyone offers, and after a failover with no
previous leader known it waits its whole span for one (sweep seed 8489);
named from outside a zone never led, it has nobody to wait for."""
import dirac_msgs as m

from dirac.protocol import snapshot as snap
from dirac.protocol.leader import RECOVER, WAIT, ZoneLeader
from test_leader import CFG, GRID, LAYOUT, TERM, state


def leader(unknown_past: bool, latest=None, cell: int = 0, previous: int | None = None) -> ZoneLeader:
    return ZoneLeader(0, 0, TERM, GRID, LAYOUT, CFG, {0: (0, TERM)}, latest, -1, 0.0, lambda: cell,
                      vacant={1}, unknown_past=unknown_past, previous=previous)


def handover(robot: int, tick: int) -> m.resync_response_t:
    r = m.resync_response_t()
    r.robot_id, r.zone, r.leader_id, r.term, r.tick = robot, 0, 0, TERM, tick
    r.accepted, r.snapshot, r.handover = True, snap.build(0, robot, TERM - 1, tick, [], [], [], [], [], []), 1
    return r


def test_every_member_answered_ends_a_plain_recovery_at_once():
    ldr = leader(unknown_past=False, latest=snap.build(0, 0, TERM - 1, 4, [state(0, 9, 4)], [], [], [], [], []))
    ldr.on_timer(0.0)
    ldr.handle("DB_UPDATE", state(0, 9, ldr.tick, committed=4), 1.0)
    ldr.on_timer(2.0)
    assert ldr.phase == WAIT and ldr.tick == 4


def test_after_a_failover_with_no_previous_known_it_waits_for_whoever_led_last():
    ldr = leader(unknown_past=True, latest=snap.build(0, 0, TERM - 1, 4, [state(0, 9, 4)], [], [], [], [], []))
    ldr.on_timer(0.0)
    ldr.handle("DB_UPDATE", state(0, 9, ldr.tick, committed=4), 1.0)
    ldr.on_timer(2.0)
    assert ldr.phase == RECOVER  # its own state is all it heard: not enough
    ldr.handle("RECOVER_STATE", handover(2, 20), 50.0)  # a restarted leader of the zone offers round 20
    ldr.on_timer(2 * CFG.state_timeout_ms)
    assert ldr.phase != RECOVER and ldr.tick == 21  # it opened round 21: 5-20 are not run again


def test_a_member_that_has_left_the_zone_is_not_waited_for():
    """Robot 3 was in the snapshot recovered from, and has since left the
    zone: its state from outside the band ends the wait for it (10 robots,
    seed 0: a leader named for the zone it had just left waited 1.8 s for
    itself)."""
    latest = snap.build(0, 0, TERM - 1, 4, [state(0, 9, 4), state(3, 10, 4)], [], [], [], [], [])
    ldr = leader(unknown_past=False, latest=latest)
    ldr.on_timer(0.0)
    ldr.handle("DB_UPDATE", state(0, 9, ldr.tick, committed=4), 1.0)
    ldr.on_timer(2.0)
    assert ldr.phase == RECOVER and ldr.expected == {0, 3}
    outside = GRID.cell(2, 7)
    assert not LAYOUT.in_band(0, outside)
    ldr.handle("DB_UPDATE", state(3, outside, ldr.tick, committed=4), 3.0)
    ldr.on_timer(4.0)
    assert ldr.phase == WAIT and ldr.tick == 4 and 3 not in ldr.state.cells


def ticks(out) -> list[m.tick_t]:
    return [m.tick_t.decode(o.data) for o in out if getattr(o, "channel", "").endswith("GLOBAL_TICK")]


def test_a_resent_recovery_tick_asks_only_whom_it_lacks():
    """Not robot 3, heard, whose last round is the snapshot's; robot 5, heard,
    executed round 5, past the freshest snapshot held (4): it is asked again
    until its fresher snapshot comes; robot 0, unheard, is asked."""
    latest = snap.build(0, 0, TERM - 1, 4, [state(0, 9, 4), state(3, 10, 4), state(5, 11, 4)], [], [], [], [], [])
    ldr = leader(unknown_past=False, latest=latest)
    (first,) = ticks(ldr.on_timer(0.0))
    assert first.tick == 5 and list(first.members) == [0, 3, 5]
    ldr.handle("DB_UPDATE", state(3, 10, 5, committed=4), 1.0)
    ldr.handle("DB_UPDATE", state(5, 11, 5, committed=5), 1.0)
    (again,) = ticks(ldr.on_timer(ldr.resend_at))
    assert again.tick == 5 and list(again.members) == [0, 5]
    r = handover(5, 5)
    r.handover, r.snapshot = 0, snap.build(0, 0, TERM - 1, 5, [state(5, 11, 5)], [], [], [], [], [])
    ldr.handle("RECOVER_STATE", r, 2.0)
    assert ldr.best.tick == 5
    (third,) = ticks(ldr.on_timer(ldr.resend_at))
    assert list(third.members) == [0]


OUTSIDE = GRID.cell(2, 7)  # in zone 1's band only


def test_an_outsider_named_to_a_zone_never_led_does_not_wait_out_its_recovery():
    """Nobody can answer: no robot was reported in the zone, none holds a
    snapshot of it, and the leader is not in it (a launch of 10 robots held
    the fleet 2 s at tick 2 for such a zone, p99 687 ms)."""
    assert not LAYOUT.in_band(0, OUTSIDE)
    ldr = leader(unknown_past=False, cell=OUTSIDE)
    ldr.on_timer(0.0)
    assert ldr.phase == WAIT and ldr.tick == -1
    assert [t.tick for t in ticks(ldr.on_timer(CFG.round_ms))] == [0]  # its first round, paced


def test_a_leader_in_its_zone_or_with_a_past_still_waits_for_an_answer():
    for ldr in (leader(unknown_past=False),  # its own state comes
                leader(unknown_past=False, cell=OUTSIDE, previous=7),  # the previous leader may hand over
                leader(unknown_past=True, cell=OUTSIDE),  # after a failover: whoever led last
                leader(unknown_past=False, cell=OUTSIDE, latest=snap.build(0, 0, TERM - 1, 4, [], [], [], [], [], []))):
        ldr.on_timer(0.0)
        ldr.on_timer(2 * CFG.state_timeout_ms - 1)
        assert ldr.phase == RECOVER
