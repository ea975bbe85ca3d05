"""Hypothesis stateful tests of the zone round and of job assignment: a
leader fed states, acks, jobs, bids and done reports in any order, with
any member silent at any time, keeps its invariants."""
import dirac_msgs as m
import numpy as np
from hypothesis import settings, strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, rule

from dirac.protocol import snapshot as snap
from dirac.protocol.agent_state import to_message
from dirac.protocol.config import ProtocolConfig
from dirac.protocol.io import Publish
from dirac.protocol.leader import COLLECT, EXECUTE, ZoneLeader
from dirac.protocol.wire import decode
from dirac.planning.state import RobotState
from dirac.world.grid import Grid
from dirac.world.zones import ZoneLayout

GRID = Grid(np.ones((5, 5), dtype=bool))
LAYOUT = ZoneLayout(5, 5, 1, 1, 1)
CFG = ProtocolConfig()
TERM = 2
ROBOTS = range(4)
CELLS = {0: 0, 1: 6, 2: 12, 3: 18}


class ZoneRound(RuleBasedStateMachine):
    def __init__(self):
        super().__init__()
        self.now = 0.0
        self.snaps: list = []
        self.accepted: set[int] = set()
        self.committed_jobs: set[int] = set()  # in a snapshot whose round completed
        self.confirmed: dict[int, int] = {}
        self.bids: dict[int, dict[int, int]] = {}  # robot -> job -> cost, carried by its next state
        self.reached: dict[int, int] = {}  # robot -> job it reports done in its next state
        self.ldr = ZoneLeader(0, 0, TERM, GRID, LAYOUT, CFG, {0: (0, TERM)}, None, -1, 0.0, lambda: 0,
                              vacant={1})  # the neighbour zone: rounds follow each other freely
        self.ldr.on_timer(0.0)
        self.feed(self.ldr.on_timer(2 * CFG.state_timeout_ms))
        self.now = 2 * CFG.state_timeout_ms
        self.renew()

    def renew(self):
        lease = m.lease_t()
        lease.zone, lease.leader_id, lease.leader_term, lease.stamp = 0, 0, TERM, int(self.now)
        self.feed(self.ldr.on_lease(lease, self.now))

    def feed(self, outputs):
        for o in outputs:
            if not isinstance(o, Publish):
                continue
            msg = decode(o.channel, o.data)
            if o.channel.endswith("SNAPSHOT") and (not self.snaps or self.snaps[-1].digest != msg.digest):
                self.snaps.append(msg)
            elif o.channel.endswith("ROUND_DONE") and self.snaps and msg.tick == self.snaps[-1].tick:
                self.committed_jobs |= {j.job_id for j in self.snaps[-1].jobs}
            elif o.channel == "DIRAC_JOB_ACK" and msg.status == m.job_ack_t.ACCEPTED:
                assert msg.job_id in self.committed_jobs, "acked before its snapshot committed"
                self.accepted.add(msg.job_id)
            elif o.channel == "DIRAC_JOB_DONE":
                assert self.confirmed.setdefault(msg.job_id, msg.robot_id) == msg.robot_id

    @rule(robots=st.sets(st.sampled_from(ROBOTS)))
    def states(self, robots):
        if self.ldr.phase != COLLECT:
            return
        for r in sorted(robots):
            s = to_message(RobotState(r, CELLS[r]), 0, self.ldr.tick, TERM, CELLS[r], (0,),
                           committed_tick=self.ldr.tick - 1, status=m.agent_state_t.IDLE)
            bids = sorted(self.bids.pop(r, {}).items())
            s.n_bids, s.bid_jobs, s.bid_costs = len(bids), [j for j, _ in bids], [c for _, c in bids]
            s.reached_job = self.reached.pop(r, -1)
            self.feed(self.ldr.handle("DB_UPDATE", s, self.now))

    @rule(robots=st.sets(st.sampled_from(ROBOTS)))
    def acks(self, robots):
        if self.ldr.phase != EXECUTE:
            return
        sn = self.ldr.snapshot
        for st_ in sn.states:
            if st_.robot_id in robots:
                a = m.tick_ack_t()
                a.robot_id, a.zone, a.term, a.tick, a.digest, a.cell = st_.robot_id, 0, TERM, sn.tick, sn.digest, st_.cell
                self.feed(self.ldr.handle("TICK_ACK", a, self.now))

    @rule(job=st.integers(0, 5), cell=st.sampled_from(sorted(CELLS.values()) + [24]))
    def job(self, job, cell):
        j = m.job_t()
        j.job_id, j.cell = job, cell
        self.feed(self.ldr.on_job(j, self.now))

    @rule(robot=st.sampled_from(ROBOTS), job=st.integers(0, 5), cost=st.integers(0, 9))
    def bid(self, robot, job, cost):
        self.bids.setdefault(robot, {})[job] = cost  # (in its next state)

    @rule(robot=st.sampled_from(ROBOTS), job=st.integers(0, 5))
    def report(self, robot, job):
        self.reached[robot] = job  # (in its next state)

    @rule(dt=st.sampled_from([1.0, CFG.join_wait_ms, CFG.retransmit_ms, CFG.state_timeout_ms, CFG.round_ms,
                              CFG.exec_timeout_ms]))
    def wait(self, dt):
        self.now += dt
        self.renew()
        self.feed(self.ldr.on_timer(self.now))

    @invariant()
    def snapshots_agree_with_themselves(self):
        ticks = [s.tick for s in self.snaps]
        assert ticks == sorted(set(ticks)), "one snapshot per round, rounds in order"
        done_before: set[int] = set()
        for s in self.snaps:
            assert snap.intact(s)
            held = [a.job_id for a in s.assignments if a.job_id >= 0]
            assert len(held) == len(set(held))
            robots = [a.robot_id for a in s.assignments]
            assert len(robots) == len(set(robots)), "a robot holds one job"
            done = set(s.done_jobs)
            assert not done & {j.job_id for j in s.jobs} and not done & set(held)
            assert {j.job_id for j in s.jobs} >= set(held)
            assert not done_before & set(held), "a done job is never assigned again"
            done_before |= done

    @invariant()
    def done_only_by_its_holder(self):
        for job, robot in self.confirmed.items():
            holders = {a.robot_id for s in self.snaps for a in s.assignments if a.job_id == job}
            assert holders == {robot}


TestZoneRound = ZoneRound.TestCase
TestZoneRound.settings = settings(max_examples=60, stateful_step_count=40, deadline=None)
