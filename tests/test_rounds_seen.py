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


def test_a_round_only_opened_cannot_bring_the_bound_below_one_decided():
    """A cut-off leader's tick, opened without a lease while another led the
    zone on, is no sign of where the zone is: the bound stays the one of
    the latest round decided (zone-scoped sweep seed 5151)."""
    s = RoundsSeen(100.0)
    s.saw(0, 83, 18_400.0, decided=True)
    s.saw(0, 84, 23_200.0)  # the cut-off leader's own tick, 4.8 s on
    assert s.latest(0) == 84
    assert s.bound(0, 23_400.0) == 83 + 50 + 1
    s.saw(0, 90, 23_300.0, decided=True)  # decided later: the zone was there then
    assert s.bound(0, 23_400.0) == 90 + 1 + 1


def test_an_opened_round_counts_where_none_was_decided_later():
    s = RoundsSeen(100.0)
    s.saw(1, 10, 1000.0, decided=True)
    s.saw(1, 12, 1050.0)  # opened: the tick of a round whose snapshot was lost
    assert s.decided[1] == (10, 1000.0) and s.seen[1] == (12, 1050.0)
    assert s.bound(1, 1050.0) == 13
    s.saw(1, 11, 1100.0, decided=True)
    assert s.decided[1] == (11, 1100.0) and s.seen[1] == (12, 1050.0)


def test_what_is_kept_restores_the_same_bounds():
    s = RoundsSeen(100.0)
    s.saw(0, 83, 18_400.0, decided=True)
    s.saw(0, 84, 23_200.0)
    s.saw(3, 7, 500.0)  # opened, none decided
    back = RoundsSeen(100.0)
    back.restore(s.kept())
    assert (back.seen, back.decided) == (s.seen, s.decided)
    assert [back.bound(z, 30_000.0) for z in (0, 3, 5)] == [s.bound(z, 30_000.0) for z in (0, 3, 5)] != [-1] * 3
    assert RoundsSeen(100.0).kept() == ()
