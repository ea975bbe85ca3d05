"""Tests for the independent plan validator (sim_backend.validator)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim_backend.validator import (
    COLLISION_KINDS,
    KINDS,
    Cost,
    Report,
    Violation,
    configs_from_paths,
    solution_cost,
    validate,
)


def open_map(h, w):
    return np.ones((h, w), dtype=bool)


def cell(r, c, w):
    return r * w + c


# --------------------------------------------------------------------------- #
# A deliberately naive reference judge (Python loops, no numpy tricks)
# --------------------------------------------------------------------------- #


def reference_counts(free, configs, forbid_rotations):
    h, w = free.shape
    counts = dict.fromkeys(KINDS, 0)
    n = len(configs[0])
    for t, conf in enumerate(configs):
        for c in conf:
            if not (0 <= c < h * w):
                counts["off_map"] += 1
            elif not free[c // w, c % w]:
                counts["obstacle"] += 1
        by_cell = {}
        for i, c in enumerate(conf):
            by_cell.setdefault(c, []).append(i)
        counts["vertex"] += sum(1 for rs in by_cell.values() if len(rs) > 1)
    for t in range(1, len(configs)):
        a, b = configs[t - 1], configs[t]
        for i in range(n):
            if a[i] == b[i]:
                continue
            if 0 <= a[i] < h * w and 0 <= b[i] < h * w:
                (r0, c0), (r1, c1) = divmod(a[i], w), divmod(b[i], w)
                if abs(r0 - r1) + abs(c0 - c1) != 1:
                    counts["non_neighbor"] += 1
        for i, j in itertools.combinations(range(n), 2):
            if a[i] != b[i] and a[i] == b[j] and a[j] == b[i]:
                counts["swap"] += 1
        if forbid_rotations:
            # i -> j when i moves onto the cell j stands on and j moves
            occ = {}
            for j in range(n):
                occ.setdefault(a[j], j)  # any one occupant (no duplicates here)
            nxt = {}
            for i in range(n):
                if a[i] != b[i] and b[i] in occ:
                    j = occ[b[i]]
                    if a[j] != b[j]:
                        nxt[i] = j
            seen = set()
            for start in sorted(nxt):
                if start in seen:
                    continue
                path, x = [], start
                pos = {}
                while x in nxt and x not in seen and x not in pos:
                    pos[x] = len(path)
                    path.append(x)
                    x = nxt[x]
                if x in pos and len(path) - pos[x] >= 3:
                    counts["rotation"] += 1
                seen.update(path)
    return counts


# --------------------------------------------------------------------------- #
# Clean plans
# --------------------------------------------------------------------------- #


def test_clean_plan_ok():
    w = 5
    free = open_map(4, w)
    configs = [
        [cell(0, 0, w), cell(3, 4, w)],
        [cell(0, 1, w), cell(3, 3, w)],
        [cell(1, 1, w), cell(3, 3, w)],  # robot 1 waits
        [cell(1, 2, w), cell(2, 3, w)],
    ]
    rep = validate(free, configs)
    assert isinstance(rep, Report)
    assert rep.ok
    assert rep.violations == []
    assert rep.total == 0 and rep.collisions == 0
    assert all(rep.counts[k] == 0 for k in KINDS)
    assert rep.num_steps == 4 and rep.num_robots == 2
    assert not rep.truncated
    assert str(rep).startswith("OK")
    # same answer from an array and with rotations forbidden
    assert validate(free, np.array(configs), forbid_rotations=True).ok


def test_single_configuration_and_no_robots():
    free = open_map(3, 3)
    assert validate(free, [[0, 4, 8]]).ok
    rep = validate(free, [[], [], []])
    assert rep.ok and rep.num_robots == 0 and rep.num_steps == 3


def test_report_and_violation_are_frozen():
    rep = validate(open_map(2, 2), [[0, 0]])
    with pytest.raises(AttributeError):
        rep.ok = True  # type: ignore[misc]
    with pytest.raises(AttributeError):
        rep.violations[0].step = 3  # type: ignore[misc]
    with pytest.raises(TypeError):
        rep.counts["vertex"] = 0  # type: ignore[index]


# --------------------------------------------------------------------------- #
# Conflicts
# --------------------------------------------------------------------------- #


def test_vertex_conflict_exact():
    w = 4
    free = open_map(3, w)
    configs = [
        [cell(0, 0, w), cell(0, 2, w), cell(2, 3, w)],
        [cell(0, 1, w), cell(0, 1, w), cell(2, 2, w)],  # 0 and 1 meet on (0,1)
        [cell(1, 1, w), cell(0, 1, w), cell(2, 1, w)],
    ]
    rep = validate(free, configs)
    assert not rep.ok
    assert rep.vertex == 1 and rep.collisions == 1 and rep.total == 1
    (v,) = rep.violations
    assert v == Violation("vertex", 1, (0, 1), (cell(0, 1, w),))
    assert v.cell == cell(0, 1, w)
    assert "vertex" in str(rep) and "INVALID" in str(rep)


def test_vertex_conflict_three_robots_is_one_violation():
    free = open_map(3, 3)
    configs = [[4, 4, 4, 0], [4, 4, 4, 1]]
    rep = validate(free, configs)
    assert rep.vertex == 2  # cell 4 in each of the two configurations
    assert [v.step for v in rep.violations] == [0, 1]
    assert all(v.robots == (0, 1, 2) and v.cells == (4,) for v in rep.violations)


def test_vertex_conflict_at_start():
    rep = validate(open_map(2, 2), [[3, 1, 3]])
    assert rep.violations == [Violation("vertex", 0, (0, 2), (3,))]


def test_swap_conflict_exact():
    w = 3
    free = open_map(3, w)
    a, b = cell(1, 0, w), cell(1, 1, w)
    configs = [[a, b, 8], [b, a, 8]]
    rep = validate(free, configs)
    assert rep.swap == 1 and rep.vertex == 0 and rep.collisions == 1
    assert rep.violations == [Violation("swap", 1, (0, 1), (a, b))]
    # robot order in the input does not matter for the reported pair
    rep2 = validate(free, [[8, b, a], [8, a, b]])
    assert rep2.violations == [Violation("swap", 1, (1, 2), (b, a))]


def test_swap_is_not_confused_with_following():
    # 0 follows 1 along a row: 1 -> 2, 0 -> 1 (legal train)
    free = open_map(1, 4)
    rep = validate(free, [[0, 1], [1, 2], [2, 3]], forbid_rotations=True)
    assert rep.ok


def test_non_neighbor_jump():
    w = 5
    free = open_map(5, w)
    configs = [[cell(0, 0, w)], [cell(0, 2, w)], [cell(1, 3, w)]]
    rep = validate(free, configs)
    assert rep.non_neighbor == 2 and rep.collisions == 0
    assert rep.violations == [
        Violation("non_neighbor", 1, (0,), (cell(0, 0, w), cell(0, 2, w))),
        Violation("non_neighbor", 2, (0,), (cell(0, 2, w), cell(1, 3, w))),
    ]


def test_row_wrap_is_not_a_neighbor():
    free = open_map(3, 10)
    rep = validate(free, [[9], [10]])
    assert rep.violations == [Violation("non_neighbor", 1, (0,), (9, 10))]
    rep = validate(free, [[10], [9]])
    assert rep.non_neighbor == 1
    # while 9 -> 19 (down) and 10 -> 11 (right) are neighbours
    assert validate(free, [[9, 10], [19, 11]]).ok


def test_move_onto_obstacle():
    w = 3
    free = open_map(3, w)
    free[1, 1] = False
    configs = [[cell(1, 0, w)], [cell(1, 1, w)], [cell(1, 1, w)], [cell(1, 2, w)]]
    rep = validate(free, configs)
    assert rep.obstacle == 2 and rep.non_neighbor == 0 and rep.off_map == 0
    assert rep.violations == [
        Violation("obstacle", 1, (0,), (4,)),
        Violation("obstacle", 2, (0,), (4,)),
    ]


@pytest.mark.parametrize("bad", [-1, -7, 12, 13, 10**9])
def test_off_map(bad):
    free = open_map(3, 4)  # cells 0..11
    rep = validate(free, [[0, 5], [bad, 5]])
    assert rep.off_map == 1 and rep.non_neighbor == 0
    assert rep.violations == [Violation("off_map", 1, (0,), (bad,))]


def test_off_map_cells_still_collide():
    free = open_map(2, 2)
    rep = validate(free, [[-1, -1], [0, 1]])
    assert rep.off_map == 2 and rep.vertex == 1


def test_ring_rotation_only_when_forbidden():
    # 2x2 block, four robots each moving one cell clockwise: every robot
    # enters the cell another one leaves, closing a cycle.
    w = 2
    free = open_map(2, w)
    a, b, c, d = cell(0, 0, w), cell(0, 1, w), cell(1, 1, w), cell(1, 0, w)
    ring = [[a, b, c, d], [b, c, d, a]]
    assert validate(free, ring).ok
    rep = validate(free, ring, forbid_rotations=True)
    assert rep.rotation == 1 and rep.collisions == 1 and rep.swap == 0
    assert rep.violations == [Violation("rotation", 1, (0, 1, 2, 3), (a, b, c, d))]


def test_three_robot_rotation_only_when_forbidden():
    # The 4-connected grid is bipartite, so a rotation of three robots needs a
    # non-neighbour move; it is still a rotation (and that move a jump).
    free = open_map(3, 3)
    configs = [[0, 1, 4], [1, 4, 0]]  # 0->1, 1->4, 2: 4->0 (a jump)
    rep = validate(free, configs)
    assert rep.rotation == 0 and rep.non_neighbor == 1
    rep = validate(free, configs, forbid_rotations=True)
    assert rep.rotation == 1 and rep.non_neighbor == 1
    (rot,) = rep.by_kind("rotation")
    assert rot.robots == (0, 1, 2) and rot.cells == (0, 1, 4) and rot.step == 1


def test_rotation_robot_order_starts_at_lowest_id():
    w = 2
    free = open_map(2, w)
    a, b, c, d = 0, 1, 3, 2  # ring a -> b -> c -> d -> a
    # robot 2 at a, robot 0 at b, robot 3 at c, robot 1 at d
    rep = validate(free, [[b, d, a, c], [c, a, b, d]], forbid_rotations=True)
    (v,) = rep.violations
    # 0 (at b) enters c (robot 3's), 3 enters d (robot 1's), 1 enters a (2's)
    assert v.robots == (0, 3, 1, 2) and v.cells == (b, c, d, a)


def test_train_into_vacated_cells_is_legal():
    # a 2-robot train, and a longer one, each ending at a free cell
    free = open_map(3, 6)
    configs = [
        [0, 1, 6, 7, 8],
        [1, 2, 7, 8, 9],
        [2, 3, 8, 9, 10],
    ]
    assert validate(free, configs, forbid_rotations=True).ok
    # a train ending at a robot that stays is a vertex conflict, not a rotation
    rep = validate(free, [[0, 1, 2], [1, 2, 2]], forbid_rotations=True)
    assert rep.vertex == 1 and rep.rotation == 0
    assert rep.violations == [Violation("vertex", 1, (1, 2), (2,))]


def test_two_rotations_and_a_swap_in_one_step():
    w = 6
    free = open_map(2, w)
    # ring 1 on columns 0-1, ring 2 on columns 2-3, swap on columns 4-5
    def ring(c0):
        a, b, c, d = cell(0, c0, w), cell(0, c0 + 1, w), cell(1, c0 + 1, w), cell(1, c0, w)
        return [a, b, c, d], [b, c, d, a]

    r1s, r1e = ring(0)
    r2s, r2e = ring(2)
    s, e = [4, 5], [5, 4]
    configs = [r1s + r2s + s, r1e + r2e + e]
    rep = validate(free, configs, forbid_rotations=True)
    assert rep.rotation == 2 and rep.swap == 1 and rep.collisions == 3
    assert [v.robots for v in rep.by_kind("rotation")] == [(0, 1, 2, 3), (4, 5, 6, 7)]
    assert rep.by_kind("swap")[0].robots == (8, 9)


def test_mismatched_robot_count():
    free = open_map(3, 3)
    configs = [[0, 1], [0, 2], [3], [3, 2]]
    rep = validate(free, configs)
    assert not rep.ok
    assert rep.shape == 1 and rep.num_steps == 4
    (v,) = rep.by_kind("shape")
    assert v.step == 2 and v.robots == () and "1 robots" in v.detail
    # the consistent prefix is still judged: 1 -> 2 is fine, nothing else
    assert rep.total == 1


def test_mismatched_robot_count_prefix_still_checked():
    free = open_map(3, 3)
    rep = validate(free, [[0, 1], [1, 1], [1]])
    assert rep.shape == 1 and rep.vertex == 1


def test_empty_plan_is_a_shape_violation():
    rep = validate(open_map(2, 2), [])
    assert not rep.ok and rep.shape == 1


def test_goals_shape_and_cost_in_report():
    free = open_map(1, 4)
    rep = validate(free, [[0, 3], [1, 3]], goals=[1, 3])
    assert rep.ok and rep.cost == solution_cost([[0, 3], [1, 3]], [1, 3])
    rep = validate(free, [[0, 3], [1, 3]], goals=[1])
    assert rep.shape == 1 and rep.cost is None


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ValueError):
        validate(np.ones(4, bool), [[0]])
    with pytest.raises(TypeError):
        validate(np.ones((2, 2), float), [[0]])
    with pytest.raises(TypeError):
        validate(open_map(2, 2), [[0.5]])
    with pytest.raises(ValueError):
        validate(open_map(2, 2), np.zeros((2, 2, 2), int))


def test_cap_keeps_exact_counts():
    free = open_map(1, 2)
    configs = [[0, 0]] * 50
    rep = validate(free, configs, max_violations=10)
    assert rep.vertex == 50 and len(rep.violations) == 10 and rep.truncated
    assert [v.step for v in rep.violations] == list(range(10))
    assert "40 more" in str(rep)


def test_cap_keeps_the_earliest_across_kinds():
    free = open_map(1, 3)
    # step 0: vertex; steps 1..: robot 0 off map, robot 1 jumping back and forth
    configs = [[0, 0]] + [[-5, 2 if t % 2 else 0] for t in range(1, 30)]
    rep = validate(free, configs, max_violations=5)
    steps = [v.step for v in rep.violations]
    assert steps == sorted(steps) and steps[0] == 0 and steps[-1] <= 3
    assert rep.off_map == 29 and rep.non_neighbor == 29 and rep.vertex == 1


# --------------------------------------------------------------------------- #
# Cost
# --------------------------------------------------------------------------- #


def test_cost_basic():
    # robot 0: 0 -> 1 -> 2 (goal 2, reached at t=2): cost 2
    # robot 1: starts on goal 5 and stays: cost 0
    configs = [[0, 5], [1, 5], [2, 5]]
    cost = solution_cost(configs, [2, 5])
    assert cost == Cost(soc=2, makespan=2, at_goal=2, num_robots=2, per_robot=(2, 0))
    assert cost.all_at_goal


def test_cost_leave_and_come_back():
    # robot 0 reaches its goal at t=1, leaves at t=2, back at t=4: cost 4
    configs = [[0, 9], [1, 9], [2, 9], [2, 9], [1, 9]]
    cost = solution_cost(configs, [1, 9])
    assert cost.per_robot == (4, 0)
    assert cost.soc == 4 and cost.makespan == 4 and cost.at_goal == 2


def test_cost_starting_on_goal_leaving_and_returning():
    configs = [[3], [4], [3], [3]]
    assert solution_cost(configs, [3]).per_robot == (2,)


def test_cost_unfinished_robot():
    configs = [[0, 1], [1, 2], [2, 3]]  # robot 1 never reaches 7
    cost = solution_cost(configs, [2, 7])
    assert cost.per_robot == (2, 3) and cost.soc == 5 and cost.makespan == 3
    assert cost.at_goal == 1 and not cost.all_at_goal


def test_cost_errors():
    with pytest.raises(ValueError):
        solution_cost([[0, 1]], [0])
    with pytest.raises(ValueError):
        solution_cost([[0, 1], [0]], [0, 1])


def test_configs_from_paths_pads_with_waits():
    arr = configs_from_paths([[0, 1, 2], [5]])
    assert arr.tolist() == [[0, 5], [1, 5], [2, 5]]
    assert validate(open_map(2, 3), arr).ok


# --------------------------------------------------------------------------- #
# Property-based
# --------------------------------------------------------------------------- #

H, W = 6, 7
STEPS = [(0, 0), (0, 1), (0, -1), (1, 0), (-1, 0)]


@st.composite
def walks(draw, n_robots=1, min_len=1, max_len=30):
    length = draw(st.integers(min_len, max_len))
    paths = []
    for _ in range(n_robots):
        r, c = draw(st.integers(0, H - 1)), draw(st.integers(0, W - 1))
        path = [r * W + c]
        for _ in range(length - 1):
            moves = [(r + dr, c + dc) for dr, dc in STEPS
                     if 0 <= r + dr < H and 0 <= c + dc < W]
            r, c = draw(st.sampled_from(moves))
            path.append(r * W + c)
        paths.append(path)
    return configs_from_paths(paths)


@given(walks())
def test_random_single_robot_walks_are_ok(configs):
    rep = validate(open_map(H, W), configs, forbid_rotations=True)
    assert rep.ok, str(rep)


@given(walks(n_robots=1, min_len=1), st.data())
def test_inserted_duplicate_is_always_a_vertex_conflict(configs, data):
    # give a second robot a wait-only path far away, then put it onto robot 0's
    # cell at one random step (it teleports there: non-neighbour moves are
    # expected too, but the vertex conflict must be reported exactly)
    s = len(configs)
    t = data.draw(st.integers(0, s - 1))
    other = np.full((s, 1), -1, dtype=np.int64)
    # park robot 1 on a cell robot 0 never visits, if one exists
    unused = sorted(set(range(H * W)) - set(configs[:, 0].tolist()))
    if not unused:
        return
    other[:] = unused[0]
    plan = np.hstack([configs, other])
    plan[t, 1] = plan[t, 0]
    rep = validate(open_map(H, W), plan)
    vertex = rep.by_kind("vertex")
    assert rep.vertex == 1
    assert vertex == [Violation("vertex", t, (0, 1), (int(configs[t, 0]),))]


@settings(max_examples=150, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.integers(1, 6),
    st.integers(1, 6),
    st.integers(1, 6),
    st.integers(1, 8),
    st.data(),
    st.booleans(),
)
def test_matches_naive_reference(h, w, n, s, data, forbid):
    free = np.array(
        data.draw(st.lists(st.lists(st.booleans(), min_size=w, max_size=w),
                           min_size=h, max_size=h)),
        dtype=bool,
    )
    size = h * w
    # cells mostly on the map, sometimes off; consecutive configs often close
    first = data.draw(st.lists(st.integers(-2, size + 1), min_size=n, max_size=n))
    configs = [first]
    for _ in range(s - 1):
        prev = configs[-1]
        nxt = []
        for c in prev:
            delta = data.draw(st.sampled_from([0, 0, 1, -1, w, -w, 2, w + 1]))
            nxt.append(c + delta)
        # sometimes copy a permutation of the previous config (swaps, cycles)
        if data.draw(st.booleans()):
            perm = data.draw(st.permutations(list(range(n))))
            nxt = [prev[p] for p in perm]
        configs.append(nxt)
    rep = validate(free, configs, forbid_rotations=forbid)
    ref = reference_counts(free, configs, forbid)
    assert dict(rep.counts) == ref
    assert rep.ok == (sum(ref.values()) == 0)
    assert rep.collisions == sum(ref[k] for k in COLLISION_KINDS)


@settings(max_examples=150, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(3, 10), st.integers(2, 6), st.data())
def test_trains_and_cycles_match_naive_reference(n, s, data):
    # n robots on distinct cells of a 4 x 4 map; each step, a random subset of
    # robots moves onto cells vacated by others or onto empty cells: trains,
    # cycles, swaps and vertex conflicts in all combinations
    free = open_map(4, 4)
    cells = data.draw(st.permutations(list(range(16))))[:n]
    configs = [list(cells)]
    for _ in range(s - 1):
        prev = configs[-1]
        nxt = list(prev)
        movers = data.draw(st.lists(st.integers(0, n - 1), unique=True))
        targets = data.draw(
            st.lists(st.integers(0, 15), min_size=len(movers), max_size=len(movers))
        )
        for i, c in zip(movers, targets):
            nxt[i] = c
        if data.draw(st.booleans()):  # close some cycle on purpose
            ring = data.draw(st.lists(st.integers(0, n - 1), unique=True, min_size=2))
            for a, b in zip(ring, ring[1:] + ring[:1]):
                nxt[a] = prev[b]
        configs.append(nxt)
    for forbid in (False, True):
        rep = validate(free, configs, forbid_rotations=forbid)
        assert dict(rep.counts) == reference_counts(free, configs, forbid)


@settings(max_examples=50)
@given(st.integers(1, 12), st.data())
def test_permutation_cycles_are_classified(n, data):
    # on a 1 x n row, apply a random permutation: every cycle of length 2 is a
    # swap, every cycle of length >= 3 a rotation (plus jumps)
    perm = data.draw(st.permutations(list(range(n))))
    configs = [list(range(n)), [perm[i] for i in range(n)]]
    seen, swaps, rots = set(), 0, 0
    for i in range(n):
        if i in seen or perm[i] == i:
            seen.add(i)
            continue
        length, x = 0, i
        while x not in seen:
            seen.add(x)
            x = perm[x]
            length += 1
        if length == 2:
            swaps += 1
        else:
            rots += 1
    rep = validate(open_map(1, n), configs, forbid_rotations=True)
    assert rep.swap == swaps and rep.rotation == rots and rep.vertex == 0


@pytest.mark.parametrize("seed", range(4))
def test_many_robots_match_naive_reference(seed):
    # >= 256 robots takes the row-by-row search path; mix every kind of fault
    rng = np.random.default_rng(seed)
    h, w, n = 20, 20, 300
    free = rng.random((h, w)) > 0.05
    configs = [rng.permutation(h * w)[:n]]
    for _ in range(5):
        prev = configs[-1]
        nxt = prev.copy()
        k = rng.integers(0, n, 60)
        nxt[k] = prev[rng.integers(0, n, 60)]  # enter others' cells: trains, cycles
        k = rng.integers(0, n, 20)
        nxt[k] = rng.integers(-3, h * w + 3, 20)  # anywhere, even off the map
        nxt[k[0]] = -1
        ring = rng.choice(n, 7, replace=False)
        nxt[ring] = prev[np.roll(ring, 1)]
        configs.append(nxt)
    configs = [c.tolist() for c in configs]
    for forbid in (False, True):
        rep = validate(free, configs, forbid_rotations=forbid)
        ref = reference_counts(free, configs, forbid)
        assert dict(rep.counts) == ref
        assert ref["vertex"] and ref["non_neighbor"] and ref["off_map"]
        if forbid:
            assert ref["rotation"]


# --------------------------------------------------------------------------- #
# Benchmark-size smoke test
# --------------------------------------------------------------------------- #


def synthetic_plan(n_robots=1000, steps=300, width=200):
    """Robots in private horizontal lanes shuttle back and forth; every
    fourth lane is a train of five robots moving in lock-step."""
    lanes_per_row = 4
    lane_len = width // lanes_per_row
    rows = np.arange(n_robots) // (lanes_per_row * 5)
    lane = (np.arange(n_robots) // 5) % lanes_per_row
    k = np.arange(n_robots) % 5  # position in the lane's train
    start = rows * width + lane * lane_len + k
    span = lane_len - 5
    t = np.arange(steps + 1) % (2 * span)
    off = np.minimum(t, 2 * span - t)
    configs = start[None, :] + off[:, None]
    return configs, rows.max() + 1, width


def test_benchmark_size_plan_validates_ok():
    configs, h, w = synthetic_plan()
    free = np.ones((h, w), dtype=bool)
    rep = validate(free, configs, forbid_rotations=True, goals=configs[-1])
    assert rep.ok, str(rep)
    assert rep.num_robots == 1000 and rep.num_steps == 301
    assert rep.cost is not None and rep.cost.at_goal == 1000
    # one injected conflict in the middle is found exactly
    bad = configs.copy()
    bad[150, 7] = bad[150, 900]
    rep = validate(free, bad)
    assert rep.vertex == 1
    assert rep.by_kind("vertex")[0].robots == (7, 900)
