"""Super-leader elections, its majority, zone-leader elections, balancing
(dirac/protocol/superleader.py)."""
import math

import dirac_msgs as m
import pytest

from dirac.protocol.config import ProtocolConfig
from dirac.protocol.io import Publish
from dirac.protocol.superleader import STALE_TICKS as STALE, VACANT, SuperLeader
from dirac.protocol.voter import Voter
from dirac.protocol.wire import decode
from dirac.world.zones import ZoneLayout

CFG = ProtocolConfig()
LEASE_ROUNDS = math.ceil(CFG.lease_ms / CFG.round_ms) + 1
LAYOUT = ZoneLayout(30, 30, 3, 3, 1)
T1, T2 = 1 << 24, 2 << 24  # leader terms named by super-leader terms 1 and 2: T1 | n


def msgs(outputs, channel_end):
    return [decode(o.channel, o.data) for o in outputs if isinstance(o, Publish) and o.channel.endswith(channel_end)]


def elect(voters, candidate, now, reachable=None):
    """Run one candidacy: its request to every reachable voter, their votes back."""
    reqs = msgs(voters[candidate].on_timer(now), "VOTE_REQUEST")
    if not reqs:
        return None
    (req,) = reqs
    for v in voters:
        if v.me != candidate and (reachable is None or v.me in reachable):
            for vote in msgs(v.on_request(req, now), "SUPER_VOTE"):
                voters[candidate].on_vote(vote, now)
    return req.super_term


def test_a_super_leader_steps_down_for_a_newer_term():
    voters = [Voter(i, 3, CFG, 0.0) for i in range(3)]
    elect(voters, 0, voters[0].deadline())
    h = m.heartbeat_t()
    h.robot_id, h.term = 1, 5
    voters[0].on_heartbeat(h, 2000.0)
    assert voters[0].elected is None and voters[0].super_id == 1


def summary(zone, leader, term, now, pop=5, cand=-1, cand_d=-1, lead_d=0, idle=0, open_jobs=0, epoch=-1):
    s = m.zone_summary_t()
    s.epoch = epoch
    s.zone, s.leader_id, s.term, s.population, s.stamp = zone, leader, term, pop, int(now)
    s.home_robots = [100 * zone + i for i in range(pop)]  # distinct robots per zone
    s.n_home = pop
    s.candidate_id, s.candidate_dist4, s.leader_dist4 = cand, cand_d, lead_d
    s.idle, s.open_jobs, s.idle_robots, s.n_idle = idle, open_jobs, list(range(idle)), idle
    return s


def report(robot, zone, dist4, now):
    r = m.election_report_t()
    r.robot_id, r.zone, r.centroid_dist4 = robot, zone, dist4
    return r


def test_names_the_reporter_closest_to_the_centroid_after_its_grace():
    sl = SuperLeader(0, 1, 5, LAYOUT, CFG, 0.0)  # 3 reporters of 5: a majority
    for robot, d in ((3, 50), (5, 8), (4, 8)):
        sl.on_report(report(robot, 4, d, 0.0), 0.0)
    assert msgs(sl.on_timer(0.0), "_LEADER") == []  # in its grace: old leases may run
    t = sl.grace_until
    for robot, d in ((3, 50), (5, 8), (4, 8)):
        sl.on_report(report(robot, 4, d, t), t)
    assert msgs(sl.on_timer(t), "_LEADER") == []  # the first naming waits for every robot's report
    for robot in (1, 2):  # (robots 1 and 2 stand in zone 0)
        sl.on_report(report(robot, 0, 99, t), t)
    named = {a.zone: a for a in msgs(sl.on_timer(t + CFG.heartbeat_ms), "_LEADER")}
    assert named[4].leader_id == 4  # tie on distance: the lower id
    assert named[4].leader_term >> 24 == 1  # term: the super-leader's, then a sequence
    assert sorted(named) == list(range(9)) and named[0].leader_id == 1
    assert all(named[z].leader_id == VACANT for z in named if z not in (0, 4))


def test_the_first_naming_waits_for_every_robot_no_longer_than_its_bound():
    from dirac.protocol.superleader import STARTUP_WAIT_MS
    sl = SuperLeader(0, 1, 5, LAYOUT, CFG, 0.0)
    t = sl.grace_until
    for robot, d in ((3, 50), (5, 8), (4, 8)):  # robots 1 and 2 never report (down)
        sl.on_report(report(robot, 4, d, t + STARTUP_WAIT_MS - 100), t + STARTUP_WAIT_MS - 100)
    assert msgs(sl.on_timer(t + STARTUP_WAIT_MS - 1), "_LEADER") == []
    named = {a.zone: a for a in msgs(sl.on_timer(t + STARTUP_WAIT_MS + CFG.heartbeat_ms), "_LEADER")}
    assert named[4].leader_id == 4


