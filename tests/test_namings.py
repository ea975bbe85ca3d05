"""Leader namings as a robot follows them (dirac/protocol/namings.py):
which super-leader's word counts, and the floor a named leader starts past."""
import dirac_msgs as m

from test_node import CFG, assign, node


def test_a_leader_renamed_itself_keeps_the_jobs_it_heard_and_had_not_decided():
    """Zone-scoped sweep seed 9400: a job whose zone state died with its
    only robot came back on the controller's poll, and its leader, renamed
    at once, dropped it; the next poll was 1.5 s away."""
    n = node(robot=1)
    n.start(0.0)
    n.handle("DIRAC_Z0_LEADER", assign(0, 1, (2 << 24) | 1, 2, tick=10), 1.0)
    first = n.leading[0]
    job = m.job_t()
    job.job_id, job.cell = 7, 9
    first.jobs.new_jobs[7] = job
    n.handle("DIRAC_Z0_LEADER", assign(0, 1, (2 << 24) | 2, 2, tick=12), 2.0)
    again = n.leading[0]
    assert again is not first and again.term == (2 << 24) | 2
    assert again.jobs.new_jobs == {7: job}
    n.handle("DIRAC_Z0_LEADER", assign(0, 2, (2 << 24) | 3, 2, tick=14), 3.0)
    assert 0 not in n.leading  # another robot leads: it hears the job from the controller


def test_a_later_super_leader_overrules_an_earlier_ones_naming_even_with_a_lower_term():
    """Super-leader 4 named robot 2 twice (terms 9, 10); robot 2 heard only
    the first, and super-leader 5 learnt term 9 from its summaries: robot 1,
    which heard term 10, must follow term 9 (sweep seed 3971)."""
    n = node(robot=1)
    n.start(0.0)
    t9, t10 = (4 << 24) | 9, (4 << 24) | 10
    n.handle("DIRAC_Z0_LEADER", assign(0, 2, t9, 4), 1.0)
    n.handle("DIRAC_Z0_LEADER", assign(0, 2, t10, 4), 2.0)
    assert n.leaders[0] == (2, t10)
    n.handle("DIRAC_Z0_LEADER", assign(0, 2, t9, 4), 3.0)  # super-leader 4 again: older
    assert n.leaders[0] == (2, t10)
    n.handle("DIRAC_Z0_LEADER", assign(0, 2, t9, 5), 4.0)
    assert n.leaders[0] == (2, t9) and n.named_by[0] == 5
    n.handle("DIRAC_Z0_LEADER", assign(0, 2, t10, 4), 5.0)  # the old naming, late: stale
    assert n.leaders[0] == (2, t9)


def test_a_same_term_reannounced_by_a_later_super_leader_is_endorsed_not_retaken():
    n = node(robot=1)
    n.start(0.0)
    t9, t10 = (4 << 24) | 9, (4 << 24) | 10
    n.handle("DIRAC_Z0_LEADER", assign(0, 2, t10, 4), 1.0)
    n.handle("DIRAC_Z0_LEADER", assign(0, 2, t10, 5), 2.0)
    assert n.leaders[0] == (2, t10) and n.named_by[0] == 5 and n.super_term_seen == 5
    n.handle("DIRAC_Z0_LEADER", assign(0, 2, t9, 5), 3.0)  # super-leader 5's older word, reordered
    assert n.leaders[0] == (2, t10)


def test_named_with_no_floor_after_a_failover_it_starts_past_what_the_zone_can_have_run():
    """The super-leader knew nothing of the zone: the zone was heard at
    round 46 at t = 1000 ms, rounds open round_ms apart, so by t = 3600 ms
    anyone can have opened rounds up to 46 + 26 + 1 (sweep seed 7630)."""
    n = node(robot=1, cell=9)
    n.start(0.0)
    n.agent.seen.saw(0, 46, 1000.0)
    n.handle("DIRAC_Z0_LEADER", assign(0, 1, (3 << 24) | 1, 3), 3600.0)
    ldr = n.leading[0]
    assert ldr.tick == 0 and ldr.floor == 46 + 26 + 1  # its recovery tick: what it knows; the floor kept
    n.on_timer(ldr.deadline)  # recovery over, nobody answered (no hand-over): past the floor
    assert ldr.phase != "recover" and ldr.tick == 46 + 26 + 1  # its first round: the one after
    first = node(robot=1, cell=9)  # in the first term, -1 is the fleet's start
    first.start(0.0)
    first.agent.seen.saw(0, 46, 1000.0)
    first.handle("DIRAC_Z0_LEADER", assign(0, 1, (1 << 24) | 1, 1), 3600.0)
    assert first.leading[0].tick == 0


