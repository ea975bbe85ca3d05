"""One robot's node (dirac/protocol/node.py): strict decoding at the edge,
subscriptions that follow the robot's zones and roles, leadership taken
and given up on assignment."""
import dirac_msgs as m
import numpy as np

from dirac.protocol.config import ProtocolConfig
from dirac.protocol.io import Persist, Publish, Subscribe, Unsubscribe
from dirac.protocol.jobs import path_cost
from dirac.protocol.node import Node
from dirac.protocol.superleader import VACANT
from dirac.protocol.voter import Vote
from dirac.protocol.wire import zone_channel
from dirac.protocol.planner import ZonePlanner
from dirac.world.distance import Distances
from dirac.world.grid import Grid
from dirac.world.zones import ZoneLayout

GRID = Grid(np.ones((6, 8), dtype=bool))
LAYOUT = ZoneLayout(6, 8, 1, 2, 1)
CFG = ProtocolConfig()


def node(robot=1, cell=9, stable=None):
    return Node(robot, cell, GRID, LAYOUT, CFG, ZonePlanner(GRID, LAYOUT), path_cost(Distances(GRID)), 3,
                stable=stable)


def test_subscribes_to_its_zones_member_topics_and_to_its_neighbourhoods_namings_only():
    n = node(cell=9)  # zone 0 only
    subs = {o.channel for o in n.start(0.0) if isinstance(o, Subscribe)}
    assert {"DIRAC_Z0_GLOBAL_TICK", "DIRAC_Z0_SNAPSHOT", "DIRAC_Z0_LEADER"} <= subs
    assert {c for c in subs if c.startswith("DIRAC_Z1_")} == {"DIRAC_Z1_LEADER"}  # a neighbour: its namings
    assert "DIRAC_Z0_DB_UPDATE" not in subs  # members do not hear each other's states


def test_bad_payloads_are_dropped_and_counted():
    n = node()
    n.start(0.0)
    good = m.tick_t().encode()
    assert n.handle("DIRAC_Z0_GLOBAL_TICK", good[:-3], 1.0) == []
    assert n.handle("DIRAC_Z0_GLOBAL_TICK", b"garbage!", 1.0) == []
    assert n.handle("NOT_A_DIRAC_CHANNEL", good, 1.0) == []
    assert n.status()["dropped"] == {"payload": 2, "channel": 1}


def test_takes_the_lead_when_named_and_leaves_it_for_a_newer_term():
    n = node(robot=1)
    n.start(0.0)
    a = m.leader_assignment_t()
    a.super_term, a.zone, a.leader_id, a.leader_term = 1, 0, 1, 10
    out = n.handle("DIRAC_Z0_LEADER", a.encode(), 1.0)
    assert 0 in n.leading
    subs = {o.channel for o in out if isinstance(o, Subscribe)}
    assert {"DIRAC_Z0_DB_UPDATE", "DIRAC_Z0_TICK_ACK", "DIRAC_Z0_JOBS", "DIRAC_Z0_LEASE", "DIRAC_Z1_ROUND_DONE"} <= subs
    stale = m.leader_assignment_t()
    stale.super_term, stale.zone, stale.leader_id, stale.leader_term = 1, 0, 2, 9
    n.handle("DIRAC_Z0_LEADER", stale.encode(), 2.0)
    assert 0 in n.leading  # an older term changes nothing
    a.leader_id, a.leader_term = 2, 11
    out = n.handle("DIRAC_Z0_LEADER", a.encode(), 3.0)
    assert n.leading == {} and n.leaders[0] == (2, 11)
    assert "DIRAC_Z0_DB_UPDATE" in {o.channel for o in out if isinstance(o, Unsubscribe)}