def test_lease_only_with_a_majority_of_distinct_robots():
    sl = SuperLeader(0, 1, 10, LAYOUT, CFG, 0.0)
    t = sl.grace_until + 1
    sl.leaders[4] = (7, T1 | 99)
    sl.elected_at = -1e9  # its votes are old news
    assert msgs(sl.on_summary(summary(4, 7, T1 | 99, t, pop=5), t), "LEASE") == []  # 5 of 10 is no majority
    r = report(400, 2, 9, t)  # a robot of zone 4 reporting too is no sixth robot
    sl.on_report(r, t)
    assert not sl.confident(t)
    sl.leaders[0] = (2, T1 | 98)
    sl.on_summary(summary(0, 2, T1 | 98, t, pop=1), t)
    assert sl.confident(t)
    (lease,) = msgs(sl.on_summary(summary(4, 7, T1 | 99, t, pop=5), t), "LEASE")
    assert (lease.zone, lease.leader_id, lease.leader_term, lease.stamp) == (4, 7, T1 | 99, int(t))
    assert not sl.confident(t + CFG.confidence_ms + 1)  # heard from nobody since


def test_a_leader_far_behind_its_neighbours_is_named_afresh_not_leased():
    """Cut off while its zone went on under another leader (since lost with
    the old super-leader): leased, it would run those rounds again."""
    sl = SuperLeader(0, 1, 10, LAYOUT, CFG, 0.0)
    t = sl.grace_until + 1
    sl.elected_at = -1e9
    for zone, tick in ((1, 40), (4, 23)):  # zone 1 is zone 4's neighbour
        s = summary(zone, zone + 10, T1 | 50, t, pop=6)
        s.tick = tick
        sl.leaders[zone] = (zone + 10, T1 | 50)
        out = sl.on_summary(s, t)
    assert msgs(out, "LEASE") == []
    (a,) = msgs(out, "_LEADER")
    assert (a.zone, a.leader_id) == (4, 14) and a.leader_term not in (T1 | 50, 0) and a.leader_term >> 24 == 1 and a.tick >= 40


def test_a_leader_named_afresh_starts_on_its_neighbours_clock_not_a_lease_past_its_own():
    """An old election left zone 4 a lease's rounds to skip (its leader
    then was silent): renaming the live, cut-off leader starts it past its
    neighbours only, not a lease past its own last round."""
    sl = SuperLeader(0, 2, 10, LAYOUT, CFG, 0.0)
    t = sl.grace_until + 1
    sl.elected_at = -1e9
    sl.past[4] = LEASE_ROUNDS
    for zone, tick in ((1, 40), (4, 38 - STALE)):
        s = summary(zone, zone + 10, 50, t, pop=6)
        s.tick = tick
        sl.leaders[zone] = (zone + 10, 50)
        out = sl.on_summary(s, t)
    (a,) = msgs(out, "_LEADER")
    assert a.zone == 4 and a.tick == 40


def test_a_leader_an_earlier_super_leader_named_is_named_afresh_not_leased():
    """Learnt from its summary after a failover: the earlier super-leader may
    have named another for its zone since (it was cut off), unheard of here;
    leased, both would run the same rounds (sweep seed 7320)."""
    sl = SuperLeader(0, 11, 10, LAYOUT, CFG, 0.0)
    t = sl.grace_until + 1
    sl.elected_at = -1e9
    sl.last_tick[1] = 33  # a neighbour heard of: it bounds the zone's rounds
    old_term = (1 << 24) | 21
    s = summary(4, 2, old_term, t, pop=6)
    s.tick = 33
    out = sl.on_summary(s, t)
    assert msgs(out, "LEASE") == []
    (a,) = msgs(out, "_LEADER")
    assert (a.zone, a.leader_id) == (4, 2) and a.leader_term >> 24 == 11 and a.tick == 34
    s.term = a.leader_term  # its summaries in the new term are leased
    (lease,) = msgs(sl.on_summary(s, t), "LEASE")
    assert lease.leader_term == a.leader_term


