"""One tick for every zone (dirac.planning.decision): zone_grants, choose_move,
merge_evictions, FleetStep, PlannerConfig and make_resolver.

The heart of it is DESIGN §3 "Borders": every zone grants only moves into
the cells it owns, a robot takes its home zone's grant first, then the
lowest other zone's, else it waits -- and the combination is safe. The last
test checks that as a property over random fleets and zone layouts, with
the independent validator as the judge.
"""

from __future__ import annotations

import dataclasses
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dirac.mapf import solve
from dirac.planning.decision import (
    RESOLVERS,
    FleetStep,
    PlannerConfig,
    ZoneGrants,
    choose_move,
    make_resolver,
    merge_evictions,
    zone_grants,
)
from dirac.planning.force import ForceResolver
from dirac.planning.guidance import Guidance
from dirac.planning.pibt import PibtResolver
from dirac.planning.state import Eviction, RobotState, ZonePlan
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


def grants(moves=None, evictions=None, routes=None) -> ZoneGrants:
    return ZoneGrants(moves or {}, evictions or {}, routes or {})


# -- choose_move -----------------------------------------------------------------


def test_home_grant_wins_over_every_other() -> None:
    s = RobotState(7, 12)
    g = {0: grants({7: 11}), 1: grants({7: 13}), 3: grants({7: 17})}
    assert choose_move(s, (0, 1, 3), 3, g) == 17
    assert choose_move(s, (0, 1, 3), 1, g) == 13


def test_without_a_home_grant_the_lowest_other_zone_wins() -> None:
    s = RobotState(7, 12)
    g = {0: grants({7: 11}), 1: grants({7: 13}), 3: grants({})}
    assert choose_move(s, (0, 1, 3), 3, g) == 11
    g = {1: grants({7: 13}), 3: grants({7: 17})}  # zone 0 did not decide at all
    assert choose_move(s, (0, 1, 3), 0, g) == 13


def test_lowest_other_zone_with_real_memberships() -> None:
    layout = ZoneLayout(6, 6, 2, 2)  # cores: 0 rows 0-2 cols 0-2, 1 cols 3-5, 2/3 below
    cell = 3 * 6 + 3  # (3,3): home 3, in the bands of 0, 1, 2 and 3
    assert layout.memberships(cell) == (0, 1, 2, 3) and layout.owner(cell) == 3
    s = RobotState(1, cell)
    g = {1: grants({1: cell - 6}), 2: grants({1: cell - 1})}
    assert choose_move(s, layout.memberships(cell), layout.owner(cell), g) == cell - 6


def test_without_any_grant_the_robot_waits() -> None:
    s = RobotState(7, 12)
    assert choose_move(s, (0, 1), 0, {}) == 12
    assert choose_move(s, (0, 1), 0, {0: grants({8: 3}), 1: grants({9: 4})}) == 12


def test_grants_of_zones_the_robot_is_not_in_are_ignored() -> None:
    s = RobotState(7, 12)
    assert choose_move(s, (0, 1), 0, {2: grants({7: 13})}) == 12


def test_committed_route_takes_only_the_home_grant() -> None:
    s = RobotState(7, 12, route=(11, 10))
    g = {0: grants({7: 11}), 1: grants({7: 13})}
    assert choose_move(s, (0, 1), 1, g) == 13  # home grant: taken
    g = {0: grants({7: 11}), 1: grants({})}
    assert choose_move(s, (0, 1), 1, g) == 12  # a non-home grant: ignored
    assert choose_move(s._replace(route=()), (0, 1), 1, g) == 11  # without the route: taken


# -- zone_grants and merge_evictions ---------------------------------------------


class Scripted:
    """A resolver that proposes whatever it is told (to show the grant rule filters it)."""

    name = "scripted"

    def __init__(self, moves, order=None, evictions=None, routes=None):
        self.plan = ZonePlan(list(moves), evictions or {}, routes or {}, order)

    def decide(self, zone, members, tick):
        return self.plan


def test_zone_grants_filter_a_bad_resolver() -> None:
    g = open_grid(1, 6)
    layout = ZoneLayout(1, 6, 1, 2)
    members = [RobotState(0, 0), RobotState(1, 1), RobotState(2, 2), RobotState(3, 4)]
    # 0<->1 swap, robot 2 into zone 1's cell 3, robot 3 jumps two cells
    bad = Scripted([1, 0, 3, 2])
    out = zone_grants(bad, 0, members, 0, layout.owner_table, g.neighbor_table)
    assert out.moves == {}
    ok = Scripted([0, 2, 3, 4])  # robot 1 follows robot 2, which leaves zone 0: no
    assert zone_grants(ok, 0, members, 0, layout.owner_table, g.neighbor_table).moves == {}
    assert zone_grants(ok, 1, members, 0, layout.owner_table, g.neighbor_table).moves == {2: 3}


