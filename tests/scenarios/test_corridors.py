"""Corridor scenarios: the warehouse livelock and a small warehouse fleet.

* The livelock: two robots whose goals lie in the same 1-wide corridor,
  each on the side the other comes from. Plain PIBT shuttles there for
  ever; the default resolver (corridor swaps, knots, one-way guidance)
  solves it within a step bound.
* A 20-robot instance on a 15x25 warehouse (1-high shelves, 1-wide aisles,
  cross-aisles at the ends and in the middle), solved with 1x1 and 2x2
  zones; the paper's force model does not solve it -- its known limit.

Every trajectory is judged by the independent validator, rotations forbidden.
"""

from __future__ import annotations

import pytest

from dirac.mapf import Bookkeeping, solve
from dirac.planning.decision import FleetStep, PlannerConfig
from dirac.planning.guidance import Guidance
from dirac.planning.pibt import PibtResolver
from dirac.planning.state import RobotState
from dirac.world.distance import Distances
from dirac.world.grid import Grid
from dirac.world.movingai import parse_map
from dirac.world.zones import ZoneLayout
from sim_backend.validator import validate


def text_map(*rows: str) -> Grid:
    body = "\n".join(rows)
    return parse_map(f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n{body}\n")


def solved_cleanly(g: Grid, starts, goals, zones=(1, 1), max_steps=300, **kw):
    res = solve(g, starts, goals, ZoneLayout(g.height, g.width, *zones), max_steps=max_steps, **kw)
    report = validate(g.free, res.configs, forbid_rotations=True, goals=goals)
    assert report.ok, str(report)
    return res


def plain_pibt_run(g: Grid, starts, goals, steps: int):
    """Plain PIBT: no corridor swaps, no knot resolver, plain BFS distances."""
    layout = ZoneLayout(g.height, g.width, 1, 1)
    d = Distances(g)
    step = FleetStep(g, layout, PibtResolver(g, layout, d, swap=False, knot_after=0))
    states = [RobotState(i, s, t) for i, (s, t) in enumerate(zip(starts, goals))]
    book = Bookkeeping(states, d)
    configs = [list(starts)]
    for tick in range(steps):
        states = book.advance(states, step(states, tick))
        configs.append([s.cell for s in states])
    assert validate(g.free, configs, forbid_rotations=True).ok
    return configs


# -- the livelock --------------------------------------------------------------
#
#     A @ @ @ @ @ @ @ B      A wants (1,6), near B's end of the corridor;
#     . . . . . . . . .      B wants (1,2), near A's end. The corridor has no
#     . @ @ @ @ @ @ @ .      branch: one of them must back out of it.

LIVELOCK = text_map(".@@@@@@@.", ".........", ".@@@@@@@.")
L_STARTS = [LIVELOCK.cell(0, 0), LIVELOCK.cell(0, 8)]
L_GOALS = [LIVELOCK.cell(1, 6), LIVELOCK.cell(1, 2)]


def test_plain_pibt_shuttles_for_ever_in_the_livelock() -> None:
    configs = plain_pibt_run(LIVELOCK, L_STARTS, L_GOALS, 300)
    assert all(q != L_GOALS for q in configs)
    tail = configs[-40:]
    assert any(a != b for a, b in zip(tail, tail[1:]))  # still moving: a livelock,
    assert len({tuple(q) for q in tail}) <= 8  # round a short cycle of states


@pytest.mark.parametrize(
    "zones",
    [
        (1, 1),
        (1, 2),
        pytest.param(
            (2, 2),
            marks=pytest.mark.xfail(
                strict=True,
                reason=(
                    "BUG (liveness at zone borders): the same livelock with 2x2 zones on the "
                    "3x9 map (cores rows 0 / 1-2, columns 0-3 / 4-8) is never solved by the "
                    "default resolver (300 steps); 1x1 and 1x2 solve it"
                ),
            ),
        ),
    ],
    ids=["1x1", "1x2", "2x2"],
)
def test_default_resolver_solves_the_livelock(zones) -> None:
    res = solved_cleanly(LIVELOCK, L_STARTS, L_GOALS, zones=zones)
    assert res.solved and res.steps <= 40


def test_force_model_does_not_solve_the_livelock() -> None:
    res = solved_cleanly(LIVELOCK, L_STARTS, L_GOALS, resolver="force")
    assert not res.solved


# -- the warehouse ---------------------------------------------------------------


def warehouse() -> Grid:
    """15 x 25: open rows 0 and 14, shelves on the odd rows (open only in the
    cross-aisle columns 0, 12 and 24), 1-wide aisles on the even rows."""
    rows = []
    for r in range(15):
        if r % 2 == 1:
            rows.append("".join("." if c in (0, 12, 24) else "@" for c in range(25)))
        else:
            rows.append("." * 25)
    return text_map(*rows)


WAREHOUSE = warehouse()


def cells(*rcs):
    return [WAREHOUSE.cell(r, c) for r, c in rcs]


def test_warehouse_map_is_what_it_says() -> None:
    g = WAREHOUSE
    assert (g.height, g.width) == (15, 25)
    aisle = g.cell(6, 5)
    assert set(g.neighbors(aisle)) == {aisle - 1, aisle + 1}  # 1-wide
    assert not g.is_free(g.cell(5, 5)) and g.is_free(g.cell(5, 12))


# the same livelock inside the warehouse: goals in one aisle, each robot
# coming from the other's end
W_STARTS = cells((4, 0), (4, 12))
W_GOALS = cells((4, 10), (4, 2))


def test_plain_pibt_shuttles_in_a_warehouse_aisle() -> None:
    configs = plain_pibt_run(WAREHOUSE, W_STARTS, W_GOALS, 200)
    assert all(q != W_GOALS for q in configs)


@pytest.mark.parametrize("zones", [(1, 1), (2, 2), (3, 3)], ids=["1x1", "2x2", "3x3"])
def test_default_resolver_solves_the_warehouse_aisle_livelock(zones) -> None:
    res = solved_cleanly(WAREHOUSE, W_STARTS, W_GOALS, zones=zones)
    assert res.solved and res.steps <= 40


# 20 robots from the cross-aisles and the perimeter: one goal in each of the 12
# aisle segments, 8 on cross-aisle cells (drawn once with a seeded generator,
# written out so the instance never changes)
FLEET_STARTS = cells(
    (2, 12), (14, 11), (0, 13), (6, 0), (0, 3), (0, 2), (14, 19), (14, 5), (0, 1), (8, 24),
    (14, 23), (1, 24), (10, 24), (14, 3), (2, 0), (11, 12), (13, 24), (14, 6), (7, 12), (14, 22),
)  # fmt: skip
FLEET_GOALS = cells(
    (2, 15), (2, 10), (4, 14), (4, 5), (6, 14), (6, 8), (8, 20), (8, 8), (10, 23), (10, 7),
    (12, 16), (12, 2), (13, 12), (0, 3), (9, 0), (11, 0), (14, 13), (0, 0), (11, 24), (4, 0),
)  # fmt: skip


@pytest.mark.parametrize("zones", [(1, 1), (2, 2)], ids=["1x1", "2x2"])
def test_twenty_robots_in_the_warehouse_are_solved(zones) -> None:
    res = solved_cleanly(WAREHOUSE, FLEET_STARTS, FLEET_GOALS, zones=zones, max_steps=400)
    assert res.solved, f"{res.at_goal}/20 at goal after {res.steps} steps"
    assert res.steps <= 250


@pytest.mark.parametrize("zones", [(1, 1), (2, 2)], ids=["1x1", "2x2"])
def test_twenty_robots_in_the_warehouse_defeat_the_force_model(zones) -> None:
    """The paper model's limit, shown: robots meeting in 1-wide aisles have
    no safe side step, and force ramping has nothing to push them into."""
    res = solved_cleanly(
        WAREHOUSE, FLEET_STARTS, FLEET_GOALS, zones=zones, max_steps=400, resolver="force"
    )
    assert not res.solved and res.at_goal < 20


# another draw of the same kind: 1x1 solves it in under 60 steps, 2x2 never
FLEET3_STARTS = cells(
    (0, 19), (2, 12), (14, 17), (14, 2), (9, 0), (0, 1), (14, 21), (0, 8), (0, 20), (14, 11),
    (0, 5), (5, 12), (0, 3), (4, 0), (12, 24), (14, 12), (10, 24), (9, 12), (14, 9), (11, 12),
)  # fmt: skip
FLEET3_GOALS = cells(
    (2, 16), (2, 10), (4, 21), (4, 3), (6, 18), (6, 10), (8, 20), (8, 11), (10, 22), (10, 2),
    (12, 22), (12, 1), (12, 24), (3, 24), (14, 6), (2, 12), (0, 24), (14, 5), (9, 12), (14, 17),
)  # fmt: skip


def test_another_twenty_robots_with_one_zone() -> None:
    res = solved_cleanly(WAREHOUSE, FLEET3_STARTS, FLEET3_GOALS, max_steps=400)
    assert res.solved and res.steps <= 60


@pytest.mark.xfail(
    strict=True,
    reason=(
        "BUG (liveness at zone borders): with 2x2 zones robots 14 and 17 shuttle for ever "
        "in the bottom row (a 1-wide aisle under the shelves): 14 is ahead of 17 at "
        "(14,9)/(14,10) but their goals are (14,6)/(14,5), so they must back out east past "
        "column 12 (zone 3's core) to reorder; zone 2 cannot plan that and neither swaps, "
        "evictions nor knot windows (own zone only) do it. 1x1 solves it in < 60 steps"
    ),
)
def test_another_twenty_robots_with_four_zones() -> None:
    res = solved_cleanly(WAREHOUSE, FLEET3_STARTS, FLEET3_GOALS, zones=(2, 2), max_steps=400)
    assert res.solved


def test_lone_robot_descends_its_field_through_the_aisles() -> None:
    """Sanity for the scenarios' bounds: a lone robot takes its shortest path
    without guidance, and with it descends the guided field (with the flow
    of the one-way aisles, so possibly a longer way)."""
    start, goal = WAREHOUSE.cell(0, 0), WAREHOUSE.cell(6, 20)
    d = Distances(WAREHOUSE).field(goal)[start]
    plain = solved_cleanly(WAREHOUSE, [start], [goal], config=PlannerConfig(one_way=0, goal_penalty=0))
    assert plain.solved and plain.steps == d
    guided = solved_cleanly(WAREHOUSE, [start], [goal])
    field = Guidance(WAREHOUSE, one_way=2.0, goal_cells=[goal], goal_penalty=1.0).field(goal)
    assert guided.solved
    potentials = [field[q[0]] for q in guided.configs]
    assert all(a > b for a, b in zip(potentials, potentials[1:]))
