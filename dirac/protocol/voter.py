"""Super-leader elections: every robot's vote (Raft's, with pre-vote stickiness).

A robot that hears no super-leader heartbeat for ``election_ms + robot id x
election_stagger_ms`` stands for the next term; it wins with the votes of a
majority of the fleet's roster. One vote per voter per term (kept on disk:
``Vote``), so two super-leaders never act in one term, and a minority
partition never elects one.

A winner knows up to which earlier term it may not know the namings
(``unheard``): every term after the one it followed, up to the last it
voted or stood in, may have been won without its hearing of it. No later
one can have been: it stood in the next term.
"""

from __future__ import annotations

from typing import NamedTuple

import dirac_msgs as m

from .config import ProtocolConfig
from .io import Output, publish


class Vote(NamedTuple):
    """A voter's stable state (see ``io.Persist``)."""

    term: int  # highest super-leader term voted or stood in
    voted_for: int  # in ``term`` (-1: nobody)
    followed: int  # term of the super-leader last followed


class Voter:
    """Every robot's part in super-leader elections.

    ``term`` is the highest term this robot voted or stood in; ``followed``
    the term of the super-leader it follows. A voter that heard a live
    super-leader within ``election_ms`` votes for nobody (Raft's pre-vote
    stickiness), so a robot coming back from a partition with a high term
    cannot depose a working super-leader; it follows that super-leader's
    heartbeat instead."""

    def __init__(self, me: int, roster: int, config: ProtocolConfig, now: float,
                 stable: Vote | None = None) -> None:
        self.me, self.roster, self.cfg = me, roster, config
        self.term = stable.term if stable else 0
        self.followed = stable.followed if stable else 0
        self.super_id: int | None = None
        self.heard = now
        self.candidate_term: int | None = None
        self.votes: set[int] = set()
        self.voted_for: int | None = stable.voted_for if stable and stable.voted_for >= 0 else None  # in self.term
        self.elected: int | None = None  # the term we won, if any
        self.ask_again = float("inf")
        self.since = (self.followed, self.term)  # candidate: (followed, voted or stood in) when it stood
        self.unheard = -1  # won: the latest earlier term it may not know the namings of (-1: none)

    def stable(self) -> Vote:
        """What must survive a restart."""
        return Vote(self.term, -1 if self.voted_for is None else self.voted_for, self.followed)

    def stable_is(self, v: Vote) -> bool:
        """``stable() == v``, without making a Vote (asked after every input; keep in step with stable())."""
        return self.term == v.term and self.followed == v.followed and \
            (-1 if self.voted_for is None else self.voted_for) == v.voted_for

    def deadline(self) -> float:
        t = self.heard + self.cfg.election_ms + self.me * self.cfg.election_stagger_ms
        return min(t, self.ask_again) if self.candidate_term is not None else t

    def _live(self, now: float) -> bool:
        return self.super_id is not None and now - self.heard < self.cfg.election_ms

    def _request(self) -> Output:
        r = m.super_vote_request_t()
        r.candidate_id, r.super_term, r.last_applied = self.me, self.candidate_term, self.followed
        return publish("DIRAC_SUPER_VOTE_REQUEST", r)

    def on_timer(self, now: float) -> list[Output]:
        if self.elected is not None or now < self.deadline():
            return []
        if self.candidate_term is not None and now < self.heard + self.cfg.election_ms:
            self.ask_again = now + 4 * self.cfg.retransmit_ms  # votes may have been lost
            return [self._request()]
        self.since = (self.followed, self.term)
        self.term += 1
        self.voted_for = self.me
        self.candidate_term = self.term
        self.votes = {self.me}
        self.super_id = None
        self.heard = now  # retry after another timeout if this one fails
        self.ask_again = now + 4 * self.cfg.retransmit_ms
        return [self._request()] + self._check_won(now)

    def on_request(self, r: m.super_vote_request_t, now: float) -> list[Output]:
        if r.candidate_id == self.me or self._live(now):
            return []
        again = r.super_term == self.term and self.voted_for == r.candidate_id  # our vote was lost
        if r.super_term <= self.term and not again:
            return []
        if r.last_applied < self.followed:  # it has not seen the super-leader we follow
            return []
        self.term, self.voted_for = r.super_term, r.candidate_id  # one vote per term
        self.candidate_term, self.elected = None, None
        self.heard = now  # an election is on: do not stand against it at once
        v = m.super_vote_t()
        v.voter_id, v.candidate_id, v.super_term, v.granted = self.me, r.candidate_id, r.super_term, True
        return [publish("DIRAC_SUPER_VOTE", v)]

    def on_vote(self, v: m.super_vote_t, now: float) -> list[Output]:
        if v.candidate_id != self.me or v.super_term != self.candidate_term or not v.granted:
            return []
        self.votes.add(v.voter_id)
        return self._check_won(now)

    def _check_won(self, now: float) -> list[Output]:
        if self.candidate_term is not None and 2 * len(self.votes) > self.roster:
            followed, took_part = self.since
            self.unheard = took_part if took_part > followed else -1
            self.elected, self.candidate_term = self.term, None
            self.super_id, self.followed, self.heard = self.me, self.term, now
        return []

    def abdicate(self, now: float) -> None:
        """Our super-leadership ended (cut off): follow whoever comes next,
        and stand again only after a silence."""
        self.elected, self.super_id, self.heard = None, None, now

    def on_heartbeat(self, h: m.heartbeat_t, now: float) -> bool:
        """True when it is the heartbeat of the super-leader to follow."""
        if h.term < self.followed or (h.term == self.followed and self.super_id not in (None, h.robot_id)):
            return False
        if self.elected is not None and h.robot_id != self.me:
            if h.term <= self.elected:
                return False
            self.elected = None  # a newer super-leader: step down
        self.followed, self.super_id, self.heard = h.term, h.robot_id, now
        if h.term > self.term:  # a term we never voted in
            self.term, self.voted_for = h.term, None
        if h.robot_id != self.me:
            self.candidate_term = None
        return True
