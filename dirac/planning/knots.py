"""Deadlock resolution: untie a knot of robots with a short joint plan.

PIBT looks one step ahead. In 1-wide aisles and connectors a few robots can
shuttle for ever: a robot parked on its goal must step aside and come back
for another to pass, and no one-step rule (nor the paper's force ramping)
finds that. When a robot has been stuck for a while, its zone searches the
joint moves of the few robots around it:

* window: the zone's own free cells within ``radius`` steps of the stuck
  robot, minus cells of robots left out (they stay put);
* the robots: the stuck one and its nearest neighbours in the window (at
  most ``cap``);
* weighted best-first search over their joint configurations, one robot
  stepping into a free cell at a time (cost: the steps so far, plus twice
  the stuck robot's potential, plus how far the others are pushed from
  theirs), for the configuration where the stuck robot stands closest to
  its goal while no other robot is farther from its own than it started;
  bounded by ``max_nodes`` configurations, and within its window complete;
* the sequence is then compressed into parallel ticks (robots step together
  into cells that are empty at the start of the tick), so it has no swaps,
  no rings, and no following inside the knot.

A knot that resists is tried again every ``knot_after`` stuck ticks in a
window two cells wider with twice the budget (``escalate``): robots that must
reorder in an aisle, round a loop of aisles or past a parked robot's pocket,
need a window that holds the whole loop.

The routes are committed: the robots carry them in their state and every
zone gives them their next route cell before anyone else (see pibt.py), so
the knot unties over the next ticks. Only cells the zone owns are used, so
no other zone has to agree. Pure and deterministic: every member computes
the same routes from the same snapshot.
"""

from __future__ import annotations

import heapq
from collections import deque
from typing import Callable, Iterator, Sequence

from ..world.grid import Cell
from .astar import unwind

Route = tuple[Cell, ...]  # cells at the ends of the next ticks
Joint = tuple[Cell, ...]  # one cell per robot of the knot


def window(
    start: Cell, nbr: Sequence[tuple[Cell, ...]], allowed: Callable[[Cell], bool], radius: int
) -> dict[Cell, int]:
    """Allowed cells within ``radius`` steps of ``start`` (cell -> steps)."""
    seen = {start: 0}
    todo = deque([start])
    while todo:
        c = todo.popleft()
        if seen[c] == radius:
            continue
        for u in nbr[c]:
            if u not in seen and allowed(u):
                seen[u] = seen[c] + 1
                todo.append(u)
    return seen


def _knot(
    center: int,
    cells: Sequence[Cell],
    nbr: Sequence[tuple[Cell, ...]],
    allowed: Callable[[Cell], bool],
    radius: int,
    cap: int,
) -> tuple[dict[Cell, int], list[int]]:
    """The window around ``center`` and its nearest ``cap`` robots (the
    center included); the cells of robots left out are cut from the window:
    they stay where they are."""
    area = window(cells[center], nbr, allowed, radius)
    at = {c: k for k, c in enumerate(cells) if c in area}
    near = sorted(at.values(), key=lambda k: (area[cells[k]], k))[:cap]
    if center not in near:
        near = [center, *near[: cap - 1]]
    keep = set(near)
    for c, k in at.items():
        if k not in keep:
            del area[c]
    return area, near


def single_moves(q: Joint, options: Sequence[Sequence[Cell]]) -> Iterator[tuple[int, Cell, Joint]]:
    """(robot, its new cell, configuration) one robot's step away from q,
    into a cell nobody holds."""
    held = set(q)
    for i, opts in enumerate(options):
        for u in opts:
            if u not in held:
                yield i, u, q[:i] + (u,) + q[i + 1 :]


