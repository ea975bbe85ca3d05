"""The protocol's timing and sizing knobs: one value for a whole fleet.

Times are milliseconds of the caller's clock (real in a process,
simulated in ``dirac sim``); the roles only compare them.
"""

from __future__ import annotations

from dataclasses import dataclass, fields


@dataclass(frozen=True)
class ProtocolConfig:
    # zone round
    state_timeout_ms: float = 150.0  # collect phase: absent members after this
    exec_timeout_ms: float = 1500.0  # execute phase: unacked members after this
    retransmit_ms: float = 15.0  # tick / snapshot re-sent while a phase waits
    resend_backoff: int = 1  # ... the gap doubling per re-send in a row up to this factor (1: fixed)
    dead_after: int = 3  # rounds absent in a row -> declared dead
    # after a round in which nobody moved (waits end at once) a zone opens the
    # next no sooner than this (the robots' step time): with no led neighbour
    # it would race the fleet's clock ahead
    round_ms: float = 100.0
    join_wait_ms: float = 10.0  # leader: a round stays open this long for joiners
    tick_wait_ms: float = 700.0  # agent: wait this long for the tick of every zone heard lately
    tick_wait_quiet_ms: float = 60.0  # ... and this long for a zone gone quiet
    leader_timeout_ms: float = 800.0  # member: no tick this long -> leaderless
    report_ms: float = 300.0  # leaderless member: election report period
    # super-leader
    lease_ms: float = 600.0  # a zone leader acts this long after a renewal
    summary_ms: float = 100.0  # zone summaries at most this often
    heartbeat_ms: float = 100.0  # super-leader heartbeat period
    election_ms: float = 800.0  # no super heartbeat this long -> candidacy
    election_stagger_ms: float = 15.0  # ... plus this per robot id (no split votes)
    confidence_ms: float = 400.0  # majority must be heard within this window
    # load balancing: on the zones' summaries of every balance_ticks-th round
    # (an epoch), carried out mandate_lead rounds later (time to reach the leaders)
    balance_ticks: int = 15
    mandate_lead: int = 5
    hysteresis: int = 2  # epochs in a row a better leader candidate must lead
    # a renamed live leader hands over this many rounds after the epoch that
    # decided it: more than a lease's worth of paced rounds, so that the old
    # leader cannot reach that round under a lease granted before the renaming
    handover_lead: int = 8
    handover_ms: float = 3000.0  # a deposed leader offers its last snapshot to the next this long
    # jobs
    bids_per_zone: int = 4  # an idle member bids for this many jobs per zone
    done_keep: int = 400  # ticks a completed job id is remembered by its zone
    # ticks a dead-declared robot's job stays its own after the round that last
    # heard it: longer than the partitions to ride out, shorter than a job's worth
    job_lease: int = 40

    def __post_init__(self) -> None:
        for f in fields(self):
            if getattr(self, f.name) <= 0:
                raise ValueError(f"{f.name} must be > 0, got {getattr(self, f.name)}")
        if self.handover_lead * self.round_ms <= self.lease_ms + self.round_ms or self.handover_lead <= self.mandate_lead:
            raise ValueError("handover_lead x round_ms must exceed lease_ms + round_ms, and handover_lead mandate_lead")
        if self.lease_ms >= self.election_ms:
            # a new super-leader must not act before old leases ran out
            raise ValueError("lease_ms must be < election_ms")
