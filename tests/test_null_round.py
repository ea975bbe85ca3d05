"""The null round (dirac/sim/null_round.py): the zone round's messages alone,
exactly the pattern of DESIGN §3 per zone and round, through FleetSim."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from dirac.protocol.wire import decode, parse_channel
from dirac.sim.fleet import Scenario, random_starts
from dirac.sim.null_round import NullFleet, floor, leads_of
from dirac.world.maps import load_paper_map
from dirac.world.zones import ZoneLayout

GRID = load_paper_map()
LAYOUT = ZoneLayout(GRID.height, GRID.width, 3, 3, 1)
STARTS = random_starts(GRID, 20, np.random.default_rng(0))


def members_of(layout: ZoneLayout, starts: list[int]) -> dict[int, set[int]]:
    out: dict[int, set[int]] = {}
    for r, c in enumerate(starts):
        for z in layout.membership_table[c]:
            out.setdefault(z, set()).add(r)
    return out


def test_each_zone_with_members_has_one_leader_from_its_core() -> None:
    plan = leads_of(LAYOUT, STARTS)
    led = sorted(ld.zone for leads in plan.values() for ld in leads)
    members = members_of(LAYOUT, STARTS)
    assert led == sorted(members)
    for robot, leads in plan.items():
        for ld in leads:
            assert set(ld.members) == members[ld.zone]
            core = [r for r in ld.members if LAYOUT.owner(STARTS[r]) == ld.zone]
            assert robot == min(core or ld.members)


def test_every_round_is_one_tick_a_state_a_snapshot_and_two_acks_per_member() -> None:
    sim = NullFleet(Scenario(GRID, LAYOUT, STARTS, [], max_ticks=6))
    said: list[tuple[str, object]] = []
    sim.tap = lambda now, channel, data: said.append((channel, decode(channel, data)))
    sim.run()
    members = members_of(LAYOUT, STARTS)
    count: Counter[tuple[int, str, int]] = Counter()
    digests: dict[tuple[int, int], bytes] = {}
    acked: dict[tuple[int, int], set[bytes]] = {}
    for channel, msg in said:
        zone, topic = parse_channel(channel)
        if zone is None:
            continue
        count[zone, topic, msg.tick] += 1
        if topic == "SNAPSHOT":
            digests[zone, msg.tick] = bytes(msg.digest)
            assert [s.robot_id for s in msg.states] == sorted(members[zone])
        elif topic == "TICK_ACK":
            acked.setdefault((zone, msg.tick), set()).add(bytes(msg.digest))
    assert sim.rounds_run > 6 and sim.world.collisions() == 0 and sim.digest_splits == 0
    for z, ids in members.items():
        for k in range(5):  # (rounds every zone completed before the run stopped)
            n = len(ids)
            assert [count[z, t, k] for t in ("GLOBAL_TICK", "DB_UPDATE", "SNAPSHOT", "STATE_ACK", "TICK_ACK")] \
                == [1, n, 1, n, n], (z, k)
            assert acked[z, k] == {digests[z, k]}


def test_a_robot_in_two_zones_waits_for_both_snapshots_before_it_moves() -> None:
    plan_members = members_of(LAYOUT, STARTS)
    both = next(r for r, c in enumerate(STARTS) if len(LAYOUT.membership_table[c]) > 1)
    sim = NullFleet(Scenario(GRID, LAYOUT, STARTS, [], max_ticks=3))
    order: list[str] = []
    node = sim.nodes[both]
    on_snapshot, on_move_done = node._on_snapshot, node.on_move_done
    node._on_snapshot = lambda snap: (order.append(f"snap {snap.zone} {snap.tick}"), on_snapshot(snap))[1]
    node.on_move_done = lambda tick, *a: (order.append(f"done {tick}"), on_move_done(tick, *a))[1]
    sim.run()
    zones = LAYOUT.membership_table[STARTS[both]]
    assert all(both in plan_members[z] for z in zones)
    first_done = order.index("done 0")
    assert sorted(order[:first_done]) == sorted(f"snap {z} 0" for z in zones)


def test_the_floor_counts_the_rounds_messages_per_robot_and_tick() -> None:
    f = floor(Scenario(GRID, LAYOUT, STARTS, [], max_ticks=20))
    memberships = sum(len(LAYOUT.membership_table[c]) for c in STARTS)
    per_round = 3 * memberships / len(STARTS)  # state, state_ack, tick_ack per membership
    # plus each zone's tick and snapshot, and one heartbeat per 100 ms step
    assert f.robots == 20 and f.ticks == 20 and f.collisions == 0
    assert f.msgs_per_robot_tick == pytest.approx(per_round + (2 * len(members_of(LAYOUT, STARTS)) + 1) / 20,
                                                  rel=0.02)
    assert f.us_per_robot_tick > 0


def test_a_floor_with_no_robot_is_an_error_not_a_figure() -> None:
    with pytest.raises(RuntimeError, match="never moved"):
        floor(Scenario(GRID, LAYOUT, [], [], max_ticks=3))
