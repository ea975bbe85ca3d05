"""A zone leader's summary to the super-leader (dirac/protocol/summary.py)."""
import dirac_msgs as m

from dirac.protocol.summary import epoch_counts, zone_summary
from dirac.protocol.leader import COLLECT
from test_leader import CFG, GRID, run_round, started_leader, state


def test_counts_home_robots_and_vouches_only_for_those_heard_lately():
    ldr = started_leader()
    run_round(ldr, 310.0, [state(1, 9, 0), state(2, 10, 0, status=m.agent_state_t.ON_JOB)])
    now = ldr.opened_at
    s = zone_summary(ldr, now, undecided=False)
    assert (s.zone, s.population, list(s.home_robots)) == (0, 2, [1, 2])
    assert (s.epoch, s.idle) == (-1, 0)  # balancing counts: the latest epoch's, none yet
    ldr.epoch_counts = epoch_counts(ldr)  # as at an epoch's commit
    s = zone_summary(ldr, now, undecided=False)
    assert (s.epoch, s.idle, list(s.idle_robots)) == (ldr.tick, 1, [1])
    later = zone_summary(ldr, now + CFG.confidence_ms + 100, undecided=False)
    assert list(later.home_robots) == [] and later.population == 2  # silent: not vouched for


def test_a_robot_heard_but_not_listed_is_vouched_for_and_undecided_states_count():
    """A robot one tick ahead through its other zone is static here, never
    listed in a snapshot (first heard of: listed from its committed tick + 2):
    heard lately, standing in the zone, it counts. A member's state of a round
    not decided yet counts in the population."""
    ldr = started_leader()
    ldr.handle("DB_UPDATE", state(3, GRID.cell(2, 2), 0, committed=0), ldr.opened_at)  # static: ahead
    s = zone_summary(ldr, ldr.opened_at, undecided=False)
    assert list(s.home_robots) == [3] and s.population == 0
    assert zone_summary(ldr, ldr.opened_at, undecided=True).population == 0  # not listed yet
    ldr.handle("DB_UPDATE", state(4, GRID.cell(2, 1), 0), ldr.opened_at)  # due in this round
    assert ldr.phase == COLLECT and zone_summary(ldr, ldr.opened_at, undecided=True).population == 1


def test_a_recovering_leader_reports_past_its_floor_and_no_round_without_one():
    """Recovering, it reports the round it will start past; named knowing
    nothing (floorless), round -1: its stale snapshot's round is not the
    zone's (sweep seed 7807)."""
    from dirac.protocol.leader import ZoneLeader
    from test_leader import LAYOUT, TERM

    def recovering(**kw):
        return ZoneLeader(0, 0, TERM, GRID, LAYOUT, CFG, {0: (0, TERM)}, None, -1, 0.0, lambda: 0, vacant={1}, **kw)

    assert zone_summary(recovering(floor=40), 0.0, undecided=True).tick == 41
    assert zone_summary(recovering(floorless=True), 0.0, undecided=True).tick == -1
