"""Guidance (dirac.planning.guidance): one-way corridor directions and the
potential fields the planner descends.

Fields are integers in units of 1/SCALE step: with no penalty a field is
exactly SCALE x the BFS distance; a step against the flow of a corridor
costs SCALE x (1 + one_way); entering a goal cell costs SCALE x goal_penalty
more.
"""

from __future__ import annotations

import numpy as np
import pytest

from dirac.planning.guidance import (
    SCALE,
    UNREACHABLE,
    FieldMemo,
    Guidance,
    potentials,
    preferred_directions,
)
from dirac.world.distance import Distances
from dirac.world.grid import CellError, Grid
from dirac.world.movingai import parse_map


def text_map(*rows: str) -> Grid:
    body = "\n".join(rows)
    return parse_map(f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n{body}\n")


# Two parallel 1-wide aisles (rows 3 and 5) between open areas, joined by
# 1-wide side connectors in columns 0 and 4:
AISLES = (
    ".....",  # 0 open
    ".....",  # 1 open
    ".@@@.",  # 2
    ".....",  # 3 aisle A
    ".@@@.",  # 4
    ".....",  # 5 aisle B
    ".@@@.",  # 6
    ".....",  # 7 open
    ".....",  # 8 open
)
W = 5


def rc(cell: int) -> tuple[int, int]:
    return divmod(cell, W)


def test_parallel_aisles_get_opposite_directions() -> None:
    g = text_map(*AISLES)
    pref = {rc(c): step for c, step in preferred_directions(g).items()}
    east, west, south, north = 1, -1, W, -W
    assert pref == {
        (3, 1): east, (3, 2): east, (3, 3): east,  # aisle A
        (5, 1): west, (5, 2): west, (5, 3): west,  # aisle B, the opposite way
        (2, 0): south, (4, 0): south, (6, 0): south,  # connectors in column 0
        (2, 4): north, (4, 4): north, (6, 4): north,  # and column 4, the opposite way
    }  # fmt: skip


def test_junctions_and_open_cells_have_no_direction() -> None:
    g = text_map(*AISLES)
    pref = preferred_directions(g)
    for r, c in [(3, 0), (3, 4), (5, 0), (5, 4)]:  # junctions: three free neighbours
        assert g.cell(r, c) not in pref
    for r in (0, 1, 7, 8):  # the open areas, corners included
        for c in range(W):
            assert g.cell(r, c) not in pref


def test_vertical_aisles_alternate_south_north_by_column_rank() -> None:
    rows = ["".join(r[i] for r in AISLES) for i in range(W)]  # the transposed map
    g = text_map(*rows)
    w = g.width
    pref = preferred_directions(g)
    assert {pref[g.cell(r, 3)] for r in (1, 2, 3)} == {w}  # column 3: south
    assert {pref[g.cell(r, 5)] for r in (1, 2, 3)} == {-w}  # column 5: north


def test_rank_not_spacing_decides_the_alternation() -> None:
    # three aisles, rows 3, 5 and 8 (uneven spacing): east, west, east
    g = text_map(
        "....", "....", ".@@.", "....", ".@@.", "....", ".@@.", ".@@.", "....", ".@@.", "....", "...."
    )
    pref = preferred_directions(g)
    assert [pref[g.cell(r, c)] for r in (3, 5, 8) for c in (1, 2)] == [1, 1, -1, -1, 1, 1]


def test_open_map_has_no_corridors() -> None:
    assert preferred_directions(Grid(np.ones((4, 4), dtype=bool))) == {}


# -- fields ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "rows",
    [AISLES, ("..@..", "..@..", "..@.."), ("....", ".@@.", "....")],
    ids=["aisles", "cut-in-two", "ring"],
)
def test_zero_penalties_give_scaled_bfs_distances(rows) -> None:
    g = text_map(*rows)
    guided = Guidance(g, one_way=0.0, goal_penalty=0.0, goal_cells=[0])
    plain = Distances(g)
    for goal in g.free_cells().tolist():
        f, d = guided.field(goal), plain.field(goal)
        for c in range(g.size):
            want = UNREACHABLE if d[c] == plain.unreachable else SCALE * d[c]
            assert f[c] == want, (goal, c)


def test_a_step_against_the_flow_costs_one_plus_one_way() -> None:
    g = text_map(*AISLES)
    guided = Guidance(g, one_way=2.0)
    a1, a2, a3 = g.cell(3, 1), g.cell(3, 2), g.cell(3, 3)  # aisle A flows east
    assert guided.field(a3)[a2] == SCALE  # with the flow: 1
    assert guided.field(a1)[a2] == SCALE * (1 + 2)  # against it: 1 + one_way
    assert guided.field(a1)[a3] == 2 * SCALE * (1 + 2)
    assert guided.field(a3)[a1] == 2 * SCALE