def test_namings_are_heard_from_its_zones_and_their_neighbours_and_its_own_from_a_zone_it_leads():
    """1x4 zones on 6x16: a robot in zone 0 hears the namings of zones 0
    and 1, not of 2 and 3; a naming of zone 3 on zone 0's channel is taken
    only when it names this robot (an outsider: superleader._announce)."""
    grid, layout = Grid(np.ones((6, 16), dtype=bool)), ZoneLayout(6, 16, 1, 4, 1)
    n = Node(1, 1, grid, layout, CFG, ZonePlanner(grid, layout), path_cost(Distances(grid)), 3)
    subs = {o.channel for o in n.start(0.0) if isinstance(o, Subscribe)}
    assert {c for c in subs if c.endswith("_LEADER")} == {"DIRAC_Z0_LEADER", "DIRAC_Z1_LEADER"}
    n.handle("DIRAC_Z0_LEADER", assign(3, 2, 10, 1), 1.0)  # zone 3's naming of robot 2, on zone 0's channel
    assert 3 not in n.leaders
    out = n.handle("DIRAC_Z0_LEADER", assign(3, 1, 10, 1), 2.0)  # of robot 1: an outsider for zone 3
    assert 3 in n.leading and n.leaders[3] == (1, 10)
    subs = {o.channel for o in out if isinstance(o, Subscribe)}
    assert {"DIRAC_Z2_LEADER", "DIRAC_Z3_LEADER"} <= subs  # its new zone's neighbourhood


def test_the_vote_is_persisted_before_it_is_sent():
    n = node(robot=1)
    n.start(0.0)
    r = m.super_vote_request_t()
    r.candidate_id, r.super_term = 0, 3
    out = n.handle("DIRAC_SUPER_VOTE_REQUEST", r.encode(), 2000.0)
    assert [type(o) for o in out] == [Persist, Publish] and out[0] == Persist("vote", Vote(3, 0, 0))
    resent = n.handle("DIRAC_SUPER_VOTE_REQUEST", r.encode(), 2001.0)  # our vote lost: sent again
    assert [type(o) for o in resent] == [Publish]  # nothing changed: nothing written
    back = node(robot=1, stable={"vote": out[0].value})
    back.start(2100.0)
    r.candidate_id = 2
    assert back.handle("DIRAC_SUPER_VOTE_REQUEST", r.encode(), 2100.0) == []


def named(n, zone, term, now, super_term=1):
    a = m.leader_assignment_t()
    a.super_term, a.zone, a.leader_id, a.leader_term = super_term, zone, n.robot, term
    return n.handle(zone_channel(zone, "LEADER"), a.encode(), now)


def test_named_again_it_leads_on_from_its_own_last_snapshot():
    """A robot leading a zone it is not in (no member's snapshot of it) and
    named afresh keeps that zone's agreed state: its jobs, its rounds."""
    n = node(robot=1, cell=9)  # in zone 0, leads zone 1 from afar
    n.start(0.0)
    vacant = m.leader_assignment_t()
    vacant.super_term, vacant.zone, vacant.leader_id, vacant.leader_term = 1, 0, VACANT, 10
    n.handle("DIRAC_Z0_LEADER", vacant.encode(), 0.5)  # no neighbour to wait for
    named(n, 1, 10, 1.0)
    ldr = n.leading[1]
    lease = m.lease_t()
    lease.zone, lease.leader_id, lease.leader_term, lease.super_term = 1, 1, 10, 1
    now = 1.0
    while ldr.tick < 3 and now < 5000.0:  # an empty zone: rounds decide at once
        lease.stamp = int(now)
        n.handle("DIRAC_Z1_LEASE", lease.encode(), now)
        n.on_timer(now)
        now += 10.0
    last = ldr.snapshot
    assert last is not None and last.zone == 1 and last.tick >= 2
    named(n, 1, 11, now)
    again = n.leading[1]
    assert again is not ldr and again.term == 11
    assert again.snapshot is last


def test_a_super_leader_hearing_of_a_leader_a_later_one_named_steps_down():
    n = node(robot=1)
    n.start(0.0)
    n.voter.elected, n.voter.super_id, n.voter.term, n.voter.followed = 1, 1, 1, 1
    n.on_timer(1.0)  # becomes the super-leader of term 1
    assert n.super is not None and n.super.term == 1
    s = m.zone_summary_t()
    s.zone, s.leader_id, s.term = 0, 2, (3 << 24) | 4  # named by super-leader term 3
    out = n.handle("DIRAC_ZONE_SUMMARY", s.encode(), 2.0)
    assert not any(isinstance(o, Publish) for o in out)  # no lease for it
    assert "DIRAC_ZONE_SUMMARY" in {o.channel for o in out if isinstance(o, Unsubscribe)}
    assert n.super is None and n.super_term_seen == 3
    assert n.cut_off_term == 1  # deposed cut off: what it knew of term 1's zones may have changed
    old = m.lease_t()
    old.super_term, old.zone, old.leader_id, old.leader_term = 1, 0, 1, 10
    assert n.handle("DIRAC_LEASE", old.encode(), 3.0) == []  # its own old leases count no more