def test_zone_grants_use_the_plans_order_or_else_priority() -> None:
    g = open_grid(1, 3)
    layout = ZoneLayout(1, 3, 1, 1)
    members = [RobotState(0, 0), RobotState(1, 2, job_priority=1)]
    both_want_1 = [1, 1]
    default = zone_grants(Scripted(both_want_1), 0, members, 0, layout.owner_table, g.neighbor_table)
    assert default.moves == {1: 1}  # by_priority: robot 1's job priority
    ranked = zone_grants(
        Scripted(both_want_1, order=[0, 1]), 0, members, 0, layout.owner_table, g.neighbor_table
    )
    assert ranked.moves == {0: 1}


def test_zone_grants_respect_blocked_cells() -> None:
    g = open_grid(1, 3)
    layout = ZoneLayout(1, 3, 1, 1)
    out = zone_grants(
        Scripted([1]), 0, [RobotState(0, 0)], 0, layout.owner_table, g.neighbor_table, frozenset({1})
    )
    assert out.moves == {}


def test_zone_grants_pass_evictions_and_routes_through() -> None:
    g = open_grid(1, 3)
    layout = ZoneLayout(1, 3, 1, 1)
    ev = {0: Eviction(1, (0, 0, 0, 0, 0, 0))}
    out = zone_grants(
        Scripted([0], evictions=ev, routes={0: (1, 2)}),
        0,
        [RobotState(0, 0)],
        0,
        layout.owner_table,
        g.neighbor_table,
    )
    assert out.evictions == ev and out.routes == {0: (1, 2)}


def test_merge_evictions_keeps_the_strongest_request() -> None:
    weak, strong = Eviction(5, (0, 1, 0, 0, 0, -3)), Eviction(9, (2, 0, 0, 0, 0, -3))
    other = Eviction(4, (0, 0, 0, 0, 0, -8))
    merged = merge_evictions([grants(evictions={3: weak}), grants(evictions={3: strong, 8: other})])
    assert merged == {3: strong, 8: other}
    assert merge_evictions([grants(evictions={3: strong}), grants(evictions={3: weak})]) == {3: strong}
    assert merge_evictions([]) == {}


# -- FleetStep -------------------------------------------------------------------


def test_fleet_step_moves_a_robot_across_a_zone_border() -> None:
    g = open_grid(1, 6)
    layout = ZoneLayout(1, 6, 1, 2)
    step = FleetStep(g, layout, PibtResolver(g, layout, Distances(g)))
    out = step([RobotState(0, 2, goal=5), RobotState(1, 3, goal=0)], 0)
    # robot 0 wants 3 (zone 1's) while robot 1 wants 2 (zone 0's): a swap, denied;
    # exactly one of them may back off, neither crosses into the other
    assert out.moves[0] != 3 or out.moves[1] != 2
    out = step([RobotState(0, 2, goal=5)], 0)
    assert out.moves == [3]  # granted by zone 1, the owner of cell 3
    out = step([RobotState(0, 3, goal=0)], 0)
    assert out.moves == [2]


def test_fleet_step_train_across_a_border_waits_for_the_leader() -> None:
    """Robots on 1 and 2 head east into zone 1: zone 0 cannot let the
    follower into cell 2 because the leader's move out is zone 1's grant."""
    g = open_grid(1, 6)
    layout = ZoneLayout(1, 6, 1, 2)
    step = FleetStep(g, layout, PibtResolver(g, layout, Distances(g)))
    states = [RobotState(0, 1, goal=4), RobotState(1, 2, goal=5)]
    out = step(states, 0)
    assert out.moves == [1, 3]


def fleet_of(g: Grid, rng: random.Random, n: int) -> list[RobotState]:
    free = g.free_cells().tolist()
    cells, goals = rng.sample(free, n), rng.sample(free, n)
    return [RobotState(i, c, t) for i, (c, t) in enumerate(zip(cells, goals))]