def compress(path: Sequence[Joint]) -> list[Joint]:
    """Merge consecutive single steps into parallel ticks where that is safe:
    a robot moves at most once a tick, never into a cell someone else holds
    at the end of the tick or leaves on a move merged later, no swaps."""
    out = [path[0]]
    i = 1
    while i < len(path):
        cur, moved = list(out[-1]), set()
        start = out[-1]
        while i < len(path):
            (k,) = [j for j in range(len(cur)) if path[i][j] != path[i - 1][j]] or [None]
            if k is None or k in moved or not _merge_ok(start, cur, k, path[i][k]):
                break
            cur[k] = path[i][k]
            moved.add(k)
            i += 1
        if not moved:  # cannot happen for single steps; keep progress safe
            cur = list(path[i])
            i += 1
        out.append(tuple(cur))
    return out


def _merge_ok(start: Joint, cur: list[Cell], k: int, to: Cell) -> bool:
    """Robot k may also step to ``to`` in this tick: the cell is empty at the
    start of the tick (no following inside a merged tick, hence no rings)."""
    return to not in start and to not in cur


def untangle(
    center: int,
    cells: Sequence[Cell],
    dist: Sequence[Sequence[int]],
    order: Sequence[int],
    nbr: Sequence[tuple[Cell, ...]],
    allowed: Callable[[Cell], bool],
    radius: int = 4,
    cap: int = 4,
    max_nodes: int = 2000,
) -> dict[int, Route]:
    """Routes for the robots around robot ``center`` (indices into
    ``cells``), or {} when the search finds none.

    ``dist[k]`` is robot k's potential field; ``order`` (highest priority
    first) is kept for the signature's sake: ties are broken by cell order.
    """
    del order
    area, near = _knot(center, cells, nbr, allowed, radius, cap)
    robots = [center] + [k for k in near if k != center]
    options_at = {c: (c, *(u for u in nbr[c] if u in area)) for c in area}
    start = tuple(cells[k] for k in robots)
    fields = [dist[k] for k in robots]
    before = [f[c] for f, c in zip(fields, start)]
    return _search(start, fields, before, options_at, max_nodes, robots)


def _search(
    start: Joint,
    fields: Sequence[Sequence[int]],
    before: Sequence[int],
    options_at: dict[Cell, tuple[Cell, ...]],
    max_nodes: int,
    robots: Sequence[int],
) -> dict[int, Route]:
    """Weighted best-first search over joint configurations: depth plus twice
    the stuck robot's potential plus what the others have been displaced.
    One robot moves per edge, so a child's score and its count of displaced
    robots follow from its parent's in O(1) (per-cell tables, read once).
    A configuration is kept as one integer (a cell per ``bits`` bits): a
    child is its parent plus one shifted difference, cheap to hash."""
    cells = list(options_at)
    lead = {c: 2 * fields[0][c] for c in cells}  # the stuck robot's score per cell
    # the others': how far a cell is past the robot's start potential
    excess = [{c: max(0, f[c] - b) for c in cells} for f, b in zip(fields[1:], before[1:])]
    unit = _step_cost(fields[0], start[0], options_at[start[0]])
    floor = min(fields[0][c] for c in cells)  # nothing in the window beats this
    f0, n = fields[0], len(start)
    bits = max(cells).bit_length()
    shifts = [bits * i for i in range(n)]
    mask = (1 << bits) - 1
    root = sum(c << b for c, b in zip(start, shifts))
    parent: dict[int, int] = {root: root}
    best, best_key = None, (before[0], 0)
    todo = [(2 * before[0], 0, root, 2 * before[0], 0, 0)]  # f, tiebreak, q, score, displaced, depth
    pop, push = heapq.heappop, heapq.heappush
    while todo and len(parent) < max_nodes and best_key[0] > floor:
        _, _, code, score, displaced, depth = pop(todo)
        q = [(code >> b) & mask for b in shifts]
        held = set(q)
        depth += 1
        base = unit * depth
        here = lead[q[0]]
        for u in options_at[q[0]]:  # the stuck robot steps
            if u in held:
                continue
            nq = code + u - q[0]
            if nq in parent:
                continue
            parent[nq] = code
            nscore = score + lead[u] - here
            if displaced == 0 and (f0[u], depth) < best_key:
                best, best_key = nq, (f0[u], depth)  # the stuck robot as far on as it gets
            push(todo, (base + nscore, len(parent), nq, nscore, displaced, depth))
        key = (f0[q[0]], depth)
        for i in range(1, n):  # another robot steps
            c, b, ex = q[i], shifts[i], excess[i - 1]
            old = ex[c]
            for u in options_at[c]:
                if u in held:
                    continue
                nq = code + ((u - c) << b)
                if nq in parent:
                    continue
                parent[nq] = code
                new = ex[u]
                nscore, ndisp = score + new - old, displaced + (new > 0) - (old > 0)
                if ndisp == 0 and key < best_key:
                    best, best_key = nq, key
                push(todo, (base + nscore, len(parent), nq, nscore, ndisp, depth))
    if best is None:
        return {}
    path = [tuple((c >> b) & mask for b in shifts) for c in unwind(parent, best)]
    return _routes(robots, compress(path))


