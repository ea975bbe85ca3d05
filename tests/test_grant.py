"""The grant rule (dirac.planning.grant, DESIGN §3 "Borders" and "Following").

Exact results on hand-built proposals, plus a property test: whatever a
resolver proposes, the granted moves never share a cell, never swap, never
close a ring, never enter an unowned, blocked or non-adjacent cell, and a
robot only follows an occupant that is granted its move out.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dirac.planning.grant import grant
from dirac.planning.state import RobotState, by_priority
from dirac.world.grid import Grid
from dirac.world.movingai import parse_map
from dirac.world.zones import ZoneLayout
from sim_backend.validator import validate


def open_grid(height: int, width: int) -> Grid:
    return Grid(np.ones((height, width), dtype=bool))


def run_grant(grid, layout, zone, cells, proposed, order=None, blocked=()):
    members = [RobotState(i, c) for i, c in enumerate(cells)]
    if order is None:
        order = list(range(len(cells)))  # robot 0 highest
    return grant(
        zone, members, proposed, order, layout.owner_table, grid.neighbor_table, blocked
    )


def one_zone(grid: Grid) -> ZoneLayout:
    return ZoneLayout(grid.height, grid.width, 1, 1)


# -- one robot per cell --------------------------------------------------------


def test_contested_cell_goes_to_the_higher_priority() -> None:
    g = open_grid(1, 3)  # cells 0 1 2
    z = one_zone(g)
    assert run_grant(g, z, 0, [0, 2], [1, 1], order=[0, 1]) == {0: 1}
    assert run_grant(g, z, 0, [0, 2], [1, 1], order=[1, 0]) == {1: 1}


def test_contested_cell_three_claimants_only_the_first_in_order() -> None:
    g = open_grid(3, 3)  # centre 4; robots on 1, 3, 5 all want it
    z = one_zone(g)
    got = run_grant(g, z, 0, [1, 3, 5], [4, 4, 4], order=[2, 0, 1])
    assert got == {2: 4}


def test_contested_by_priority_from_robot_state() -> None:
    """The order the zone uses comes from state.priority: job priority first."""
    g = open_grid(1, 3)
    z = one_zone(g)
    members = [RobotState(0, 0, goal=2), RobotState(1, 2, goal=0, job_priority=5)]
    got = grant(0, members, [1, 1], by_priority(members), z.owner_table, g.neighbor_table)
    assert got == {1: 1}


def test_loser_of_a_contest_is_absent_not_granted_its_own_cell() -> None:
    g = open_grid(1, 3)
    z = one_zone(g)
    got = run_grant(g, z, 0, [0, 2], [1, 1])
    assert 1 not in got


def test_waits_are_not_listed() -> None:
    g = open_grid(1, 3)
    z = one_zone(g)
    assert run_grant(g, z, 0, [0, 2], [0, 2]) == {}


# -- swaps and rings -----------------------------------------------------------


def test_swap_is_denied_to_both() -> None:
    g = open_grid(1, 2)
    z = one_zone(g)
    assert run_grant(g, z, 0, [0, 1], [1, 0]) == {}
    assert run_grant(g, z, 0, [0, 1], [1, 0], order=[1, 0]) == {}


def test_rotation_ring_on_a_2x2_block_is_denied_entirely() -> None:
    g = open_grid(2, 2)  # 0 1 / 2 3; clockwise 0->1->3->2->0
    z = one_zone(g)
    cells = [0, 1, 3, 2]
    proposed = [1, 3, 2, 0]
    for order in ([0, 1, 2, 3], [3, 2, 1, 0], [2, 0, 3, 1]):
        assert run_grant(g, z, 0, cells, proposed, order=order) == {}


def test_train_feeding_into_a_ring_is_denied() -> None:
    """A robot behind a ring member is a follower behind a denied robot."""
    g = open_grid(2, 3)  # 0 1 2 / 3 4 5: ring 0->1->4->3->0, robot on 2 wants 1
    z = one_zone(g)
    cells = [0, 1, 4, 3, 2]
    proposed = [1, 4, 3, 0, 1]
    assert run_grant(g, z, 0, cells, proposed) == {}
    # the outsider outranks the ring's own claimant of cell 1: the ring is
    # broken (robot 0 stays), every link waits on it, so the outsider waits too
    assert run_grant(g, z, 0, cells, proposed, order=[4, 0, 1, 2, 3]) == {}
    # the outsider going elsewhere is unaffected by the ring
    assert run_grant(g, z, 0, cells, [1, 4, 3, 0, 5]) == {4: 5}


def test_larger_ring_of_six_is_denied() -> None:
    g = open_grid(2, 3)  # 0 1 2 / 3 4 5: ring 0->1->2->5->4->3->0
    z = one_zone(g)
    cells = [0, 1, 2, 5, 4, 3]
    proposed = [1, 2, 5, 4, 3, 0]
    assert run_grant(g, z, 0, cells, proposed) == {}


# -- trains and followers ------------------------------------------------------


def test_train_ending_at_a_free_cell_is_granted_whole() -> None:
    g = open_grid(1, 5)  # robots on 0 1 2 all step right; 3 is free
    z = one_zone(g)
    cells, proposed = [0, 1, 2], [1, 2, 3]
    for order in ([0, 1, 2], [2, 1, 0], [1, 0, 2]):
        assert run_grant(g, z, 0, cells, proposed, order=order) == {0: 1, 1: 2, 2: 3}


def test_train_around_a_corner_is_granted_whole() -> None:
    g = open_grid(2, 2)  # 0 -> 1 -> 3, cell 2 holds a waiting robot
    z = one_zone(g)
    assert run_grant(g, z, 0, [0, 1, 2], [1, 3, 2]) == {0: 1, 1: 3}


def test_follower_behind_a_waiting_robot_is_denied() -> None:
    g = open_grid(1, 4)
    z = one_zone(g)
    assert run_grant(g, z, 0, [0, 1, 2], [1, 2, 2]) == {}


def test_followers_behind_a_robot_that_lost_its_contest_are_denied() -> None:
    g = open_grid(1, 5)  # 0 1 2 [3] 4: robots on 0,1,2 step right, robot on 4 wants 3
    z = one_zone(g)
    cells, proposed = [0, 1, 2, 4], [1, 2, 3, 3]
    # robot 3 (on cell 4) outranks robot 2: the whole train stays
    assert run_grant(g, z, 0, cells, proposed, order=[3, 0, 1, 2]) == {3: 3}
    # robot 2 outranks robot 3: the whole train moves, robot 3 waits
    assert run_grant(g, z, 0, cells, proposed, order=[2, 3, 0, 1]) == {0: 1, 1: 2, 2: 3}


def test_follower_behind_a_robot_moving_out_of_the_zone_is_denied() -> None:
    """Zone 0 does not grant the leader's move into zone 1's cell, so it
    cannot let a robot follow it; zone 1 grants the leader alone."""
    g = open_grid(1, 6)  # zone 0 owns 0..2, zone 1 owns 3..5
    z = ZoneLayout(1, 6, 1, 2)
    cells, proposed = [1, 2], [2, 3]
    assert run_grant(g, z, 0, cells, proposed) == {}
    assert run_grant(g, z, 1, cells, proposed) == {1: 3}


# -- ownership, adjacency, blocked cells -------------------------------------


def test_moves_into_unowned_cells_are_never_granted() -> None:
    g = open_grid(1, 6)
    z = ZoneLayout(1, 6, 1, 2)
    assert run_grant(g, z, 0, [2], [3]) == {}
    assert run_grant(g, z, 1, [2], [3]) == {0: 3}
    assert run_grant(g, z, 1, [3], [2]) == {}
    assert run_grant(g, z, 0, [3], [2]) == {0: 2}


def test_unowned_claim_does_not_block_an_owned_one() -> None:
    """A higher robot's invalid claim must not shadow a lower robot's valid one."""
    g = open_grid(3, 3)
    z = one_zone(g)
    # robot 0 on 0 claims 4 (a diagonal, not a neighbour); robot 1 on 1 claims 4 too
    assert run_grant(g, z, 0, [0, 1], [4, 4]) == {1: 4}


@pytest.mark.parametrize(
    "cells, proposed",
    [
        ([0], [2]),  # two steps along the row
        ([0], [4]),  # diagonal
        ([2], [3]),  # end of row 0 to start of row 1: adjacent numbers, not neighbours
        ([3], [2]),
        ([0], [8]),
    ],
)
def test_moves_to_non_neighbours_are_never_granted(cells, proposed) -> None:
    g = open_grid(3, 3)
    z = one_zone(g)
    assert run_grant(g, z, 0, cells, proposed) == {}


def test_move_onto_an_obstacle_is_never_granted() -> None:
    g = parse_map("type octile\nheight 1\nwidth 3\nmap\n.@.\n")
    z = one_zone(g)
    assert run_grant(g, z, 0, [0], [1]) == {}


def test_blocked_cells_are_never_entered() -> None:
    g = open_grid(1, 4)
    z = one_zone(g)
    assert run_grant(g, z, 0, [0], [1], blocked={1}) == {}
    # a train towards a blocked cell stays whole
    assert run_grant(g, z, 0, [0, 1], [1, 2], blocked={2}) == {}
    # a lower robot's claim of a free cell is unaffected by another blocked one
    assert run_grant(g, z, 0, [0, 3], [1, 2], blocked={1}) == {1: 2}


def test_blocked_cell_does_not_shadow_a_lower_claimant_elsewhere() -> None:
    g = open_grid(3, 3)
    z = one_zone(g)
    # robot 0 claims blocked 4; robot 1 on 2 claims 5: unaffected
    assert run_grant(g, z, 0, [1, 2], [4, 5], blocked={4}) == {1: 5}


# -- the rule as a property --------------------------------------------------

MAPS = [
    open_grid(3, 3),
    open_grid(2, 4),
    parse_map("type octile\nheight 3\nwidth 4\nmap\n....\n.@@.\n....\n"),
]


@st.composite
def proposals(draw: st.DrawFn):
    g = draw(st.sampled_from(MAPS))
    rows = draw(st.integers(1, g.height))
    cols = draw(st.integers(1, g.width))
    z = ZoneLayout(g.height, g.width, rows, cols)
    free = g.free_cells().tolist()
    n = draw(st.integers(1, len(free)))
    cells = draw(st.permutations(free))[:n]
    proposed = []
    for c in cells:
        choice = draw(st.sampled_from([c, *g.neighbors(c), *range(g.size)]))
        proposed.append(choice)
    order = draw(st.permutations(range(n)))
    zone = draw(st.integers(0, len(z) - 1))
    blocked = set(draw(st.lists(st.sampled_from(free), max_size=2)))
    return g, z, zone, list(cells), proposed, list(order), blocked


@settings(max_examples=300, deadline=None)
@given(proposals())
def test_grants_always_satisfy_the_rule(case) -> None:
    g, z, zone, cells, proposed, order, blocked = case
    got = run_grant(g, z, zone, cells, proposed, order=order, blocked=blocked)
    nxt = list(cells)
    for robot, cell in got.items():
        assert cell == proposed[robot]
        assert cell != cells[robot]
        assert z.owner(cell) == zone
        assert cell in g.neighbors(cells[robot])
        assert cell not in blocked
        nxt[robot] = cell
    # at most one robot per cell, and only into a cell its occupant leaves
    assert len(set(nxt)) == len(nxt)
    occupant = {c: k for k, c in enumerate(cells)}
    for robot, cell in got.items():
        j = occupant.get(cell)
        assert j is None or j in got, "entered a cell whose occupant stays"
    # the higher claimant of a valid cell is never beaten by a lower one
    rank = {k: r for r, k in enumerate(order)}
    for robot, cell in got.items():
        for k in range(len(cells)):
            if k != robot and proposed[k] == cell and rank[k] < rank[robot]:
                valid = (
                    cell in g.neighbors(cells[k]) and z.owner(cell) == zone and cell not in blocked
                )
                assert not valid, f"robot {k} outranks {robot} for cell {cell}"
    # the independent validator agrees: no swap, no rotation, no vertex conflict
    report = validate(g.free, [cells, nxt], forbid_rotations=True)
    assert report.ok, str(report)


@settings(max_examples=200, deadline=None)
@given(proposals())
def test_a_lone_highest_claimant_into_a_free_cell_is_granted(case) -> None:
    """Not only safe but live: the rule does not deny a move it could grant."""
    g, z, zone, cells, proposed, order, blocked = case
    got = run_grant(g, z, zone, cells, proposed, order=order, blocked=blocked)
    held = set(cells)
    for r_pos, k in enumerate(order):
        t = proposed[k]
        if t in held or t in blocked or z.owner(t) != zone or t not in g.neighbors(cells[k]):
            continue
        higher = [j for j in order[:r_pos] if proposed[j] == t and t in g.neighbors(cells[j])]
        if not higher:
            assert got.get(k) == t