FLEET_MAPS = [
    open_grid(6, 6),
    text_map("......", ".@@.@.", "......", ".@.@@.", "......"),
    text_map("@@@.@@@", ".......", "...@...", "......."),
]


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from(FLEET_MAPS),
    st.integers(1, 3),
    st.integers(1, 3),
    st.integers(1, 12),
    st.sampled_from(["pibt", "force"]),
    st.integers(0, 10_000),
)
def test_fleet_steps_are_always_safe(g, rows, cols, n, resolver, seed) -> None:
    """Random fleets, any zone layout, both resolvers, a few ticks each: the
    combined moves never collide, swap, rotate or leave the map."""
    rng = random.Random(seed)
    n = min(n, len(g.free_cells()))
    layout = ZoneLayout(g.height, g.width, rows, cols)
    planner, fields = make_resolver(PlannerConfig(resolver=resolver, seed=seed), g, layout, Distances(g))
    step = FleetStep(g, layout, planner)
    states = fleet_of(g, rng, n)
    configs = [[s.cell for s in states]]
    for tick in range(8):
        out = step(states, tick)
        states = [
            s._replace(cell=m, evict=out.evictions.get(s.robot) if m == s.cell else None)
            for s, m in zip(states, out.moves)
        ]
        configs.append(out.moves)
    report = validate(g.free, configs, forbid_rotations=True)
    assert report.ok, str(report)


# -- PlannerConfig and make_resolver --------------------------------------------


def test_unknown_resolver_is_rejected_with_the_choices() -> None:
    with pytest.raises(ValueError, match=r"unknown resolver 'astar'; choose from force, pibt"):
        PlannerConfig(resolver="astar")


def test_replacing_the_resolver_is_checked_too() -> None:
    with pytest.raises(ValueError, match="unknown resolver 'PIBT'"):
        dataclasses.replace(PlannerConfig(), resolver="PIBT")


def test_solve_rejects_an_unknown_resolver() -> None:
    g = open_grid(2, 2)
    with pytest.raises(ValueError, match="unknown resolver 'forces'"):
        solve(g, [0], [3], ZoneLayout(2, 2, 1, 1), resolver="forces")


def test_resolver_names_match_the_table() -> None:
    assert sorted(RESOLVERS) == ["force", "pibt"]
    assert all(cls.name == name for name, cls in RESOLVERS.items())


def test_make_resolver_builds_each_resolver_with_the_config() -> None:
    g = open_grid(3, 3)
    layout = ZoneLayout(3, 3, 1, 1)
    d = Distances(g)
    r, fields = make_resolver(PlannerConfig(), g, layout, d, goal_cells=[4])
    assert isinstance(r, PibtResolver) and r.name == "pibt"
    assert isinstance(fields, Guidance)
    r, fields = make_resolver(PlannerConfig(swap=False, knot_after=3, seed=9), g, layout, d)
    assert (r.swap, r.knot_after, r.seed) == (False, 3, 9)
    r, fields = make_resolver(PlannerConfig(resolver="force", seed=4), g, layout, d)
    assert isinstance(r, ForceResolver) and r.seed == 4


def test_make_resolver_uses_plain_distances_when_no_rule_applies() -> None:
    g = open_grid(3, 3)
    d = Distances(g)
    _, fields = make_resolver(
        PlannerConfig(one_way=0, goal_penalty=0), g, ZoneLayout(3, 3, 1, 1), d, goal_cells=[4]
    )
    assert fields is d


def test_make_resolver_rejects_negative_penalties() -> None:
    g = open_grid(3, 3)
    with pytest.raises(ValueError, match="penalties must be >= 0"):
        make_resolver(PlannerConfig(one_way=-1.0), g, ZoneLayout(3, 3, 1, 1), Distances(g))


def test_planner_config_is_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        PlannerConfig().resolver = "force"  # type: ignore[misc]


def test_lifelong_config_keeps_knots_swaps_and_goal_penalty_off() -> None:
    """The fleet runs lifelong(): one-shot tuning (knots, swaps, goal
    penalty) must not reach it."""
    c = PlannerConfig.lifelong()
    assert (c.swap, c.knot_after, c.goal_penalty, c.one_way) == (False, 0, 0.0, 5.0)


def test_one_shot_defaults_are_the_benchmarked_ones() -> None:
    c = PlannerConfig()
    assert (c.swap, c.knot_after, c.knot_grow, c.goal_penalty, c.one_way) == (True, 48, 1, 0.5, 2.0)