def _step_cost(field: Sequence[int], cell: Cell, options: Sequence[Cell]) -> int:
    """What one step costs in the field's units (potentials may be scaled)."""
    steps = [abs(field[u] - field[cell]) for u in options if u != cell]
    return max(1, min(steps, default=1))


def _routes(robots: Sequence[int], path: Sequence[Joint]) -> dict[int, Route]:
    """Per robot that moves, its cells after each tick up to its last move
    (a robot the plan only keeps in place is not committed: PIBT and the
    committed robots' priority keep it out of the way)."""
    out = {}
    for i, k in enumerate(robots):
        cells = [q[i] for q in path]
        last = max((t for t in range(1, len(cells)) if cells[t] != cells[t - 1]), default=0)
        if last:
            out[k] = tuple(cells[1 : last + 1])
    return out


# -- knots that resist: wider windows ------------------------------------------

WIDEST = 5  # how many times a resisting knot's window grows past the first (radius 14, 64k nodes)


def escalate(
    center: int,
    cells: Sequence[Cell],
    dist: Sequence[Sequence[int]],
    nbr: Sequence[tuple[Cell, ...]],
    allowed: Callable[[Cell], bool],
    attempt: int,
    grow: int = 1,
) -> dict[int, Route]:
    """Routes for the ``attempt``-th try (1, 2, ...) at robot ``center``'s
    knot. The first ``grow + 1`` tries search small windows (radius and cap
    4, 5, ...); a knot that resists them (robots reordering through a loop
    of aisles, parked robots stepping out of a pocket and back) gets a
    window two cells wider per try and twice the budget, up to ``WIDEST``
    times, with two robot caps: a few robots (the others stay put, so the
    search is deep) and, unless that already brings the stuck robot as far
    as the window allows, more (others can make room): the plan that takes
    the stuck robot farther wins (ties: the first)."""
    if attempt <= grow + 1:
        a = attempt - 1
        return untangle(
            center, cells, dist, (), nbr, allowed, radius=4 + a, cap=4 + a, max_nodes=2000 * (1 + a)
        )
    g = min(attempt - grow - 1, WIDEST)
    radius, budget = 4 + 2 * g, 2000 << g
    f, here = dist[center], cells[center]
    floor = min(f[c] for c in window(here, nbr, allowed, radius))  # as far as the window goes
    best: dict[int, Route] = {}
    reach = f[here]
    for cap in sorted({4 + min(g, 2), 4 + 2 * min(g, 2)}):
        routes = untangle(
            center, cells, dist, (), nbr, allowed, radius=radius, cap=cap, max_nodes=budget
        )
        if center in routes and f[routes[center][-1]] < reach:
            best, reach = routes, f[routes[center][-1]]
        if reach == floor:
            break
    return best
