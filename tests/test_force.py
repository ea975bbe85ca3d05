"""The paper's force model (dirac.planning.force; dirac-paper.tex, Path Planning).

``classify`` against equations (2)-(6), ``state_of`` (deadlock by ring or by
the stuck counter), and the resolver: a lone robot goes straight, the higher
priority keeps a contested intent, a free side step resolves a head-on
meeting in the open -- and in a 1-wide corridor two robots head-on never get
past each other. That last one is the paper model's known limit (no
backtracking); the default resolver (pibt) is what fixes it.
"""

from __future__ import annotations

import numpy as np
import pytest

from dirac.mapf import solve
from dirac.planning.decision import zone_grants
from dirac.planning.force import (
    DEADLOCK,
    EDGE,
    NONE,
    STATIC,
    VERTEX,
    WAIT,
    ForceResolver,
    _Index,
    classify,
    state_of,
)
from dirac.planning.state import RobotState
from dirac.world.distance import Distances
from dirac.world.grid import Grid
from dirac.world.movingai import parse_map
from dirac.world.zones import ZoneLayout
from sim_backend.validator import validate


def open_grid(height: int, width: int) -> Grid:
    return Grid(np.ones((height, width), dtype=bool))


def text_map(*rows: str) -> Grid:
    body = "\n".join(rows)
    return parse_map(f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n{body}\n")


def resolver_for(g: Grid, seed: int = 0, **kw) -> ForceResolver:
    return ForceResolver(g, ZoneLayout(g.height, g.width, 1, 1), Distances(g), seed=seed, **kw)


# -- classify: equations (2)-(6) -----------------------------------------------


def test_vertex_collision_eq2() -> None:
    # cells 0 and 2 both intend cell 1
    assert classify(0, [0, 2], [1, 1]) == [(VERTEX, 1)]
    assert classify(1, [0, 2], [1, 1]) == [(VERTEX, 0)]


def test_vertex_collision_lists_every_rival() -> None:
    # on a 3x3 map, cells 1, 3 and 5 all intend the centre 4
    assert classify(0, [1, 3, 5], [4, 4, 4]) == [(VERTEX, 1), (VERTEX, 2)]


def test_edge_collision_eq3() -> None:
    assert classify(0, [0, 1], [1, 0]) == [(EDGE, 1)]
    assert classify(1, [0, 1], [1, 0]) == [(EDGE, 0)]


def test_static_collision_eq4() -> None:
    """I(i) = C(j) and I(j) = C(j). Then I(i) = I(j) too, so eq. (2) also
    holds: classify reports both, vertex first."""
    assert classify(0, [0, 1], [1, 1]) == [(VERTEX, 1), (STATIC, 1)]
    # the waiting robot itself is in the wait state
    assert classify(1, [0, 1], [1, 1]) == [(WAIT, 1)]


def test_wait_state_eq5() -> None:
    assert classify(0, [4], [4]) == [(WAIT, 0)]
    # waiting trumps everything: another robot's intent on my cell is its problem
    assert classify(0, [4, 3], [4, 4]) == [(WAIT, 0)]


def test_no_collision_eq6() -> None:
    assert classify(0, [0, 3], [1, 4]) == []
    # following a robot that leaves is no collision (its intent is elsewhere)
    assert classify(0, [0, 1], [1, 2]) == []


def test_ring_of_four_intents_is_no_pairwise_collision() -> None:
    """Robots on a 2x2 block each intending the next cell clockwise: no pair
    meets equations (2)-(4)."""
    cells, intents = [0, 1, 3, 2], [1, 3, 2, 0]
    assert [classify(i, cells, intents) for i in range(4)] == [[], [], [], []]


# -- state_of: deadlock ----------------------------------------------------------


def test_edge_collision_is_a_deadlock_at_once() -> None:
    """A swap is a ring of two: deadlock without waiting for the stuck counter."""
    idx = _Index([0, 1], [1, 0])
    assert state_of(0, idx, stuck=0, deadlock_after=2) == (DEADLOCK, 1)
    assert state_of(1, idx, stuck=0, deadlock_after=2) == (DEADLOCK, 0)


def test_ring_of_four_intents_is_a_deadlock() -> None:
    idx = _Index([0, 1, 3, 2], [1, 3, 2, 0])
    assert idx.waits_in_ring(0)  # the helper itself sees the ring
    assert [state_of(i, idx, 0, 2)[0] for i in range(4)] == [DEADLOCK] * 4


def test_ring_helper_sees_rings_and_not_trains() -> None:
    assert _Index([0, 1, 3, 2], [1, 3, 2, 0]).waits_in_ring(0)
    assert not _Index([0, 1, 2], [1, 2, 3]).waits_in_ring(0)  # a train to a free cell
    assert not _Index([0, 1], [1, 1]).waits_in_ring(0)  # behind a waiting robot


def test_stuck_counter_turns_a_collision_into_deadlock() -> None:
    idx = _Index([0, 2], [1, 1])  # a vertex collision
    assert state_of(0, idx, stuck=0, deadlock_after=2) == (VERTEX, 1)
    assert state_of(0, idx, stuck=1, deadlock_after=2) == (VERTEX, 1)
    assert state_of(0, idx, stuck=2, deadlock_after=2) == (DEADLOCK, 1)
    assert state_of(0, idx, stuck=9, deadlock_after=5) == (DEADLOCK, 1)


def test_stuck_counter_does_not_make_waiting_or_free_robots_deadlocked() -> None:
    assert state_of(0, _Index([4], [4]), stuck=50, deadlock_after=2) == (WAIT, 0)
    assert state_of(0, _Index([0, 3], [1, 4]), stuck=50, deadlock_after=2) == (NONE, 0)


def test_static_collision_state_names_the_waiting_robot() -> None:
    kind, j = state_of(0, _Index([0, 1], [1, 1]), stuck=0, deadlock_after=2)
    assert j == 1 and kind in (VERTEX, STATIC)
    kind, j = state_of(0, _Index([0, 1], [1, 1]), stuck=2, deadlock_after=2)
    assert (kind, j) == (DEADLOCK, 1)


# -- the resolver --------------------------------------------------------------


def test_lone_robot_moves_straight_along_its_route() -> None:
    g = open_grid(5, 5)
    r = resolver_for(g)
    s = RobotState(0, g.cell(2, 0), g.cell(2, 4))
    path = [s.cell]
    for tick in range(6):
        plan = r.decide(0, [s], tick)
        assert plan.evictions == {}
        s = s._replace(cell=plan.moves[0])
        path.append(s.cell)
    assert path == [g.cell(2, c) for c in range(5)] + [g.cell(2, 4)] * 2


def test_lone_robot_solves_in_its_distance() -> None:
    g = text_map("......", ".@@@@.", "......")
    res = solve(g, [g.cell(0, 0)], [g.cell(2, 5)], ZoneLayout(3, 6, 1, 1), resolver="force")
    assert res.solved and res.steps == 7
    d = Distances(g).field(g.cell(2, 5))
    assert [d[q[0]] for q in res.configs] == list(range(7, -1, -1))


def test_intent_is_a_shortest_route_step_or_stay() -> None:
    g = text_map("...", ".@.", "...")
    r = resolver_for(g)
    d = Distances(g).field(g.cell(2, 2))
    for tick in range(4):
        i = r.intent(RobotState(0, g.cell(0, 0), g.cell(2, 2)), tick)
        assert i in g.neighbors(g.cell(0, 0)) and d[i] == d[g.cell(0, 0)] - 1
    assert r.intent(RobotState(0, g.cell(2, 2), g.cell(2, 2)), 0) == g.cell(2, 2)
    assert r.intent(RobotState(0, g.cell(1, 0)), 0) == g.cell(1, 0)  # no goal: hold


@pytest.mark.parametrize("high", [0, 1])
def test_vertex_collision_higher_priority_keeps_its_intent(high: int) -> None:
    g = open_grid(3, 3)
    r = resolver_for(g)
    z = ZoneLayout(3, 3, 1, 1)
    a = RobotState(0, g.cell(1, 0), g.cell(1, 2), job_priority=int(high == 0))
    b = RobotState(1, g.cell(0, 1), g.cell(2, 1), job_priority=int(high == 1))
    centre = g.cell(1, 1)
    assert r.intent(a, 0) == centre and r.intent(b, 0) == centre
    plan = r.decide(0, [a, b], 0)
    assert plan.order == [high, 1 - high]
    assert plan.moves[high] == centre
    granted = zone_grants(r, 0, [a, b], 0, z.owner_table, g.neighbor_table).moves
    assert granted[high] == centre
    assert granted.get(1 - high) != centre


def test_head_on_in_the_open_passes_by_a_side_step() -> None:
    g = open_grid(3, 7)
    starts, goals = [g.cell(1, 0), g.cell(1, 6)], [g.cell(1, 6), g.cell(1, 0)]
    res = solve(g, starts, goals, ZoneLayout(3, 7, 1, 1), resolver="force", max_steps=40)
    assert res.solved and res.steps <= 20
    assert validate(g.free, res.configs, forbid_rotations=True).ok


def test_head_on_in_a_corridor_never_passes_the_papers_limit() -> None:
    """The paper model's known limit: in a 1-wide corridor there is no safe
    side step and no backtracking, so neither robot ever gets past the
    other. The default resolver solves the same instance (test_pibt)."""
    g = open_grid(1, 7)
    res = solve(g, [0, 6], [6, 0], ZoneLayout(1, 7, 1, 1), resolver="force", max_steps=200)
    assert not res.solved and res.steps == 200
    assert all(q[0] < q[1] for q in res.configs)  # nobody ever got past
    assert validate(g.free, res.configs, forbid_rotations=True).ok  # but always safe
    pibt = solve(g, [0, 6], [6, 0], ZoneLayout(1, 7, 1, 1), resolver="pibt", max_steps=200)
    assert not pibt.solved  # sanity: no resolver passes in a pocketless corridor


def test_head_on_in_a_corridor_with_a_pocket_still_never_passes() -> None:
    g = text_map("@@@.@@@", ".......")
    starts, goals = [g.cell(1, 0), g.cell(1, 6)], [g.cell(1, 6), g.cell(1, 0)]
    layout = ZoneLayout(2, 7, 1, 1)
    res = solve(g, starts, goals, layout, resolver="force", max_steps=200)
    assert not res.solved
    assert validate(g.free, res.configs, forbid_rotations=True).ok
    fixed = solve(g, starts, goals, layout, resolver="pibt", max_steps=200)
    assert fixed.solved and fixed.steps <= 30


@pytest.mark.xfail(
    strict=True,
    reason=(
        "the paper's model: four robots on a 2x2 block, each with its goal on the next "
        "cell clockwise, are in deadlock, but force ramping P^s pushes each harder along "
        "the ring, the random side step never outweighs it, and the grant rule denies the "
        "ring, for ever (pibt solves it in 18 steps)"
    ),
)
def test_rotation_ring_in_the_open_is_broken_by_force_ramping() -> None:
    g = open_grid(3, 3)
    starts, goals = [0, 1, 4, 3], [1, 4, 3, 0]
    res = solve(g, starts, goals, ZoneLayout(3, 3, 1, 1), resolver="force", max_steps=100)
    assert res.solved


def test_resolver_is_deterministic_for_a_seed() -> None:
    g = open_grid(4, 4)
    starts, goals = [0, 3, 12, 15], [15, 12, 3, 0]
    runs = [
        solve(g, starts, goals, ZoneLayout(4, 4, 1, 1), resolver="force", seed=7, max_steps=60).configs
        for _ in range(2)
    ]
    assert runs[0] == runs[1]


def test_every_proposal_is_a_wait_or_a_neighbour() -> None:
    g = text_map("....", ".@..", "....")
    r = resolver_for(g, seed=3)
    members = [
        RobotState(0, g.cell(0, 0), g.cell(2, 3)),
        RobotState(1, g.cell(0, 1), g.cell(2, 0)),
        RobotState(2, g.cell(1, 0), g.cell(0, 3), stuck=5),
        RobotState(3, g.cell(2, 2), g.cell(0, 0)),
    ]
    for tick in range(10):
        plan = r.decide(0, members, tick)
        for m, u in zip(members, plan.moves):
            assert u == m.cell or u in g.neighbors(m.cell)
        assert sorted(plan.order) == [0, 1, 2, 3]
