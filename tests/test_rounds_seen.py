"""A robot's bound on a zone's clock (dirac/protocol/rounds_seen.py)."""
from dirac.protocol.rounds_seen import RoundsSeen


def test_unknown_zone_has_no_bound():
    assert RoundsSeen(100.0).bound(3, 5000.0) == -1


def test_bound_counts_a_round_per_round_ms_since_heard_plus_one():
    s = RoundsSeen(100.0)
    s.saw(2, 46, 1000.0)
    assert s.bound(2, 1000.0) == 47
    assert s.bound(2, 1001.0) == 48  # round 47 may have opened just after
    assert s.bound(2, 1100.0) == 48
    assert s.bound(2, 3600.0) == 46 + 26 + 1


def test_the_latest_round_heard_is_kept_not_the_latest_message():
    s = RoundsSeen(100.0)
    s.saw(2, 46, 1000.0)
    s.saw(2, 40, 2000.0)  # a late retransmission of an older round
    assert s.seen[2] == (46, 1000.0)
    s.saw(2, 50, 1500.0)
    assert s.seen[2] == (50, 1500.0)
