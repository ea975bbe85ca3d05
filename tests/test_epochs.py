"""The super-leader's epoch decisions (dirac/protocol/epochs.py): balancing
and the renaming of live leaders, on the zones' epoch summaries only."""
import dirac_msgs as m

from dirac.protocol.epochs import MANDATES_PER_EPOCH
from dirac.protocol.superleader import SuperLeader
from test_superleader import CFG, LAYOUT, T1, msgs, summary

E = 3 * CFG.balance_ticks  # an epoch


def better(zone=4, epoch=E, tick=None, t=0.0):
    """Zone 4's leader 7 (term T1 | 99) summarising an epoch where member 3 is closer to the centroid."""
    s = summary(zone, 7, T1 | 99, t, pop=6, cand=3, cand_d=1, lead_d=40, epoch=epoch)
    s.tick = epoch if tick is None else tick
    return s


def test_a_better_candidate_for_hysteresis_epochs_takes_over_at_a_set_round():
    sl = SuperLeader(0, 1, 6, LAYOUT, CFG, 0.0)
    sl.leaders[4] = (7, T1 | 99)
    t = sl.grace_until + 1
    for k in range(CFG.hysteresis - 1):
        out = sl.on_summary(better(epoch=E + k * CFG.balance_ticks, t=t), t)
        assert msgs(out, "_LEADER") == []
    out = sl.on_summary(better(epoch=E, t=t), t)  # the same epoch again (a periodic summary): counted once
    assert msgs(out, "_LEADER") == []
    last = E + (CFG.hysteresis - 1) * CFG.balance_ticks
    (a,) = msgs(sl.on_summary(better(epoch=last, t=t), t), "_LEADER")
    assert (a.zone, a.leader_id, a.previous_leader_id, a.previous_leader_term) == (4, 3, 7, T1 | 99)
    assert a.handover_tick == last + CFG.handover_lead and a.tick == a.handover_tick - 1
    # the renamed leader runs the rounds before it under leases that end there
    (lease,) = msgs(sl.on_summary(better(epoch=last, tick=last + 1, t=t + 50), t + 50), "Z4_LEASE")
    assert (lease.leader_id, lease.leader_term, lease.until_tick) == (7, T1 | 99, a.handover_tick)
    # re-announcements carry the hand-over round too
    again = [x for x in msgs(sl.on_timer(t + 500), "_LEADER") if x.zone == 4]
    assert [(x.handover_tick, x.previous_leader_term) for x in again] in ([], [(a.handover_tick, T1 | 99)])
    # from its round on, only the new leader counts
    assert msgs(sl.on_summary(better(epoch=last, tick=a.handover_tick, t=t + 900), t + 900), "DIRAC_LEASE") == []


def test_an_epoch_summary_come_late_moves_the_hand_over_past_the_leader_s_round():
    sl = SuperLeader(0, 1, 6, LAYOUT, CFG, 0.0)
    sl.leaders[4] = (7, T1 | 99)
    t = sl.grace_until + 1
    for k in range(CFG.hysteresis - 1):
        sl.on_summary(better(epoch=E + k * CFG.balance_ticks, t=t), t)
    last = E + (CFG.hysteresis - 1) * CFG.balance_ticks
    (a,) = msgs(sl.on_summary(better(epoch=last, tick=last + 6, t=t), t), "_LEADER")
    assert a.handover_tick == last + 6 + CFG.handover_lead


def test_a_leader_as_close_as_any_member_is_never_renamed():
    sl = SuperLeader(0, 1, 6, LAYOUT, CFG, 0.0)
    sl.leaders[4] = (7, T1 | 99)
    t = sl.grace_until + 1
    for k in range(3 * CFG.hysteresis):
        s = summary(4, 7, T1 | 99, t, pop=6, cand=3, cand_d=40, lead_d=40, epoch=E + k * CFG.balance_ticks)
        assert msgs(sl.on_summary(s, t), "_LEADER") == []


def epoch_30(sl, t):
    """Four led zones summarise epoch 30: only zone 6 has idle robots (4), only
    zone 2 open jobs (5). The super-leader's outputs on each summary."""
    zones = {0: (1, 0, 0), 1: (2, 0, 0), 2: (3, 0, 5), 6: (4, 4, 0)}
    for z, (leader, _, _) in zones.items():
        sl.leaders[z] = (leader, T1 | (10 + z))
    return [sl.on_summary(summary(z, leader, T1 | (10 + z), t, pop=5, idle=idle, open_jobs=jobs, epoch=30), t)
            for z, (leader, idle, jobs) in zones.items()]