def test_named_with_no_floor_and_knowing_nothing_it_waits_for_a_re_announcement():
    """Restarted, it has heard of no round of the zone: its recovery waits
    for the super-leader's re-announcement, whose floor it starts past
    (sweep seed 1458: round 22 of zone 7 run twice)."""
    from dirac.protocol.leader import FLOOR_WAIT_BEATS, RECOVER
    n = node(robot=1, cell=9)
    n.start(0.0)
    term = (3 << 24) | 1
    n.handle("DIRAC_Z0_LEADER", assign(0, 1, term, 3), 1000.0)
    ldr = n.leading[0]
    assert ldr.floorless and ldr.deadline == 1000.0 + FLOOR_WAIT_BEATS * CFG.heartbeat_ms
    n.on_timer(1000.0 + 2 * CFG.state_timeout_ms + 1)  # a plain recovery would be over
    assert ldr.phase == RECOVER
    n.handle("DIRAC_Z0_LEADER", assign(0, 1, term, 3, tick=30), 1500.0)
    assert not ldr.floorless and ldr.raised == 30
    n.on_timer(ldr.deadline)
    assert ldr.phase != RECOVER and ldr.tick == 30  # its first round: 31
    n.on_timer(1500.0 + 2 * CFG.state_timeout_ms)
    assert ldr.phase != RECOVER and ldr.tick >= 30


def test_named_with_no_floor_knowing_the_zone_only_from_before_a_restart():
    """Restarted, its disk says the zone was at round 50 at t = 8600 ms: with
    no floor from a re-announcement, it starts past all the zone can have run
    since (sweep seed 26314: the super-leader was itself, knew no more, and
    round 51 was run twice); a re-announcement's floor, fresher, wins."""
    from dirac.protocol.leader import RECOVER
    term = (3 << 24) | 1
    bound = 50 + 44 + 1  # by t = 13,000 ms
    for floor in (None, 60):
        n = node(robot=1, cell=9)
        n.start(0.0)
        n.agent.seen_before.saw(0, 50, 8600.0)
        n.handle("DIRAC_Z0_LEADER", assign(0, 1, term, 3), 13_000.0)
        ldr = n.leading[0]
        assert ldr.floorless and ldr.fallback == bound
        if floor is not None:
            n.handle("DIRAC_Z0_LEADER", assign(0, 1, term, 3, tick=floor), 13_100.0)
        n.on_timer(ldr.deadline)
        assert ldr.phase != RECOVER and ldr.tick == (bound if floor is None else floor)


def naming(zone, leader, term, super_term, tick, previous=-1):
    a = m.leader_assignment_t()
    a.super_term, a.zone, a.leader_id, a.leader_term, a.tick = super_term, zone, leader, term, tick
    a.previous_leader_id, a.handover_tick = previous, -1
    return a.encode()


def test_named_after_a_failover_it_starts_past_the_rounds_it_knows_the_zone_ran():
    """The super-leader that knew the zone's last rounds died with its
    leader, and names a successor past round 60; the successor heard of
    round 66 itself, and leads the neighbour zone 1, which finished round
    70: the zone can have run round 71 (sweep seed 638: round 66 of zone 5
    run twice)."""
    n = node(robot=1, cell=9)
    n.start(0.0)
    n.agent.seen.saw(0, 66, 1000.0)
    n.handle("DIRAC_Z0_LEADER", naming(0, 1, (3 << 24) | 1, 3, 60), 1200.0)
    assert n.leading[0].floor == 66
    n.handle("DIRAC_Z1_LEADER", naming(1, 1, (3 << 24) | 2, 3, 70), 1300.0)
    nbr = n.leading[1]
    n.on_timer(nbr.deadline)
    assert nbr.phase == "wait" and nbr.tick == 70  # it finished round 70
    n.handle("DIRAC_Z0_LEADER", naming(0, 1, (3 << 24) | 3, 3, 60), 1400.0)
    assert n.leading[0].floor == 71
    handed = node(robot=1, cell=9)  # a previous leader to hand over: the floor as named
    handed.start(0.0)
    handed.agent.seen.saw(0, 66, 1000.0)
    handed.handle("DIRAC_Z0_LEADER", naming(0, 1, (3 << 24) | 1, 3, 60, previous=2), 1200.0)
    assert handed.leading[0].floor == 60
    first = node(robot=1, cell=9)  # the fleet's first term: no failover, the floor as named
    first.start(0.0)
    first.agent.seen.saw(0, 66, 1000.0)
    first.handle("DIRAC_Z0_LEADER", naming(0, 1, (1 << 24) | 1, 1, 60), 1200.0)
    assert first.leading[0].floor == 60