@pytest.mark.parametrize("named_in, floorless", [(1, True), (3, True), (4, False)])
def test_a_leader_named_in_a_term_lost_cut_off_is_named_with_no_floor(named_in, floorless):
    """This robot led super term 3 and lost it cut off: a super-leader
    elected meanwhile may have named another for the zone, at a floor
    nobody here knows (zone-scoped sweep seed 5151: round 91 of zone 0 run
    twice). A leader named in such a term is named afresh with no floor (the
    leader starts past all the zone can have run since it last heard of a
    round decided there); one named after it, with one."""
    sl = SuperLeader(0, 5, 10, LAYOUT, CFG, 0.0, cut_off_term=3)
    t = sl.grace_until + 1
    sl.elected_at = -1e9
    sl.last_tick[1] = 33  # (a neighbour heard of)
    s = summary(4, 2, (named_in << 24) | 7, t, pop=6)
    s.tick = 33
    out = sl.on_summary(s, t)
    assert msgs(out, "LEASE") == []
    (a,) = msgs(out, "_LEADER")
    assert (a.zone, a.leader_id) == (4, 2) and a.leader_term >> 24 == 5
    assert a.tick == (-1 if floorless else 34)
    assert sl.floors[4] == a.tick


@pytest.mark.parametrize("neighbour_heard, tick", [(True, 34), (False, -1)])
def test_a_super_leader_never_cut_off_names_a_leader_of_an_earlier_term_past_its_rounds(neighbour_heard, tick):
    """Past its rounds if a led neighbour was heard of (the zone cannot have
    run more than one round past it); with none, nothing bounds what a
    leader another super-leader named meanwhile can have run: no floor
    (sweep seed 7235: zone 8's leader cut off at round 20, another named at
    43 ran round 44 and died; renamed at 21, the first ran round 44 again)."""
    sl = SuperLeader(0, 5, 10, LAYOUT, CFG, 0.0)
    assert sl.cut_off_term == -1
    t = sl.grace_until + 1
    sl.elected_at = -1e9
    if neighbour_heard:
        sl.last_tick[5] = 30
    s = summary(4, 2, T1 | 7, t, pop=6)
    s.tick = 33
    (a,) = msgs(sl.on_summary(s, t), "_LEADER")
    assert a.tick == tick and sl.floors[4] == tick


def test_a_neighbour_ahead_only_by_its_own_floor_is_no_sign_of_a_stale_leader():
    """Zone 1's leader was just named to start past round 47 (a lease's
    rounds on): it waits at 47-48 for zone 4, which is at 40 and leased, not
    named afresh. Once zone 1 runs past the round after its floor, zone 4
    has finished that round: a zone 4 summary far behind is then stale."""
    sl = SuperLeader(0, 2, 10, LAYOUT, CFG, 0.0)
    t = sl.grace_until + 1
    sl.elected_at = -1e9
    sl.floors[1], sl.last_tick[1] = 47, 48
    sl.leaders[1], sl.leaders[4] = (11, T2 | 50), (14, T2 | 60)
    s = summary(4, 14, T2 | 60, t, pop=6)
    s.tick = 40
    assert msgs(sl.on_summary(s, t), "LEASE") and not msgs(sl.on_summary(s, t), "_LEADER")
    sl.last_tick[1] = 49
    (a,) = msgs(sl.on_summary(s, t), "_LEADER")
    assert a.zone == 4 and a.leader_term != T2 | 60 and a.leader_term >> 24 == 2


@pytest.mark.parametrize("own, nbrs, floor", [
    (None, (24, 20), 24 + LEASE_ROUNDS),  # never heard of: a lease's rounds past the neighbour furthest on
    (30, (24,), 31),  # its own last round (it may have finished one more)
    (20, (24, 22), 24),  # known: on its neighbours' clock, not past it
    (None, (), -1),  # nothing known: from the start
])
def test_a_new_leader_starts_past_every_round_its_zone_may_have_run(own, nbrs, floor):
    """Under a leader this super-leader (not the first) never heard of, a
    zone ran at most a lease's rounds past what its neighbours were last
    heard at: summaries get lost (sweep seeds 6686, 4729, 9016: rounds run
    twice)."""
    sl = SuperLeader(0, 2, 10, LAYOUT, CFG, 0.0)
    if own is not None:
        sl.last_tick[4] = own
    for zone, tick in zip((1, 3), nbrs):  # zone 4's neighbours
        sl.last_tick[zone] = tick
    assert sl._assignment(4, 7, 99).tick == floor


