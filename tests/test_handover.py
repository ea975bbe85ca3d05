"""Hand-overs at a renaming's round (dirac/protocol/handover.py): members
follow the renamed leader for the rounds before it and the new one from
it; the old leader retires once that round's predecessor is done and hands
its last snapshot over; the new one takes over then, asking at that round."""
import dirac_msgs as m

from dirac.protocol import snapshot as snap
from dirac.protocol.leader import RECOVER, WAIT
from dirac.protocol.wire import decode
from test_node import assign, node

OLD, NEW = (1 << 24) | 1, (1 << 24) | 2  # zone 0's leader terms before and after the renaming
F = 10  # the hand-over round


def renaming(leader, previous, at=F, term=NEW, previous_term=0):
    a = m.leader_assignment_t()
    a.super_term, a.zone, a.leader_id, a.leader_term, a.tick = 1, 0, leader, term, at - 1
    a.previous_leader_id, a.handover_tick, a.previous_leader_term = previous, at, previous_term
    return a.encode()


def tick_msg(k, leader, term):
    t = m.tick_t()
    t.zone, t.leader_id, t.term, t.tick, t.members, t.n_members = 0, leader, term, k, [1], 1
    return t.encode()


def published(out, channel):
    return [decode(o.channel, o.data) for o in out if getattr(o, "channel", None) == channel]


def test_a_member_follows_the_renamed_leader_for_the_rounds_before_the_hand_over():
    n = node(robot=1, cell=9)  # a member of zone 0
    n.start(0.0)
    n.handle("DIRAC_Z0_LEADER", assign(0, 5, OLD, 1), 0.0)
    n.agent.committed = 3  # at round 4
    n.handle("DIRAC_Z0_LEADER", renaming(6, 5), 10.0)
    assert n.leaders[0] == (6, NEW) and n.outgoing[0] == (5, OLD, F)
    assert published(n.handle("DIRAC_Z0_GLOBAL_TICK", tick_msg(4, 5, OLD), 20.0), "DIRAC_Z0_DB_UPDATE")
    assert n.agent.stats["stale"] == 0
    n.handle("DIRAC_Z0_GLOBAL_TICK", tick_msg(F, 5, OLD), 30.0)  # the hand-over round is the new one's
    assert n.agent.stats["stale"] == 1


def test_a_robot_that_never_heard_the_renamed_leader_named_follows_it_till_the_hand_over():
    """It came into the zone's neighbourhood during the hand-over, so the
    renaming is the first naming of the zone it hears: it follows the old
    leader, whose term the renaming says, for the rounds before F (before,
    it answered the new term alone and the zone's round waited for it: the
    process bench's 30 robots at a 20 ms step, a second a round)."""
    n = node(robot=1, cell=9)
    n.start(0.0)
    n.agent.committed = 3
    n.handle("DIRAC_Z0_LEADER", renaming(6, 5, previous_term=OLD), 10.0)
    assert n.leaders[0] == (6, NEW) and n.outgoing[0] == (5, OLD, F)
    (st,) = published(n.handle("DIRAC_Z0_GLOBAL_TICK", tick_msg(4, 5, OLD), 20.0), "DIRAC_Z0_DB_UPDATE")
    assert (st.tick, st.term) == (4, OLD) and n.agent.stats["stale"] == 0
    unsaid = node(robot=1, cell=9)  # a renaming that does not say the term: followed at once, as before
    unsaid.start(0.0)
    unsaid.agent.committed = 3
    unsaid.handle("DIRAC_Z0_LEADER", renaming(6, 5), 10.0)
    assert unsaid.leaders[0] == (6, NEW) and 0 not in unsaid.outgoing


def test_a_renaming_at_a_round_already_reached_is_followed_at_once():
    n = node(robot=1, cell=9)
    n.start(0.0)
    n.handle("DIRAC_Z0_LEADER", assign(0, 5, OLD, 1), 0.0)
    n.agent.committed = F  # past it
    n.handle("DIRAC_Z0_LEADER", renaming(6, 5), 10.0)
    assert n.leaders[0] == (6, NEW) and 0 not in n.outgoing


