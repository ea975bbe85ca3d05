"""The simulator's stale-assignment shortcut (dirac/sim/stale.py).

A re-announced leader assignment a node already holds is not queued for
it: that is exact only if the node's handler drops it untouched, and if a
robot restarted while such deliveries are in flight gets them after all.
"""

from __future__ import annotations

import copy
import dataclasses

import dirac_msgs as m
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dirac.jobs_stream import random_jobs
from dirac.protocol.config import ProtocolConfig
from dirac.protocol.jobs import path_cost
from dirac.protocol.node import Node
from dirac.protocol.planner import ZonePlanner
from dirac.protocol.wire import decode, zone_channel
from dirac.sim.fleet import FleetSim, Scenario, random_starts
from dirac.sim.stale import Parked, stale_assignment
from dirac.world.distance import Distances
from dirac.world.grid import Grid
from dirac.world.maps import load_paper_map
from dirac.world.zones import ZoneLayout

GRID = Grid(np.ones((6, 8), dtype=bool))
LAYOUT = ZoneLayout(6, 8, 1, 2, 1)


def assignment(super_term: int, zone: int, leader: int, term: int) -> m.leader_assignment_t:
    a = m.leader_assignment_t()
    a.super_term, a.zone, a.leader_id, a.leader_term = super_term, zone, leader, term
    return a


def state(n: Node) -> dict:
    keep = ("leaders", "terms", "named_by", "vacant", "handover", "super_term_seen", "subs", "stable", "_key")
    return copy.deepcopy({k: getattr(n, k) for k in keep} | {"leading": sorted(n.leading)})


def test_a_stale_assignment_changes_nothing_and_a_newer_one_is_not_stale() -> None:
    n = Node(1, 9, GRID, LAYOUT, ProtocolConfig(), ZonePlanner(GRID, LAYOUT), path_cost(Distances(GRID)), 3)
    n.start(0.0)
    a = assignment(2, 0, 1, 10)
    assert not stale_assignment(n, a)
    n.handle_msg(zone_channel(a.zone, "LEADER"), a, 1.0)
    before = state(n)
    for old in (assignment(2, 0, 2, 9), assignment(1, 0, 2, 11)):  # older term, older super
        assert stale_assignment(n, old)
        assert n.handle_msg(zone_channel(old.zone, "LEADER"), old, 2.0) == []
        assert state(n) == before
    # again, to the zone's leader itself: delivered (a later floor moves its
    # first round on, see ZoneLeader.raise_floor); the same floor changes nothing
    assert not stale_assignment(n, a)
    n.handle_msg(zone_channel(a.zone, "LEADER"), a, 2.0)
    assert state(n) == before
    assert not stale_assignment(n, assignment(2, 0, 2, 11))
    assert not stale_assignment(n, assignment(2, 1, 2, 1))  # another zone
    other = assignment(2, 1, 7, 12)  # zone 1, led by robot 7
    n.handle_msg(zone_channel(other.zone, "LEADER"), other, 2.0)
    assert stale_assignment(n, other)  # heard once: its repeats change nothing here


ASSIGNMENTS = st.builds(
    lambda sup, zone, leader, seq, by: assignment(sup + by, zone, leader, (sup << 24) | seq),
    st.integers(1, 3), st.integers(0, 1), st.sampled_from([1, 2, 7, -1]), st.integers(1, 3), st.integers(0, 1))


@settings(max_examples=300, deadline=None)
@given(st.lists(ASSIGNMENTS, min_size=1, max_size=12))
def test_stale_means_unchanged_and_stays_stale(seq: list[m.leader_assignment_t]) -> None:
    """Any order of assignments, re-announcements by later super-leaders
    among them (``by``: a leader term learnt from an earlier one): one the
    shortcut would park changes nothing when handled, and stays parkable
    whatever comes after."""
    n = Node(1, 9, GRID, LAYOUT, ProtocolConfig(), ZonePlanner(GRID, LAYOUT), path_cost(Distances(GRID)), 3)
    n.start(0.0)
    parked: list[m.leader_assignment_t] = []
    for i, a in enumerate(seq):
        if stale_assignment(n, a):
            before = state(n)
            n.handle_msg(zone_channel(a.zone, "LEADER"), a, 1.0 + i)
            assert state(n) == before
            parked.append(a)
        else:
            n.handle_msg(zone_channel(a.zone, "LEADER"), a, 1.0 + i)
        assert all(stale_assignment(n, p) for p in parked)


def test_parked_events_are_taken_once_and_only_when_later() -> None:
    p = Parked()
    ev = [(5.0, 1, 3, "C", b"", None, None), (6.0, 2, 4, "C", b"", None, None), (7.0, 3, 3, "C", b"", None, None),
          (7.5, 4, 3, "C", b"", None, None)]
    p.park(4.0, [e[0] for e in ev], [e[2] for e in ev], 0, {3}, "C", b"", None)  # the last one was queued
    assert p.take(3, (5.0, 1)) == [ev[2]]  # the first was already due
    assert p.take(3, (0.0, 0)) == [ev[0]]
    assert p.take(3, (0.0, 0)) == []
    assert p.take(4, (0.0, 0)) == [ev[1]]
    p.park(1.0, [9.0], [4], 10, set(), "C", b"", None)
    p.park(8.0, [], [], 11, set(), "C", b"", None)  # prunes the first send: all its copies are past
    assert p.take(4, (0.0, 0)) == [(9.0, 11, 4, "C", b"", None, None)]


class RestartAfterReannouncement(FleetSim):
    """Crashes and restarts, right after a leader assignment goes out, the
    lowest robot it goes to that already holds it, the first few times: with the
    shortcut its copy was parked, and the new node must get it."""

    def __init__(self, sc: Scenario) -> None:
        super().__init__(sc)
        self.restarts = 0
        self.reinjected = 0

    def _publish(self, src, p) -> None:
        msg = decode(p.channel, p.data) if p.channel.endswith("_LEADER") else None
        hearing = set(self.net.subscribers(p.channel))
        holders = [] if msg is None else [r for r in sorted(self.nodes)
                                          if r != src and r in hearing and stale_assignment(self.nodes[r], msg)]
        super()._publish(src, p)
        if holders and self.restarts < 3:
            self.restarts += 1
            r = holders[0]
            self._crash(r, "test")
            queued = len(self.events)
            self._restart(r)
            self.reinjected += len(self.events) > queued


def test_a_robot_restarted_while_parked_deliveries_fly_gets_them() -> None:
    grid = load_paper_map()
    layout = ZoneLayout(grid.height, grid.width, 3, 3, 1)
    rng = np.random.default_rng(2)
    starts = random_starts(grid, 12, rng)
    sc = Scenario(grid, layout, starts, random_jobs(grid, layout, 6, rng), seed=2, max_ticks=150)
    shortcut = RestartAfterReannouncement(sc)
    a = shortcut.run().summary
    plain = RestartAfterReannouncement(dataclasses.replace(sc, share=False))
    b = plain.run().summary
    assert shortcut.restarts == plain.restarts == 3
    assert shortcut.reinjected == 3 and shortcut.parked.count > 0 and plain.parked.count == 0
    assert a["collisions"] == 0 and a["digest_splits"] == 0
    assert a["digest"] == b["digest"] and a["messages_per_robot_per_tick"] == b["messages_per_robot_per_tick"]
