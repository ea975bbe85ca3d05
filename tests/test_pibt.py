"""The default resolver: zone-restricted PIBT with corridor swaps, evictions
and committed routes (dirac.planning.pibt).

Exact behaviour on tiny maps (a lone robot, a head-on meeting at a side
pocket, a robot parked on its goal, a full 2x2 ring, a 1x2 zone layout on a
corridor for evictions), and properties over random snapshots: a zone only
proposes moves into cells it owns, never a swap or a ring, and its proposal
already passes the grant rule unchanged.
"""

from __future__ import annotations

import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dirac.mapf import Bookkeeping, solve
from dirac.planning.decision import FleetStep, PlannerConfig
from dirac.planning.grant import grant
from dirac.planning.pibt import PibtResolver
from dirac.planning.state import NO_GOAL, Eviction, RobotState, inherited, own_key, priority
from dirac.world.distance import Distances
from dirac.world.grid import Grid
from dirac.world.movingai import parse_map
from dirac.world.zones import ZoneLayout
from sim_backend.validator import validate

PLAIN = PlannerConfig(one_way=0, goal_penalty=0)  # plain BFS potentials


def text_map(*rows: str) -> Grid:
    body = "\n".join(rows)
    return parse_map(f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n{body}\n")


def open_grid(height: int, width: int) -> Grid:
    return Grid(np.ones((height, width), dtype=bool))


def pibt(g: Grid, layout: ZoneLayout | None = None, **kw) -> PibtResolver:
    layout = layout or ZoneLayout(g.height, g.width, 1, 1)
    return PibtResolver(g, layout, Distances(g), **kw)


def run(g, starts, goals, rows=1, cols=1, max_steps=200, config=PlannerConfig(), **kw):
    res = solve(
        g, starts, goals, ZoneLayout(g.height, g.width, rows, cols), config, max_steps=max_steps, **kw
    )
    report = validate(g.free, res.configs, forbid_rotations=True, goals=goals)
    assert report.ok, str(report)
    return res


# -- a lone robot --------------------------------------------------------------


def test_lone_robot_follows_a_shortest_path() -> None:
    g = text_map(".....", ".@@@.", ".@...", ".@.@.", "...@.")
    start, goal = g.cell(4, 0), g.cell(3, 2)
    d = Distances(g).field(goal)
    r = pibt(g)
    s = RobotState(0, start, goal)
    path = [start]
    for tick in range(d[start] + 3):
        plan = r.decide(0, [s], tick)
        assert plan.evictions == {} and plan.routes == {}
        s = s._replace(cell=plan.moves[0])
        path.append(s.cell)
    n = d[start]
    assert [d[c] for c in path[: n + 1]] == list(range(n, -1, -1))
    assert path[n:] == [goal] * (len(path) - n)  # then it stays


def test_lone_robot_solves_in_its_distance_under_every_config() -> None:
    g = text_map("......", ".@@@@.", "......")
    for config in (PlannerConfig(), PLAIN):
        res = run(g, [g.cell(0, 0)], [g.cell(2, 5)], config=config)
        assert res.solved and res.steps == 7


def test_robot_without_a_goal_holds_its_cell() -> None:
    g = open_grid(3, 3)
    plan = pibt(g).decide(0, [RobotState(0, 4)], 0)
    assert plan.moves == [4]


# -- head-on in a corridor with a side pocket ------------------------------------

POCKET = ("@@@.@@@", ".......")


@pytest.mark.parametrize("config", [PlannerConfig(), PLAIN], ids=["guided", "plain"])
def test_head_on_in_a_corridor_with_a_pocket_both_pass(config) -> None:
    g = text_map(*POCKET)
    a, b = g.cell(1, 0), g.cell(1, 6)
    res = run(g, [a, b], [b, a], config=config, max_steps=100)
    assert res.solved and res.steps <= 25
    # they really passed: robot 0 was west of robot 1 at the start, east at the end
    cols = [(q[0] % 7, q[1] % 7) for q in res.configs]
    assert cols[0] == (0, 6) and cols[-1] == (6, 0)
    assert any(q[0] == g.cell(0, 3) or q[1] == g.cell(0, 3) for q in res.configs)


def test_head_on_without_swaps_shuttles_for_ever() -> None:
    """Plain PIBT (no corridor swap, no knot resolver) never passes there."""
    g = text_map(*POCKET)
    a, b = g.cell(1, 0), g.cell(1, 6)
    layout = ZoneLayout(2, 7, 1, 1)
    plain = PibtResolver(g, layout, Distances(g), swap=False, knot_after=0)
    states = [RobotState(0, a, b), RobotState(1, b, a)]
    step, book = FleetStep(g, layout, plain), Bookkeeping(states, Distances(g))
    for tick in range(100):
        states = book.advance(states, step(states, tick))
        assert [s.cell for s in states] != [b, a]


@pytest.mark.xfail(
    strict=True,
    reason=(
        "BUG (liveness at zone borders): on the pocket corridor '@@@.@@@/.......' with 1x2 "
        "zones (zone 0 owns columns 0-2, zone 1 columns 3-6, so the pocket (0,3) is zone 1's), "
        "robots (1,0)->(1,6) and (1,6)->(1,0) never pass: solve() meets them at (1,2)/(1,3) "
        "at tick 3, then robot 0 backs west into the dead end with robot 1 following and they "
        "shuttle [(1,0),(1,1)] <-> [(1,1),(1,2)] for ever; nobody uses the pocket across the "
        "border. 1x1 solves it in 9 steps"
    ),
)
def test_head_on_at_a_pocket_across_a_zone_border_both_pass() -> None:
    g = text_map(*POCKET)
    a, b = g.cell(1, 0), g.cell(1, 6)
    res = run(g, [a, b], [b, a], rows=1, cols=2, max_steps=200)
    assert res.solved


def test_head_on_in_a_pocketless_corridor_is_not_solved_but_safe() -> None:
    g = open_grid(1, 7)
    res = run(g, [0, 6], [6, 0], max_steps=60)
    assert not res.solved


# -- a robot parked on its goal ------------------------------------------------


@pytest.mark.parametrize("config", [PlannerConfig(), PLAIN], ids=["guided", "plain"])
def test_parked_robot_is_pushed_aside_and_returns(config) -> None:
    g = text_map(*POCKET)
    parked = g.cell(1, 3)  # right under the pocket
    res = run(g, [g.cell(1, 0), parked], [g.cell(1, 6), parked], config=config, max_steps=60)
    assert res.solved and res.steps <= 12
    trail = [q[1] for q in res.configs]
    assert any(c != parked for c in trail)  # it made way
    assert trail[-1] == parked  # and came back


# -- no rotation rings ---------------------------------------------------------


def test_full_2x2_ring_waits_entirely() -> None:
    """Every cell is held and every robot wants the next one clockwise: the
    only moves would close a ring, so no robot moves."""
    g = open_grid(2, 2)
    cells, goals = [0, 1, 3, 2], [1, 3, 2, 0]
    members = [RobotState(i, c, t) for i, (c, t) in enumerate(zip(cells, goals))]
    for seed in range(4):
        r = pibt(g, seed=seed)
        for tick in range(6):
            assert r.decide(0, members, tick).moves == cells


def test_2x2_ring_in_the_open_never_rotates_and_solves() -> None:
    g = open_grid(3, 3)
    starts, goals = [0, 1, 4, 3], [1, 4, 3, 0]
    layout = ZoneLayout(3, 3, 1, 1)
    r = pibt(g, layout)
    members = [RobotState(i, c, t) for i, (c, t) in enumerate(zip(starts, goals))]
    for tick in range(8):
        plan = r.decide(0, members, tick)
        assert validate(g.free, [starts, plan.moves], forbid_rotations=True).ok
    res = run(g, starts, goals, max_steps=100)  # validator checks rotations too
    assert res.solved


# -- ownership -------------------------------------------------------------------


def test_zone_proposes_no_move_into_a_cell_it_does_not_own() -> None:
    g = open_grid(1, 6)
    layout = ZoneLayout(1, 6, 1, 2)  # zone 0: 0..2, zone 1: 3..5
    r = pibt(g, layout)
    s = RobotState(0, 2, goal=5)  # at the border, heading into zone 1
    assert r.decide(0, [s], 0).moves == [2]
    assert r.decide(1, [s], 0).moves == [3]
    back = RobotState(1, 3, goal=0)
    assert r.decide(1, [back], 0).moves == [3]
    assert r.decide(0, [back], 0).moves == [2]


MAPS = [
    open_grid(3, 4),
    text_map("....", ".@@.", "...."),
    text_map("@.@..", ".....", "..@.@", "....."),
    text_map(*POCKET),
]


@st.composite
def snapshots(draw: st.DrawFn):
    g = draw(st.sampled_from(MAPS))
    layout = ZoneLayout(g.height, g.width, draw(st.integers(1, g.height)), draw(st.integers(1, g.width)))
    free = g.free_cells().tolist()
    n = draw(st.integers(1, len(free)))
    cells = draw(st.permutations(free))[:n]
    goals = draw(st.permutations(free))[:n]
    members = []
    for i, (c, t) in enumerate(zip(cells, goals)):
        route = ()
        if draw(st.integers(0, 4)) == 0:  # a committed route: any walk of 1-2 cells
            walk, at = [], c
            for _ in range(draw(st.integers(1, 2))):
                at = draw(st.sampled_from((at, *g.neighbors(at))))
                walk.append(at)
            route = tuple(walk)
        members.append(
            RobotState(
                i,
                c,
                t if draw(st.integers(0, 9)) else NO_GOAL,
                job_priority=draw(st.integers(0, 1)),
                waiting=draw(st.integers(0, 5)),
                stuck=draw(st.sampled_from([0, 0, 1, 8, 16])),
                route=route,
            )
        )
    zone = draw(st.integers(0, len(layout) - 1))
    members = [m for m in members if zone in layout.memberships(m.cell)]
    swap = draw(st.booleans())
    knot_after = draw(st.sampled_from([0, 1, 8]))
    return g, layout, zone, members, swap, knot_after, draw(st.integers(0, 50))


@settings(max_examples=300, deadline=None)
@given(snapshots())
def test_proposals_are_owned_safe_and_pass_the_grant_rule_unchanged(case) -> None:
    g, layout, zone, members, swap, knot_after, tick = case
    r = PibtResolver(g, layout, Distances(g), seed=tick, swap=swap, knot_after=knot_after)
    plan = r.decide(zone, members, tick)
    cells = [m.cell for m in members]
    assert len(plan.moves) == len(members)
    for m, u in zip(members, plan.moves):
        assert u == m.cell or (u in g.neighbors(m.cell) and layout.owner(u) == zone), (m, u)
    if members:
        report = validate(g.free, [cells, plan.moves], forbid_rotations=True)
        assert report.ok, str(report)
    granted = grant(zone, members, plan.moves, plan.order, layout.owner_table, g.neighbor_table)
    assert granted == {m.robot: u for m, u in zip(members, plan.moves) if u != m.cell}
    for robot, ev in plan.evictions.items():
        (m,) = [m for m in members if m.robot == robot]
        assert ev.cell in g.neighbors(m.cell) and layout.owner(ev.cell) != zone


def test_decide_is_deterministic_and_leaves_no_scratch_behind() -> None:
    g = text_map("@.@..", ".....", "..@.@", ".....")
    layout = ZoneLayout(4, 5, 2, 2)
    r = pibt(g, layout, seed=5)
    rng = random.Random(1)
    free = g.free_cells().tolist()
    for tick in range(20):
        cells, goals = rng.sample(free, 6), rng.sample(free, 6)
        members = [RobotState(i, c, t) for i, (c, t) in enumerate(zip(cells, goals))]
        for zone in range(4):
            ms = [m for m in members if zone in layout.memberships(m.cell)]
            assert r.decide(zone, ms, tick) == r.decide(zone, ms, tick)
            assert pibt(g, layout, seed=5).decide(zone, ms, tick) == r.decide(zone, ms, tick)
    assert set(r._now) == {-1} and set(r._next) == {-1}


# -- evictions across a zone border ----------------------------------------------


def test_eviction_is_asked_when_the_only_escape_is_another_zones_cell() -> None:
    g = open_grid(1, 6)
    layout = ZoneLayout(1, 6, 1, 2)  # zone 0: 0..2, zone 1: 3..5
    r = pibt(g, layout)
    pusher = RobotState(0, 1, goal=2, job_priority=1)
    blocker = RobotState(1, 2)  # no goal: it holds cell 2, on zone 0's border
    plan = r.decide(0, [pusher, blocker], 0)
    assert plan.moves == [1, 2]  # zone 0 cannot make room itself
    assert plan.evictions == {1: Eviction(3, inherited(own_key(pusher), 1))}
    # without the request, zone 1 lets the blocker stay where it is
    assert r.decide(1, [blocker], 0).moves == [2]


def test_eviction_is_honoured_by_the_other_zone_the_next_tick() -> None:
    g = open_grid(1, 6)
    layout = ZoneLayout(1, 6, 1, 2)
    step = FleetStep(g, layout, pibt(g, layout))
    states = [RobotState(0, 1, goal=2, job_priority=1), RobotState(1, 2)]
    history = []
    for tick in range(4):
        out = step(states, tick)
        history.append(out.moves)
        if tick == 0:
            assert set(out.evictions) == {1} and out.evictions[1].cell == 3
        states = [
            s._replace(cell=m, evict=out.evictions.get(s.robot) if m == s.cell else None)
            for s, m in zip(states, out.moves)
        ]
    # tick 0: request; tick 1: zone 1 pushes the blocker out; tick 2: the pusher enters
    assert history == [[1, 2], [1, 3], [2, 3], [2, 3]]


def test_evicted_robot_ranks_just_below_its_pusher() -> None:
    pusher = RobotState(0, 1, goal=2, job_priority=1, waiting=3)
    ev = Eviction(3, inherited(own_key(pusher), 7))
    blocker = RobotState(7, 2, evict=ev)
    bystander = RobotState(2, 5, goal=0, job_priority=1, waiting=3)  # pusher's equal, higher id
    next_pusher = pusher._replace(waiting=4)  # a tick later
    assert priority(blocker) == ev.key
    assert priority(next_pusher) > priority(blocker) > priority(bystander._replace(waiting=3))
    assert priority(blocker) > priority(RobotState(7, 2))
    # a weaker request than the robot's own rank is ignored
    strong = RobotState(7, 2, job_priority=9, evict=ev)
    assert priority(strong) == own_key(strong)


def test_no_eviction_when_the_zone_has_its_own_escape() -> None:
    g = text_map("......", "......")
    layout = ZoneLayout(2, 6, 1, 2)  # zone 0 owns columns 0..2
    r = pibt(g, layout)
    pusher = RobotState(0, g.cell(1, 1), goal=g.cell(1, 2), job_priority=1)
    blocker = RobotState(1, g.cell(1, 2))
    plan = r.decide(0, [pusher, blocker], 0)
    assert plan.evictions == {}
    assert plan.moves == [g.cell(1, 2), g.cell(0, 2)]  # pushed into its own zone's cell


# -- knots and committed routes --------------------------------------------------


KNOTS = [
    # a robot in the pocket (1,2) under a robot parked on its goal at the junction (0,2)
    ((".....", ".@.@."), [(1, 2), (0, 2), (0, 0)], [(1, 0), (0, 2), (0, 1)]),
    # found by a random search: shuttles for ever with swap=True, knot_after=0
    (("...@.", "@....", "@@@@@"), [(1, 1), (0, 2), (0, 0), (1, 3)], [(1, 4), (0, 4), (1, 3), (1, 2)]),
]


def _drive(g, starts, goals, resolver, layout, steps):
    step = FleetStep(g, layout, resolver)
    states = [RobotState(i, s, t) for i, (s, t) in enumerate(zip(starts, goals))]
    book = Bookkeeping(states, Distances(g))
    configs, committed = [list(starts)], {}
    for tick in range(steps):
        if configs[-1] == goals:
            break
        out = step(states, tick)
        committed.update(out.routes)
        states = book.advance(states, out)
        configs.append(out.moves)
    assert validate(g.free, configs, forbid_rotations=True).ok
    return configs, committed


@pytest.mark.parametrize("rows, starts, goals", KNOTS)
def test_knots_are_untied_by_the_default_resolver(rows, starts, goals) -> None:
    g = text_map(*rows)
    starts = [g.cell(*rc) for rc in starts]
    goals = [g.cell(*rc) for rc in goals]
    layout = ZoneLayout(g.height, g.width, 1, 1)
    configs, _ = _drive(g, starts, goals, PibtResolver(g, layout, Distances(g)), layout, 100)
    assert configs[-1] == goals and len(configs) - 1 <= 60


def test_committed_route_is_followed_and_outranks_job_priority() -> None:
    g = open_grid(1, 5)
    layout = ZoneLayout(1, 5, 1, 1)
    r = pibt(g, layout)
    # robot 0 is committed to stepping 2 -> 1 -> 0, against its own goal at 4;
    # robot 1 (job priority 5) wants cell 1 for itself
    committed = RobotState(0, 2, goal=4, route=(1, 0))
    rival = RobotState(1, 0, goal=1, job_priority=5)
    plan = r.decide(0, [committed, rival], 0)
    assert plan.moves[0] == 1
    assert plan.moves[1] == 0  # the rival waits
    assert plan.order[0] == 0


def test_committed_route_waits_when_its_step_is_another_zones() -> None:
    g = open_grid(1, 6)
    layout = ZoneLayout(1, 6, 1, 2)
    r = pibt(g, layout)
    s = RobotState(0, 2, goal=0, route=(3, 4))  # home zone 0, next step in zone 1
    assert r.decide(0, [s], 0).moves == [2]
    assert r.decide(1, [s], 0).moves == [2]  # zone 1 is not its home: no route moves there
    stay = RobotState(0, 2, goal=5, route=(2, 1))  # a committed wait, then a step
    assert r.decide(0, [stay], 0).moves == [2]
