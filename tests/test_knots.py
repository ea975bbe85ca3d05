"""The knot resolver (dirac.planning.knots): window, untangle, compress.

``untangle`` on a hand-built connector knot -- a robot parked on its goal in
a junction must step aside and come back for another to pass -- must return
routes that, applied tick by tick, the independent validator accepts, that
bring the stuck robot strictly closer to its goal and leave nobody farther
from its own than it started. ``compress`` must never merge single steps
into a swap, a ring, or a move into a cell held at the start of the tick.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dirac.planning.knots import WIDEST, compress, escalate, single_moves, untangle, window
from dirac.world.distance import Distances
from dirac.world.grid import Grid
from dirac.world.movingai import parse_map
from sim_backend.validator import validate


def text_map(*rows: str) -> Grid:
    body = "\n".join(rows)
    return parse_map(f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n{body}\n")


def fields(g: Grid, goals):
    d = Distances(g)
    return [d.field(t) for t in goals]


def everywhere(_cell: int) -> bool:
    return True


def apply(cells, routes):
    """The configurations the routes give, tick by tick: a robot without a
    route stays, and one whose route has ended stays on its last cell."""
    assert all(routes.values()), "an empty route"
    length = max(len(r) for r in routes.values())
    at = lambda k, t: routes[k][min(t, len(routes[k]) - 1)] if k in routes else cells[k]  # noqa: E731
    return [list(cells)] + [[at(k, t) for k in range(len(cells))] for t in range(length)]


def check_routes(g, cells, dist, center, routes, allowed=everywhere):
    configs = apply(cells, routes)
    report = validate(g.free, configs, forbid_rotations=True)
    assert report.ok, str(report)
    for a, b in zip(configs, configs[1:]):
        for k in range(len(cells)):
            if a[k] != b[k]:
                assert b[k] not in a, "a robot followed another inside a knot tick"
                assert allowed(b[k]), f"robot {k} entered cell {b[k]} outside the window"
    end = configs[-1]
    assert dist[center][end[center]] < dist[center][cells[center]]
    for k in range(len(cells)):
        assert dist[k][end[k]] <= dist[k][cells[k]], f"robot {k} left farther from its goal"
    return configs


# The connector knot:
#
#     . . P . .      P parked on its goal at the junction (0,2)
#     . @ S @ .      S in the pocket (1,2), its goal the bottom-left (1,0)
#
# and robot B on (0,0) wanting (0,1). S can leave only through P's cell.
KNOT = (".....", ".@.@.")


def knot():
    g = text_map(*KNOT)
    cells = [g.cell(1, 2), g.cell(0, 2), g.cell(0, 0)]
    goals = [g.cell(1, 0), g.cell(0, 2), g.cell(0, 1)]
    return g, cells, goals, fields(g, goals)


def test_connector_knot_is_untied() -> None:
    g, cells, goals, dist = knot()
    routes = untangle(0, cells, dist, [0, 1, 2], g.neighbor_table, everywhere)
    assert set(routes) == {0, 1, 2}
    configs = check_routes(g, cells, dist, 0, routes)
    # the best the window allows: everyone on its goal; P stepped aside and came back
    assert configs[-1] == goals
    trail_p = [q[1] for q in configs]
    assert any(c != goals[1] for c in trail_p) and trail_p[-1] == goals[1]


def test_connector_knot_within_a_smaller_window_still_makes_progress() -> None:
    g, cells, goals, dist = knot()
    away = {g.cell(0, 4)}
    allowed = lambda c: c not in away  # noqa: E731 - e.g. a cell another zone owns
    routes = untangle(0, cells, dist, [0, 1, 2], g.neighbor_table, allowed)
    assert routes
    check_routes(g, cells, dist, 0, routes, allowed)
    # the robots left out of a knot stay put; with cap=2 B is one of them
    routes = untangle(0, cells, dist, [0, 1, 2], g.neighbor_table, everywhere, cap=2)
    assert 2 not in routes
    check_routes(g, cells, dist, 0, routes)


def test_knot_with_no_room_returns_nothing() -> None:
    g, cells, goals, dist = knot()
    # without (0,3) and (0,4) P has nowhere to step aside but (0,1), and then
    # B, which must not end up farther from its goal, blocks the way
    allowed = lambda c: c not in {g.cell(0, 3), g.cell(0, 4)}  # noqa: E731
    assert untangle(0, cells, dist, [0, 1, 2], g.neighbor_table, allowed) == {}


def test_parked_robot_in_a_pocketless_corridor_cannot_be_passed() -> None:
    g = text_map(".......")
    cells, goals = [2, 3], [6, 3]  # robot 0 right behind robot 1, parked on its goal
    dist = fields(g, goals)
    assert untangle(0, cells, dist, [0, 1], g.neighbor_table, everywhere) == {}


def test_robot_on_its_goal_needs_nothing() -> None:
    g = text_map(".....")
    cells, goals = [0, 1], [0, 4]
    assert untangle(0, cells, fields(g, goals), [0, 1], g.neighbor_table, everywhere) == {}


def test_search_budget_is_respected() -> None:
    g, cells, goals, dist = knot()
    assert untangle(0, cells, dist, [0, 1, 2], g.neighbor_table, everywhere, max_nodes=1) == {}


def test_untangle_is_deterministic() -> None:
    g, cells, goals, dist = knot()
    runs = [untangle(0, cells, dist, [0, 1, 2], g.neighbor_table, everywhere) for _ in range(3)]
    assert runs[0] == runs[1] == runs[2]



# A loop of 1-wide aisles around a block: robot 0 must pass robot 1, whose
# goal lies just before its own, so it has to go round the block.
LOOP = (".......", ".@@@@@.", ".......")


def test_first_tries_are_the_small_window() -> None:
    g, cells, goals, dist = knot()
    assert escalate(0, cells, dist, g.neighbor_table, everywhere, 1) == untangle(
        0, cells, dist, (), g.neighbor_table, everywhere, radius=4, cap=4, max_nodes=2000
    )


def test_a_knot_that_resists_is_untied_in_a_wider_window() -> None:
    g = text_map(*LOOP)
    cells, goals = [g.cell(2, 1), g.cell(2, 3)], [g.cell(2, 5), g.cell(2, 4)]
    dist = fields(g, goals)
    first = escalate(0, cells, dist, g.neighbor_table, everywhere, 1)
    assert first[0][-1] != goals[0]  # the small window cannot reach round the block
    for attempt in range(4, WIDEST + 3):
        routes = escalate(0, cells, dist, g.neighbor_table, everywhere, attempt)
        configs = check_routes(g, cells, dist, 0, routes)
        assert configs[-1][0] == goals[0]


def test_escalation_is_deterministic() -> None:
    g = text_map(*LOOP)
    cells, goals = [g.cell(2, 1), g.cell(2, 3)], [g.cell(2, 5), g.cell(2, 4)]
    dist = fields(g, goals)
    runs = [escalate(0, cells, dist, g.neighbor_table, everywhere, 5) for _ in range(2)]
    assert runs[0] == runs[1]

MAPS = [
    text_map(*KNOT),
    text_map("....", ".@..", "...."),
    text_map("..@.", ".@..", "....", "@..."),
    text_map("......"),
    Grid(np.ones((3, 3), dtype=bool)),
]


@st.composite
def knots(draw: st.DrawFn):
    g = draw(st.sampled_from(MAPS))
    free = g.free_cells().tolist()
    n = draw(st.integers(1, min(5, len(free))))
    cells = draw(st.permutations(free))[:n]
    goals = draw(st.permutations(free))[:n]
    out = set(draw(st.lists(st.sampled_from(free), max_size=2))) - set(cells)
    return (
        g,
        list(cells),
        list(goals),
        draw(st.integers(0, n - 1)),
        out,
        draw(st.integers(1, 5)),
        draw(st.integers(1, 5)),
    )


@settings(max_examples=250, deadline=None)
@given(knots())
def test_untangle_routes_are_always_valid_and_make_progress(case) -> None:
    g, cells, goals, center, out, radius, cap = case
    dist = fields(g, goals)
    allowed = lambda c: c not in out  # noqa: E731
    routes = untangle(
        center, cells, dist, list(range(len(cells))), g.neighbor_table, allowed, radius, cap
    )
    if routes:
        check_routes(g, cells, dist, center, routes, allowed)


# -- window and single moves ----------------------------------------------------


def test_window_counts_steps_and_respects_allowed() -> None:
    g = text_map(".......")
    assert window(3, g.neighbor_table, everywhere, 2) == {3: 0, 2: 1, 4: 1, 1: 2, 5: 2}
    assert window(3, g.neighbor_table, lambda c: c != 4, 2) == {3: 0, 2: 1, 1: 2}
    assert window(3, g.neighbor_table, everywhere, 0) == {3: 0}


def test_single_moves_step_one_robot_into_a_free_cell() -> None:
    got = set(single_moves((0, 1), [(0, 1, 3), (1, 0, 2)]))
    assert got == {(0, 3, (3, 1)), (1, 2, (0, 2))}  # (robot, its new cell, configuration)


# -- compress ------------------------------------------------------------------


def test_compress_merges_independent_steps() -> None:
    path = [(0, 5), (1, 5), (1, 6)]
    assert compress(path) == [(0, 5), (1, 6)]


def test_compress_keeps_a_follower_a_tick_behind() -> None:
    # line 0-1-2: robot 0 on 1 steps to 2, then robot 1 on 0 steps into 1
    path = [(1, 0), (2, 0), (2, 1)]
    assert compress(path) == path


def test_compress_never_merges_into_a_swap() -> None:
    # robots on 0 and 1 trade places through the side cell 2 (a pocket off 0)
    path = [(0, 1), (2, 1), (2, 0), (1, 0)]
    out = compress(path)
    assert out == path
    for a, b in zip(out, out[1:]):
        assert not (b[0] == a[1] and b[1] == a[0])


def test_compress_moves_a_robot_at_most_once_a_tick() -> None:
    path = [(0, 9), (1, 9), (2, 9), (2, 8)]
    assert compress(path) == [(0, 9), (1, 9), (2, 8)]


def test_compress_of_a_single_configuration_is_itself() -> None:
    assert compress([(4, 7)]) == [(4, 7)]


GRID = Grid(np.ones((3, 4), dtype=bool))


@st.composite
def single_step_paths(draw: st.DrawFn):
    free = GRID.free_cells().tolist()
    n = draw(st.integers(1, 5))
    q = tuple(draw(st.permutations(free))[:n])
    path = [q]
    for _ in range(draw(st.integers(0, 14))):
        k = draw(st.integers(0, n - 1))
        options = [u for u in GRID.neighbors(q[k]) if u not in q]
        if not options:
            continue
        u = draw(st.sampled_from(options))
        q = q[:k] + (u,) + q[k + 1 :]
        path.append(q)
    return path


@settings(max_examples=300, deadline=None)
@given(single_step_paths())
def test_compress_is_safe_and_faithful(path) -> None:
    out = compress(path)
    assert out[0] == path[0] and out[-1] == path[-1]
    assert len(out) <= len(path)
    report = validate(GRID.free, out, forbid_rotations=True)
    assert report.ok, str(report)
    for a, b in zip(out, out[1:]):
        assert a != b
        for k in range(len(a)):
            if a[k] != b[k]:
                assert b[k] not in a, "merged a move into a cell held at the start of the tick"
    # every robot visits the same cells in the same order
    for k in range(len(path[0])):
        def visits(seq):
            v = [seq[0][k]]
            for q in seq[1:]:
                if q[k] != v[-1]:
                    v.append(q[k])
            return v

        assert visits(out) == visits(path)