def test_a_super_leader_that_abdicated_cut_off_tells_its_next_term_so():
    """Cut off, it abdicates; elected again later, its super-leader knows
    which leaders' namings (those of the term it lost) may have been
    overtaken unheard (zone-scoped sweep seed 5151)."""
    n = node(robot=1)
    n.start(0.0)
    n.voter.elected, n.voter.super_id, n.voter.term, n.voter.followed = 1, 1, 1, 1
    n.on_timer(1.0)
    assert n.super is not None and n.super.cut_off_term == -1 and n.cut_off_term == -1
    t = 1.0
    while n.super is not None and t < 10 * CFG.election_ms:  # heard by nobody
        t += CFG.heartbeat_ms
        n.on_timer(t)
    assert n.super is None and n.cut_off_term == 1
    n.voter.elected, n.voter.super_id, n.voter.term, n.voter.followed = 4, 1, 4, 4
    n.on_timer(t + 1)
    assert n.super is not None and n.super.term == 4 and n.super.cut_off_term == 1


def test_a_super_leader_elected_after_terms_it_never_followed_treats_their_namings_as_unknown():
    """It voted or stood in term 3 but followed only term 1: a super-leader of
    term 2 or 3 may have named leaders it never heard of (Voter.unheard)."""
    n = node(robot=1)
    n.start(0.0)
    n.voter.term, n.voter.followed, n.voter.heard = 3, 1, -1e9
    t = n.voter.deadline()
    n.on_timer(t)  # stands in term 4
    for voter in (0, 2):
        v = m.super_vote_t()
        v.voter_id, v.candidate_id, v.super_term, v.granted = voter, 1, 4, True
        n.handle("DIRAC_SUPER_VOTE", v.encode(), t + 1)
    assert n.super is not None and n.super.term == 4 and n.super.cut_off_term == 3
    assert n.cut_off_term == -1  # (its own record: terms it led and lost cut off)


def assign(zone, leader, term, super_term, tick=-1):
    a = m.leader_assignment_t()
    a.super_term, a.zone, a.leader_id, a.leader_term, a.tick = super_term, zone, leader, term, tick
    return a.encode()


def test_a_byte_identical_re_send_is_decoded_once_and_handled_again():
    n = node(robot=1, cell=9)
    n.start(0.0)
    t9 = (4 << 24) | 9
    data = assign(0, 2, t9, 4)
    n.handle("DIRAC_Z0_LEADER", data, 1.0)
    decoded = n.wire.decoded
    n.handle("DIRAC_Z0_LEADER", bytes(data), 2.0)  # a re-send: equal bytes, another object
    n.handle("DIRAC_Z0_LEADER", memoryview(bytearray(data)), 2.5)  # as a buffer: the same payload
    assert n.wire.decoded == decoded and n.leaders[0] == (2, t9)
    n.handle("DIRAC_Z0_LEADER", assign(0, 2, t9 + 1, 4), 3.0)  # new bytes: decoded, handled
    assert n.wire.decoded == decoded + 1 and n.leaders[0] == (2, t9 + 1)
    assert n.handle("DIRAC_Z0_LEADER", data[:-2], 4.0) == [] and n.wire.decoded == decoded + 1  # bad: dropped


def test_the_super_leader_hears_the_jobs_of_the_zones_without_a_leader_only():
    """A job goes out on its zone's channel: the zone's leader takes it, and
    the super-leader listens in only where no leader would (it then names
    one, an outsider if need be)."""
    n = node(robot=1)
    n.start(0.0)
    n.voter.elected, n.voter.super_id, n.voter.term, n.voter.followed = 1, 1, 1, 1
    out = n.on_timer(1.0)  # becomes the super-leader of term 1: no zone has a leader yet
    assert {"DIRAC_Z0_JOBS", "DIRAC_Z1_JOBS"} <= {o.channel for o in out if isinstance(o, Subscribe)}
    s = m.zone_summary_t()
    s.zone, s.leader_id, s.term = 1, 2, (1 << 24) | 4  # zone 1's leader, learnt from its summary
    out = n.handle("DIRAC_ZONE_SUMMARY", s.encode(), 2.0)
    assert {o.channel for o in out if isinstance(o, Unsubscribe)} == {"DIRAC_Z1_JOBS"}
    assert "DIRAC_Z0_JOBS" in n.subs and "DIRAC_Z1_JOBS" not in n.subs