def test_a_re_announcement_gives_the_leader_its_own_last_round_not_one_more():
    """One more is for an old leader's rounds; the named leader knows its own."""
    sl = SuperLeader(0, 2, 10, LAYOUT, CFG, 0.0)
    sl.leaders[4] = (7, 99)
    s = summary(4, 7, 99, 10.0, pop=6)
    s.tick = 30
    sl.on_summary(s, 10.0)
    assert sl._assignment(4, 7, 99).tick == 30  # re-announced
    assert sl._assignment(4, 8, 100).tick == 31  # a successor


def test_the_first_super_leader_names_leaders_on_the_neighbours_clock():
    sl = SuperLeader(0, 1, 10, LAYOUT, CFG, 0.0)  # nobody led before it
    sl.last_tick[1] = 24
    assert sl._assignment(4, 7, 99).tick == 24


def test_silent_leader_of_an_empty_zone_leaves_it_vacant():
    sl = SuperLeader(0, 1, 2, LAYOUT, CFG, 0.0)
    t = sl.grace_until + 1
    sl.leaders[8] = (5, 77)
    sl.on_summary(summary(8, 5, 77, t, pop=2), t)
    t2 = t + CFG.leader_timeout_ms + CFG.lease_ms + 1
    sl.elected_at = t2  # still confident
    named = {a.zone: a for a in msgs(sl.on_timer(t2), "_LEADER") if a.leader_term != 77}
    assert named[8].leader_id == VACANT


def test_a_super_leader_without_its_majority_abdicates_before_an_election_can_end():
    """No heartbeat without a majority: the others stand after election_ms.
    Halfway there it gives up for good, so the summaries a heal brings
    cannot win it its majority back while a new super-leader acts (sweep
    seed 1458)."""
    sl = SuperLeader(0, 1, 10, LAYOUT, CFG, 0.0)
    sl.elected_at = -1e9  # its votes are old news: it has heard from nobody
    t = 1000.0
    assert msgs(sl.on_timer(t), "HEARTBEAT") == [] and not sl.abdicated
    beats = [t + k * CFG.heartbeat_ms for k in range(1, 10)]  # it checks at each heartbeat
    gone = []
    for b in beats:
        sl.on_timer(b)
        gone.append(sl.abdicated)
    first = beats[gone.index(True)]
    assert t + CFG.election_ms / 2 <= first < t + CFG.election_ms / 2 + CFG.heartbeat_ms


def test_a_majority_regained_in_time_keeps_it_in_office():
    sl = SuperLeader(0, 1, 4, LAYOUT, CFG, 0.0)
    sl.elected_at = -1e9
    sl.on_timer(1000.0)  # unconfident from here
    for r in (1, 2, 3):
        sl.on_report(report(r, 4, 9, 1300.0), 1300.0)
    assert msgs(sl.on_timer(1300.0), "HEARTBEAT")
    sl.on_timer(1300.0 + CFG.confidence_ms + 1)  # unconfident again: a new spell
    sl.on_timer(1300.0 + CFG.confidence_ms + CFG.election_ms / 2)
    assert not sl.abdicated


def test_the_successor_of_a_silent_leader_starts_a_lease_past_its_last_round():
    """Silent, it may have run a lease's rounds unheard of (sweep seed 7422:
    its successor ran round 46 of zone 8 again); a live one handing over
    gives its successor its snapshot, one round is enough."""
    sl = SuperLeader(0, 1, 10, LAYOUT, CFG, 0.0)
    sl.elected_at = -1e9
    sl.leaders[4] = (7, 99)
    t = sl.grace_until + 1
    s = summary(4, 7, 99, t, pop=6)
    s.tick = 45
    sl.on_summary(s, t)
    for r in (1, 2, 3, 4, 5, 6):
        sl.on_report(report(r, 4, 9, t), t)
    later = t + CFG.leader_timeout_ms + CFG.lease_ms + 1  # silent, its lease run out
    for r in (1, 2, 3, 4, 5, 6):
        sl.on_report(report(r, 4, 9, later), later)
    (a,) = [x for x in msgs(sl._elect(later), "_LEADER") if x.zone == 4]
    assert a.leader_id != 7 and a.tick == 45 + LEASE_ROUNDS