def test_daisy_chain_mandate_goes_one_zone_toward_the_need():
    """On an epoch's summaries, once every led zone's is in; carried out
    mandate_lead rounds later, with an id of the epoch's."""
    sl = SuperLeader(0, 1, 20, LAYOUT, CFG, 0.0)
    t = sl.grace_until + 1
    outs = epoch_30(sl, t)
    assert [msgs(out, "MANDATE") for out in outs[:-1]] == [[]] * 3  # not before every led zone's summary of it
    (mm,) = msgs(outs[-1], "MANDATE")
    # zone 6 (bottom left) is the only one with idle robots; zone 2 (top right) needs them:
    # the first hop of 6 -> 2 is 3 or 7 (side neighbours), never a diagonal jump
    assert mm.from_zone == 6 and mm.to_zone in (3, 7) and mm.count == 4
    assert mm.tick == 30 + CFG.mandate_lead and mm.mandate_id == 30 * MANDATES_PER_EPOCH
    again = sl.on_summary(summary(6, 4, T1 | 16, t, pop=5, idle=4, epoch=30), t)
    assert msgs(again, "MANDATE") == []  # an epoch is balanced once



def _one_mandate():
    """epoch_30's mandate: (super-leader, the mandate, when it went)."""
    sl = SuperLeader(0, 1, 20, LAYOUT, CFG, 0.0)
    t = sl.grace_until + 1
    (mm,) = msgs(epoch_30(sl, t)[-1], "MANDATE")
    return sl, mm, t


def _beat(sl, now):
    """The super-leader's timer at ``now`` (confident: its majority heard just then)."""
    for r in range(sl.roster):
        sl.heard.report(r, now)
    return msgs(sl.on_timer(now), "MANDATE")


def test_a_mandate_goes_again_each_beat_until_its_zone_acknowledges_it():
    sl, mm, t = _one_mandate()
    hb = CFG.heartbeat_ms
    assert _beat(sl, t + 1) == []  # not less than a beat after it went
    for k in (1, 2):
        (again,) = _beat(sl, t + 1 + k * hb)
        assert (again.mandate_id, again.from_zone, again.tick) == (mm.mandate_id, mm.from_zone, mm.tick)
    sl.on_mandate_ack(ack_of(again, 4, T1 | 16))  # zone 6's leader
    assert _beat(sl, t + 1 + 3 * hb) == [] and sl.stats["unacked_mandates"] == 0


def ack_of(mm, leader, term):
    a = m.mandate_ack_t()
    a.super_term, a.mandate_id, a.zone, a.tick, a.leader_id, a.term = mm.super_term, mm.mandate_id, mm.from_zone, mm.tick, leader, term
    return a


def test_a_mandate_ack_counts_only_from_the_leader_of_its_zone():
    """From another robot, or zone 6's leader of another term (one deposed),
    an ack leaves the mandate to be sent again."""
    sl, mm, t = _one_mandate()
    for leader, term in ((5, T1 | 16), (4, T1 | 15)):
        sl.on_mandate_ack(ack_of(mm, leader, term))
        assert mm.mandate_id in sl.unacked
    sl.on_mandate_ack(ack_of(mm, 4, T1 | 16))
    assert sl.unacked == {}


def test_a_renamed_leader_s_ack_counts_only_for_the_rounds_before_its_hand_over():
    """Zone 6's leader 4 renamed to 9, handing over at round F: the mandate of
    round F or later is 9's to run, so 4's ack (it may never have heard of
    its renaming) leaves it to be sent again until 9 acknowledges it; before
    F it is 4's, also once the hand-over is done."""
    for handover, runner in ((CFG.mandate_lead + 30, (9, T1 | 50)), (CFG.mandate_lead + 31, (4, T1 | 16))):
        sl, mm, t = _one_mandate()
        sl.outgoing[6], sl.leaders[6] = (4, T1 | 16, handover), (9, T1 | 50)
        other = (9, T1 | 50) if runner[0] == 4 else (4, T1 | 16)
        sl.on_mandate_ack(ack_of(mm, *other))
        assert mm.mandate_id in sl.unacked
        if runner[0] == 4:  # the hand-over done: 9 summarises round F
            s = summary(6, 9, T1 | 50, t, pop=5)
            s.tick = handover
            sl.on_summary(s, t)
            assert 6 not in sl.outgoing and sl.handed[6] == (4, T1 | 16, handover)
        assert sl.runs(6, mm.tick) == runner
        sl.on_mandate_ack(ack_of(mm, *runner))
        assert sl.unacked == {}


def test_a_mandate_never_acknowledged_is_given_up_and_counted_once_its_zone_passed_its_round():
    sl, mm, t = _one_mandate()
    s = summary(6, 4, T1 | 16, t, pop=5, idle=4, epoch=30)
    s.tick = mm.tick - 1  # its zone not yet past it: sent again
    sl.on_summary(s, t + CFG.heartbeat_ms)
    assert len(_beat(sl, t + CFG.heartbeat_ms)) == 1
    s.tick = mm.tick
    sl.on_summary(s, t + 2 * CFG.heartbeat_ms)
    assert _beat(sl, t + 2 * CFG.heartbeat_ms) == [] and sl.stats["unacked_mandates"] == 1
    assert _beat(sl, t + 5 * CFG.heartbeat_ms) == [] and sl.stats["unacked_mandates"] == 1