def test_the_old_leader_retires_after_the_round_before_and_hands_its_snapshot_over():
    n = node(robot=1, cell=9)
    n.start(0.0)
    n.handle("DIRAC_Z0_LEADER", assign(0, 1, OLD, 1), 0.0)
    ldr = n.leading[0]
    n.handle("DIRAC_Z0_LEADER", renaming(6, 1), 10.0)
    assert n.leading[0] is ldr and ldr.retire_at == F and not ldr.stopped  # leads on till then
    st = n.agent._state(0, F - 1, OLD)
    ldr.snapshot = snap.build(0, 1, OLD, F - 1, [st], [], [], [], [], [])
    ldr.phase, ldr.tick = WAIT, F - 1  # its round F - 1 done
    assert ldr._try_open(500.0) == []  # it opens no round from F on
    n.on_timer(500.0)
    assert 0 not in n.leading and ldr.stopped and n.handover[0][0].tick == F - 1
    (r,) = published(n.handle("DIRAC_Z0_GLOBAL_TICK", tick_msg(F - 1, 6, NEW), 510.0), "DIRAC_Z0_RECOVER_STATE")
    assert r.handover == 1 and r.snapshot.tick == F - 1


def test_the_new_leader_takes_over_once_the_round_before_is_decided():
    n = node(robot=1, cell=9)
    n.start(0.0)
    n.handle("DIRAC_Z0_LEADER", assign(0, 5, OLD, 1), 0.0)
    n.handle("DIRAC_Z0_LEADER", renaming(1, 5), 10.0)
    assert 0 in n.pending and 0 not in n.leading
    n.agent.latest[0] = snap.build(0, 5, OLD, F - 2, [n.agent._state(0, F - 2, OLD)], [], [], [], [], [])
    n.on_timer(20.0)
    assert 0 not in n.leading  # round F - 1 not decided yet
    n.agent.latest[0] = snap.build(0, 5, OLD, F - 1, [n.agent._state(0, F - 1, OLD)], [], [], [], [], [])
    n.on_timer(30.0)
    ldr = n.leading[0]
    assert ldr.phase == RECOVER and ldr.takeover and ldr.previous == 5
    assert ldr.tick == F - 1  # it asks at the round being finished: members still in it skip nothing


def mandate(tick, mid=7):
    md = m.migration_mandate_t()
    md.super_term, md.super_leader_id, md.mandate_id, md.from_zone, md.to_zone, md.count, md.tick = 1, 3, mid, 0, 1, 1, tick
    return md.encode()


def test_a_mandate_of_the_hand_over_round_is_answered_by_the_new_leader_once_it_took_over():
    """Mandates are not handed over: the old leader leaves one of round F or
    later unanswered (the super-leader sends it again), answering one of its
    own rounds; the new leader answers a copy once it leads, and keeps it."""
    old = node(robot=1, cell=9)
    old.start(0.0)
    old.handle("DIRAC_Z0_LEADER", assign(0, 1, OLD, 1), 0.0)
    old.handle("DIRAC_Z0_LEADER", renaming(6, 1), 10.0)
    assert published(old.handle("DIRAC_Z0_MANDATE", mandate(F), 20.0), "DIRAC_MANDATE_ACK") == []
    assert 7 not in old.leading[0].jobs.mandates
    assert published(old.handle("DIRAC_Z0_MANDATE", mandate(F - 1, 8), 20.0), "DIRAC_MANDATE_ACK")
    new = node(robot=1, cell=9)
    new.start(0.0)
    new.handle("DIRAC_Z0_LEADER", assign(0, 5, OLD, 1), 0.0)
    new.handle("DIRAC_Z0_LEADER", renaming(1, 5), 10.0)
    assert published(new.handle("DIRAC_Z0_MANDATE", mandate(F), 20.0), "DIRAC_MANDATE_ACK") == []  # not leading yet
    new.agent.latest[0] = snap.build(0, 5, OLD, F - 1, [new.agent._state(0, F - 1, OLD)], [], [], [], [], [])
    new.on_timer(30.0)
    (ack,) = published(new.handle("DIRAC_Z0_MANDATE", mandate(F), 40.0), "DIRAC_MANDATE_ACK")
    assert ack.mandate_id == 7 and 7 in new.leading[0].jobs.mandates
