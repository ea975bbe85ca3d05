"""Super-leader elections (dirac/protocol/voter.py): a majority elects, one
vote per term survives a restart, a live super-leader keeps its voters."""
import dirac_msgs as m
from hypothesis import given, settings, strategies as st

from dirac.protocol.voter import Vote, Voter
from test_superleader import CFG, elect, msgs


def test_lowest_id_stands_first_and_wins_with_a_majority():
    voters = [Voter(i, 5, CFG, 0.0) for i in range(5)]
    assert voters[0].deadline() < voters[1].deadline() < voters[4].deadline()
    term = elect(voters, 0, voters[0].deadline())
    assert voters[0].elected == term == 1


def test_a_minority_cannot_elect():
    voters = [Voter(i, 5, CFG, 0.0) for i in range(5)]
    elect(voters, 3, voters[3].deadline(), reachable={3, 4})  # 2 of 5
    assert voters[3].elected is None


def test_one_vote_per_term():
    voters = [Voter(i, 3, CFG, 0.0) for i in range(3)]
    r1, r2 = m.super_vote_request_t(), m.super_vote_request_t()
    r1.candidate_id, r1.super_term = 0, 1
    r2.candidate_id, r2.super_term = 1, 1
    v = voters[2]
    assert len(msgs(v.on_request(r1, 900.0), "SUPER_VOTE")) == 1
    assert msgs(v.on_request(r2, 900.0), "SUPER_VOTE") == []  # same term, other candidate
    assert len(msgs(v.on_request(r1, 905.0), "SUPER_VOTE")) == 1  # ours again: a lost vote re-sent


def test_a_restarted_voter_remembers_its_vote():
    """Raft's votedFor on disk: without it a robot that crashed after voting
    could vote for a second candidate in the same term."""
    r1, r2 = m.super_vote_request_t(), m.super_vote_request_t()
    r1.candidate_id, r1.super_term = 0, 1
    r2.candidate_id, r2.super_term = 1, 1
    v = Voter(2, 3, CFG, 0.0)
    assert len(msgs(v.on_request(r1, 900.0), "SUPER_VOTE")) == 1
    assert v.stable() == Vote(1, 0, 0)
    again = Voter(2, 3, CFG, 1000.0, v.stable())
    assert msgs(again.on_request(r2, 1000.0), "SUPER_VOTE") == []
    assert len(msgs(again.on_request(r1, 1000.0), "SUPER_VOTE")) == 1  # the same vote may be re-sent
    forgetful = Voter(2, 3, CFG, 1000.0)
    assert len(msgs(forgetful.on_request(r2, 1000.0), "SUPER_VOTE")) == 1  # what the disk prevents


def test_a_restarted_candidate_stands_in_a_new_term():
    voters = [Voter(i, 3, CFG, 0.0) for i in range(3)]
    term = elect(voters, 0, voters[0].deadline())
    back = Voter(0, 3, CFG, 5000.0, voters[0].stable())
    (req,) = msgs(back.on_timer(back.deadline()), "VOTE_REQUEST")
    assert req.super_term == term + 1


def test_a_heartbeat_of_a_newer_term_clears_the_old_vote():
    v = Voter(2, 3, CFG, 0.0)
    r = m.super_vote_request_t()
    r.candidate_id, r.super_term = 0, 1
    v.on_request(r, 900.0)
    h = m.heartbeat_t()
    h.robot_id, h.term = 1, 4
    v.on_heartbeat(h, 950.0)
    assert v.stable() == Vote(4, -1, 4)


def test_a_voter_that_hears_a_live_super_leader_votes_for_nobody():
    v = Voter(2, 5, CFG, 0.0)
    h = m.heartbeat_t()
    h.robot_id, h.term, h.role = 0, 1, m.heartbeat_t.SUPER_LEADER
    assert v.on_heartbeat(h, 100.0)
    r = m.super_vote_request_t()
    r.candidate_id, r.super_term, r.last_applied = 4, 9, 1  # back from a partition with a high term
    assert msgs(v.on_request(r, 200.0), "SUPER_VOTE") == []
    assert v.followed == 1 and v.super_id == 0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 6), st.frozensets(st.integers(0, 6))), min_size=1, max_size=12))