def test_fractional_one_way_is_rounded_to_field_units() -> None:
    g = text_map(*AISLES)
    guided = Guidance(g, one_way=0.5)
    assert guided.field(g.cell(3, 1))[g.cell(3, 2)] == SCALE + round(0.5 * SCALE)


def test_a_strong_flow_sends_robots_round_the_loop() -> None:
    """Against a one_way of 10, going back two cells of aisle A costs more
    (2 x 11 steps) than the ten-step loop with the flow."""
    g = text_map(*AISLES)
    field = Guidance(g, one_way=10.0).field(g.cell(3, 1))
    assert field[g.cell(3, 3)] == 10 * SCALE
    assert Guidance(g, one_way=2.0).field(g.cell(3, 1))[g.cell(3, 3)] == 6 * SCALE


def test_descending_the_guided_field_takes_the_aisle_with_the_flow() -> None:
    g = text_map(*AISLES)
    guided = Guidance(g, one_way=2.0)
    start, goal = g.cell(4, 0), g.cell(4, 4)  # on the connectors: via aisle A or B
    f = guided.field(goal)
    path, at = [start], start
    while at != goal:
        at = min(g.neighbors(at), key=lambda u: (f[u], u))
        assert f[at] < f[path[-1]]
        path.append(at)
    assert g.cell(3, 2) in path and g.cell(5, 2) not in path  # east-bound aisle A


def test_entering_a_goal_cell_costs_the_goal_penalty() -> None:
    g = Grid(np.ones((3, 3), dtype=bool))  # no corridors, so no one-way costs
    guided = Guidance(g, one_way=2.0, goal_cells=[4], goal_penalty=1.0)
    assert guided.field(1)[7] == 3 * SCALE  # 2 steps through the centre + its penalty
    assert guided.field(1)[0] == SCALE
    assert guided.field(4)[1] == 2 * SCALE  # entering the goal cell itself costs too
    four_steps = Guidance(g, goal_cells=[4], goal_penalty=5.0).field(1)[7]
    assert four_steps == 4 * SCALE  # round the edge rather than pay 5


def test_negative_penalties_are_rejected() -> None:
    g = Grid(np.ones((2, 2), dtype=bool))
    with pytest.raises(ValueError, match="penalties must be >= 0"):
        Guidance(g, one_way=-0.5)
    with pytest.raises(ValueError, match="penalties must be >= 0"):
        Guidance(g, goal_penalty=-1.0)


def test_goal_on_an_obstacle_or_off_the_map_is_a_cell_error() -> None:
    g = text_map("..@", "...")
    guided = Guidance(g)
    with pytest.raises(CellError, match=r"goal 2 \(row 0, col 2\) is on an obstacle"):
        guided.field(2)
    with pytest.raises(CellError, match="off the"):
        guided.field(99)
    with pytest.raises(CellError, match="on an obstacle"):
        guided.prefetch([0, 2])


def test_prefetch_equals_one_at_a_time_and_is_batched() -> None:
    g = text_map(*AISLES)
    goals = g.free_cells().tolist()
    batched = Guidance(g, one_way=2.0, goal_cells=goals[:3], goal_penalty=1.0)
    batched.prefetch(goals + goals[:4], batch=7)
    assert batched.computed == len(goals)
    single = Guidance(g, one_way=2.0, goal_cells=goals[:3], goal_penalty=1.0)
    for t in goals:
        assert list(batched.field(t)) == list(single.field(t))
    assert batched.computed == len(goals)  # all were cached


def test_field_cache_is_bounded() -> None:
    g = text_map(*AISLES)
    one_field = g.size * 4
    guided = Guidance(g, max_bytes=2 * one_field)
    kept = guided.field(0)
    guided.field(1)
    guided.field(2)  # evicts goal 0
    assert guided.computed == 3
    again = guided.field(0)
    assert guided.computed == 4 and list(again) == list(kept)


def test_potentials_choose_plain_distances_only_without_rules() -> None:
    g = text_map(*AISLES)
    d = Distances(g)
    assert potentials(g, d) is d
    assert potentials(g, d, one_way=0.0, goal_cells=[0], goal_penalty=0.0) is d
    assert isinstance(potentials(g, d, one_way=1.0), Guidance)
    assert isinstance(potentials(g, d, goal_cells=[0], goal_penalty=1.0), Guidance)


def test_field_memo_asks_the_provider_once_per_goal_and_is_bounded() -> None:
    g = text_map(*AISLES)
    calls = []

    class Provider:
        def field(self, goal):
            calls.append(goal)
            return [goal]

    memo = FieldMemo(Provider(), limit=2)
    assert memo(0) is memo(0)
    assert calls == [0]
    memo(1)
    memo(2)  # over the limit: the memo is cleared first
    memo(0)
    assert calls == [0, 1, 2, 0]
    assert FieldMemo(Distances(g))(3) == Distances(g).field(3)