def test_a_leader_named_after_a_vacancy_starts_past_the_vacancys_floor():
    """A silent leader's zone, with nobody to name, is made vacant past the
    rounds that leader could run under its lease; the leader named for the
    zone later starts there too, not one past the round last heard (sweep
    seed 766: vacant at floor 70, then a leader at 64, and round 65 run
    twice)."""
    sl = SuperLeader(0, 1, 10, LAYOUT, CFG, 0.0)
    sl.leaders[4] = (7, 99)
    sl.last_tick[4] = 63
    sl.past[4] = LEASE_ROUNDS  # (as _elect sets it for a silent leader)
    (o,) = sl._name(4, VACANT, 1000.0)
    vacancy = decode(o.channel, o.data)
    assert vacancy.leader_id == VACANT and vacancy.tick == 63 + LEASE_ROUNDS
    sl.past[4] = 1  # (a vacant zone's successor: no leader of its own to have run rounds)
    assert sl._assignment(4, 3, 100).tick == 63 + LEASE_ROUNDS


def test_a_floorless_recovering_leader_teaches_no_round_of_its_zone():
    """Named after a failover knowing nothing, a leader reports round -1
    until it has a floor: the zone stays unknown, and the floor it is
    re-announced with is its neighbours' and a lease past them, not the
    round of its own stale snapshot (sweep seed 7807: round 49 of zone 2
    run twice by a leader that took round 47 from its disk)."""
    sl = SuperLeader(0, 2, 10, LAYOUT, CFG, 0.0)
    sl.elected_at = -1e9
    t = sl.grace_until + 1
    term = (2 << 24) | 1
    sl.leaders[4] = (7, term)
    s = summary(4, 7, term, t)
    s.tick = -1
    sl.on_summary(s, t)
    assert 4 not in sl.last_tick
    sl.leaders[1] = (8, term + 1)
    nb = summary(1, 8, term + 1, t)
    nb.tick = 80
    sl.on_summary(nb, t)
    assert sl._assignment(4, 7, term).tick == 80 + LEASE_ROUNDS


def test_a_naming_goes_on_its_zones_channel_and_on_those_of_the_zones_its_leader_leads():
    """A zone's robots and its neighbours' hear its channel (Node.neighbourhood);
    an outsider leading another zone hears that zone's channel, not this
    one's, until it leads it (sweep seed 7799 stalled): the naming goes there too."""
    sl = SuperLeader(0, 1, 10, LAYOUT, CFG, 0.0)
    sl.leaders.update({0: (7, T1 | 1), 2: (7, T1 | 2), 5: (3, T1 | 3)})
    out = sl._name(8, 7, 1000.0)  # robot 7, leader of zones 0 and 2, as an outsider for zone 8
    assert [o.channel for o in out] == ["DIRAC_Z8_LEADER", "DIRAC_Z0_LEADER", "DIRAC_Z2_LEADER"]
    assert len({o.data for o in out}) == 1 and decode(out[0].channel, out[0].data).zone == 8
    assert [o.channel for o in sl._name(5, 4, 1100.0)] == ["DIRAC_Z5_LEADER"]  # a robot leading nothing else
    assert [o.channel for o in sl._name(1, VACANT, 1200.0)] == ["DIRAC_Z1_LEADER"]
    sl.leaders[3] = (VACANT, T1 | 9)
    assert [o.channel for o in sl._name(4, VACANT, 1300.0)] == ["DIRAC_Z4_LEADER"]  # not to other vacant zones


def test_re_announcements_reach_each_zones_neighbourhood_not_every_robot():
    sl = SuperLeader(0, 1, 10, LAYOUT, CFG, 0.0)
    sl.leaders.update({0: (7, T1 | 1), 4: (7, T1 | 2), 8: (2, T1 | 3)})
    sl.heard.report(0, 0.0)
    for r in range(1, 10):
        sl.heard.report(r, 0.0)  # a majority heard: it beats
    t, channels = 0.0, []
    while not channels and t < 20 * CFG.heartbeat_ms:
        t += CFG.heartbeat_ms
        for r in range(10):
            sl.heard.report(r, t)
        channels = [o.channel for o in sl.on_timer(t) if o.channel.endswith("_LEADER")]
    # every zone on its own channel; zone 0's and 4's leader (robot 7) also hears each on the other's
    assert channels == ["DIRAC_Z0_LEADER", "DIRAC_Z4_LEADER", "DIRAC_Z4_LEADER", "DIRAC_Z0_LEADER",
                        "DIRAC_Z8_LEADER"]