def test_never_two_super_leaders_in_one_term(rounds):
    """Whatever candidates stand and whoever they reach, a term has at most one winner."""
    voters = [Voter(i, 7, CFG, 0.0) for i in range(7)]
    now, winners = 0.0, {}
    for cand, reach in rounds:
        now += 10 * CFG.election_ms
        voters[cand].heard = -1e9
        term = elect(voters, cand, now, reachable=reach)
        if term is not None and voters[cand].elected == term:
            assert winners.setdefault(term, cand) == cand
            assert 2 * (1 + len(reach - {cand})) > 7


def test_an_abdicated_voter_follows_the_next_and_stands_only_after_a_silence():
    v = Voter(3, 5, CFG, 0.0)
    v.elected, v.super_id, v.term = 2, 3, 2
    v.abdicate(5000.0)
    assert v.elected is None and v.deadline() == 5000.0 + CFG.election_ms + 3 * CFG.election_stagger_ms


def _fail_over(voters, old, heard_by, cand, t):
    """``old``'s term ends (it dies) after its heartbeat reached ``heard_by``;
    then ``cand`` stands. The term it won, if it did."""
    h = m.heartbeat_t()
    h.robot_id, h.term = old, voters[old].elected
    for v in voters:
        if v.me in heard_by:
            v.on_heartbeat(h, t)
    voters[old].abdicate(t)
    voters[cand].heard = -1e9
    term = elect(voters, cand, t + 10 * CFG.election_ms)
    return term if voters[cand].elected == term else None


def test_a_winner_that_followed_the_last_term_knows_of_every_earlier_one():
    voters = [Voter(i, 5, CFG, 0.0) for i in range(5)]
    assert elect(voters, 3, 10 * CFG.election_ms) == 1
    assert _fail_over(voters, 3, set(range(5)), 0, 20 * CFG.election_ms) == 2
    assert voters[0].unheard == -1


def test_a_winner_that_voted_in_a_term_it_never_followed_may_not_know_its_namings():
    """Voter 0 voted for 3 in term 1 and never heard a heartbeat of it (3 won,
    may have named leaders, and died): its own term says so. (Voter 4 heard
    one, and refuses a candidate that did not: Raft's up-to-date check.)"""
    voters = [Voter(i, 5, CFG, 0.0) for i in range(5)]
    assert elect(voters, 3, 10 * CFG.election_ms) == 1
    assert _fail_over(voters, 3, {4}, 0, 20 * CFG.election_ms) == 2
    assert voters[0].unheard == 1


def test_a_winner_after_its_own_failed_candidacy_may_not_know_that_term_s_namings():
    """It stood in term 1 and lost (another may have won it with the others' votes)."""
    voters = [Voter(i, 5, CFG, 0.0) for i in range(5)]
    assert elect(voters, 0, 10 * CFG.election_ms, reachable={1}) == 1 and voters[0].elected is None
    voters[0].heard = -1e9
    assert elect(voters, 0, 20 * CFG.election_ms) == 2 and voters[0].elected == 2
    assert voters[0].unheard == 1


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 6), st.frozensets(st.integers(0, 6)), st.frozensets(st.integers(0, 6))),
                min_size=1, max_size=12))
def test_every_term_won_before_a_winner_s_is_one_it_followed_or_one_it_knows_it_may_not_know(rounds):
    """Whoever stands, whom its request reaches and whom the winner's
    heartbeat then reaches before it dies: every earlier term that was won
    is the one the winner followed, before it, or no later than ``unheard``."""
    voters = [Voter(i, 7, CFG, 0.0) for i in range(7)]
    now, won = 0.0, []
    for cand, reach, heard_by in rounds:
        now += 10 * CFG.election_ms
        voters[cand].heard = -1e9
        term = elect(voters, cand, now, reachable=reach)
        if term is None or voters[cand].elected != term:
            continue
        w = voters[cand]
        followed = w.since[0]
        assert all(t <= followed or t <= w.unheard for t in won), (won, w.since, w.unheard)
        assert w.unheard == -1 or followed < w.unheard < term
        won.append(term)
        h = m.heartbeat_t()
        h.robot_id, h.term = cand, term
        for v in voters:
            if v.me in heard_by:
                v.on_heartbeat(h, now + 1)
        w.abdicate(now + 2)
