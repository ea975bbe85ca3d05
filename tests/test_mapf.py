"""One-shot MAPF runs (dirac.mapf): solve, Bookkeeping, trajectory_digest.

Every solution is judged by the independent validator (rotations forbidden,
since DiRAC's robots enter a cell only after its occupant has left it); runs
are deterministic for a seed; bad instances fail with a clear message.
"""

from __future__ import annotations

import hashlib
import random
from pathlib import Path

import numpy as np
import pytest

from dirac.mapf import Bookkeeping, MapfResult, solve, trajectory_digest
from dirac.planning.decision import PlannerConfig, Tick
from dirac.planning.state import Eviction, RobotState
from dirac.world.distance import Distances
from dirac.world.grid import CellError, Grid
from dirac.world.movingai import parse_map, read_map, read_scen
from dirac.world.zones import ZoneLayout
from sim_backend.validator import validate

DATA = Path(__file__).parent / "data" / "mapf"


def text_map(*rows: str) -> Grid:
    body = "\n".join(rows)
    return parse_map(f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n{body}\n")


def open_grid(height: int, width: int) -> Grid:
    return Grid(np.ones((height, width), dtype=bool))


def layout(g: Grid, rows: int = 1, cols: int = 1) -> ZoneLayout:
    return ZoneLayout(g.height, g.width, rows, cols)


def instance(g: Grid, n: int, seed: int):
    rng = random.Random(seed)
    free = g.free_cells().tolist()
    return rng.sample(free, n), rng.sample(free, n)


def assert_valid(g: Grid, res: MapfResult) -> None:
    report = validate(g.free, res.configs, forbid_rotations=True, goals=res.goals)
    assert report.ok, str(report)


SMALL = text_map("........", ".@@..@@.", "........", "..@..@..", "........", ".@@..@@.", "........")


# -- solving ---------------------------------------------------------------------


def test_small_instance_is_solved_and_validator_clean() -> None:
    starts, goals = instance(SMALL, 8, seed=1)
    res = solve(SMALL, starts, goals, layout(SMALL), max_steps=300)
    assert res.solved and res.at_goal == 8
    assert res.configs[0] == starts and res.configs[-1] == goals
    assert res.steps == len(res.configs) - 1
    assert res.steps >= res.lb_makespan
    assert_valid(SMALL, res)
    report = validate(SMALL.free, res.configs, goals=goals)
    assert report.cost.soc >= res.lb_soc and report.cost.makespan == res.steps


@pytest.mark.parametrize("zones", [(1, 1), (2, 2)], ids=["1x1", "2x2"])
@pytest.mark.parametrize("resolver", ["pibt", "force"])
def test_open_map_instance_is_solved_with_one_or_four_zones(zones, resolver) -> None:
    g = open_grid(8, 8)
    starts, goals = instance(g, 10, seed=3)
    res = solve(g, starts, goals, layout(g, *zones), resolver=resolver, max_steps=200)
    assert res.solved, f"{res.at_goal}/10 at goal after {res.steps} steps"
    assert_valid(g, res)


@pytest.mark.parametrize("zones", [(1, 1), (2, 2), (3, 3)])
def test_movingai_random_map_with_twenty_agents(zones) -> None:
    g = read_map(DATA / "random-32-32-10.map")
    scen = read_scen(DATA / "random-32-32-10-random-1-head20.scen", grid=g)
    starts, goals = [e.start for e in scen], [e.goal for e in scen]
    res = solve(g, starts, goals, layout(g, *zones), max_steps=300)
    assert res.solved and res.steps <= res.lb_makespan + 10
    assert_valid(g, res)


def test_same_seed_gives_the_same_trajectories() -> None:
    starts, goals = instance(SMALL, 10, seed=5)
    for resolver in ("pibt", "force"):
        a = solve(SMALL, starts, goals, layout(SMALL, 2, 2), resolver=resolver, seed=11, max_steps=150)
        b = solve(SMALL, starts, goals, layout(SMALL, 2, 2), resolver=resolver, seed=11, max_steps=150)
        assert a.configs == b.configs
        assert trajectory_digest(a.configs) == trajectory_digest(b.configs)


def test_overrides_replace_the_config() -> None:
    starts, goals = instance(SMALL, 6, seed=2)
    config = PlannerConfig(resolver="force", seed=3)
    a = solve(SMALL, starts, goals, layout(SMALL), config, max_steps=100)
    b = solve(SMALL, starts, goals, layout(SMALL), PlannerConfig(), resolver="force", seed=3, max_steps=100)
    assert a.configs == b.configs


def test_already_at_goal_takes_no_step() -> None:
    g = open_grid(3, 3)
    res = solve(g, [0, 4], [0, 4], layout(g))
    assert res.solved and res.steps == 0 and res.configs == [[0, 4]]


def test_no_robots_is_trivially_solved() -> None:
    g = open_grid(2, 2)
    res = solve(g, [], [], layout(g))
    assert res.solved and res.steps == 0


def test_max_steps_bounds_the_run() -> None:
    g = open_grid(1, 7)
    res = solve(g, [0, 6], [6, 0], layout(g), max_steps=17)  # cannot pass in a corridor
    assert not res.solved and res.steps == 17 and len(res.configs) == 18
    assert res.at_goal == 0
    zero = solve(g, [0], [6], layout(g), max_steps=0)
    assert not zero.solved and zero.configs == [[0]]


def test_progress_reports_every_step() -> None:
    g = open_grid(1, 5)
    seen = []
    res = solve(g, [0], [4], layout(g), progress=lambda step, done: seen.append((step, done)))
    assert res.steps == 4
    assert seen == [(1, 0), (2, 0), (3, 0), (4, 1)]


def test_lower_bounds_are_the_solo_distances() -> None:
    g = text_map("...", ".@.", "...")
    res = solve(g, [0, 8], [8, 2], layout(g))
    assert (res.lb_soc, res.lb_makespan) == (4 + 2, 4)


# -- bad input ---------------------------------------------------------------------

BAD = text_map("..@", "...", "@..")


def test_start_on_an_obstacle_is_a_cell_error() -> None:
    with pytest.raises(CellError, match=r"robot 1's start 2 \(row 0, col 2\) is on an obstacle"):
        solve(BAD, [0, 2], [4, 5], layout(BAD))


def test_goal_on_an_obstacle_is_a_cell_error() -> None:
    with pytest.raises(CellError, match=r"robot 0's goal 6 \(row 2, col 0\) is on an obstacle"):
        solve(BAD, [0], [6], layout(BAD))


def test_cell_off_the_map_is_a_cell_error() -> None:
    with pytest.raises(CellError, match="cell 9 is off the 3x3 map"):
        solve(BAD, [9], [0], layout(BAD))
    with pytest.raises(CellError, match="off the 3x3 map"):
        solve(BAD, [0], [-1], layout(BAD))


def test_two_robots_on_one_start_are_rejected() -> None:
    with pytest.raises(ValueError, match="two robots share start cell 4"):
        solve(BAD, [4, 0, 4], [1, 3, 5], layout(BAD))


def test_two_robots_on_one_goal_are_rejected() -> None:
    with pytest.raises(ValueError, match="two robots share goal cell 5"):
        solve(BAD, [0, 1], [5, 5], layout(BAD))


def test_unreachable_goal_is_rejected() -> None:
    g = text_map("..@..", "..@..")
    with pytest.raises(ValueError, match=r"robot 1: goal 4 is unreachable from 5"):
        solve(g, [0, 5], [1, 4], layout(g))
    with pytest.raises(ValueError, match="unreachable"):
        solve(g, [0], [4], layout(g), resolver="force")
    with pytest.raises(ValueError, match="unreachable"):
        solve(g, [0], [4], layout(g), PlannerConfig(one_way=0, goal_penalty=0))


def test_mismatched_lengths_are_rejected() -> None:
    with pytest.raises(ValueError, match="2 starts but 1 goals"):
        solve(BAD, [0, 1], [4], layout(BAD))
    with pytest.raises(ValueError, match="1 starts but 3 goals"):
        solve(BAD, [0], [4, 5, 7], layout(BAD))


# -- trajectory_digest -------------------------------------------------------------


def test_digest_is_sha256_of_comma_lines() -> None:
    want = hashlib.sha256(b"1,2\n3,4\n").hexdigest()
    assert trajectory_digest([[1, 2], [3, 4]]) == want
    assert trajectory_digest(((1, 2), (3, 4))) == want


def test_digest_tells_trajectories_apart() -> None:
    base = trajectory_digest([[1, 2], [3, 4]])
    assert trajectory_digest([[1, 2], [4, 3]]) != base
    assert trajectory_digest([[12], [34]]) != trajectory_digest([[1, 2], [3, 4]])
    assert trajectory_digest([[1, 2]]) != base
    assert trajectory_digest([]) == hashlib.sha256(b"").hexdigest()


# -- Bookkeeping -------------------------------------------------------------------


def book_for(g: Grid, states):
    return Bookkeeping(states, Distances(g))


def test_waiting_grows_off_goal_and_resets_on_it() -> None:
    g = open_grid(1, 4)
    s = [RobotState(0, 0, goal=2)]
    book = book_for(g, s)
    s = book.advance(s, Tick([1], {}, {}))
    assert (s[0].cell, s[0].waiting) == (1, 1)
    s = book.advance(s, Tick([2], {}, {}))
    assert (s[0].cell, s[0].waiting) == (2, 0)
    s = book.advance(s, Tick([3], {}, {}))
    assert s[0].waiting == 1


def test_stuck_counts_ticks_since_the_best_distance() -> None:
    g = open_grid(1, 6)
    s = [RobotState(0, 0, goal=5)]
    book = book_for(g, s)
    trail = [1, 1, 0, 1, 2, 2, 3]  # waits, backs off, returns, then improves
    stuck = []
    for m in trail:
        s = book.advance(s, Tick([m], {}, {}))
        stuck.append(s[0].stuck)
    assert stuck == [0, 1, 2, 3, 0, 1, 0]


def test_evictions_are_carried_only_while_the_robot_stays() -> None:
    g = open_grid(1, 4)
    ev = Eviction(2, (1, 1, 0, 0, 0, -1))
    s = [RobotState(0, 1, goal=1), RobotState(1, 3, goal=3)]
    book = book_for(g, s)
    out = book.advance(s, Tick([1, 2], {0: ev, 1: ev}, {}))
    assert out[0].evict == ev  # stayed: carries the request into the next round
    assert out[1].evict is None  # moved: dropped
    out = book.advance(out, Tick([1, 2], {}, {}))
    assert out[0].evict is None  # a request lasts one round


def test_routes_are_consumed_and_dropped_when_left() -> None:
    g = open_grid(1, 5)
    s = [RobotState(0, 0, goal=4)]
    book = book_for(g, s)
    s = book.advance(s, Tick([1], {}, {0: (1, 2, 3)}))  # committed this tick, first cell = move
    assert s[0].route == (2, 3)
    s = book.advance(s, Tick([2], {}, {}))
    assert s[0].route == (3,)
    s = book.advance(s, Tick([2], {}, {}))  # did not take its route step
    assert s[0].route == ()
