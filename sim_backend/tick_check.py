"""The tick-indexed conflict check: the monitor's second, independent opinion.

:func:`tick_conflicts` rebuilds every robot's cell at every tick from an
executed-move log alone and looks for vertex and swap conflicts (a lean numpy
pass; the tests check it against :func:`sim_backend.validator.validate`).
:meth:`sim_backend.world.World.tick_conflicts` runs it on the world's own log.
Nothing here is shared with ``dirac.planning``; the only import of ours is the
map type (:class:`dirac.world.grid.Grid`), for the signature.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import NamedTuple

import numpy as np

from dirac.world.grid import Grid

__all__ = ["TickConflict", "tick_conflicts"]


class TickConflict(NamedTuple):
    """A conflict found by the tick-indexed check.

    ``vertex``: ``robots`` (ascending) all stand on ``cells[0]`` at ``tick``.
    ``swap``: ``robots == (i, j)``, ``i < j``, exchanged ``cells`` (their cells
    before the step) between tick ``tick - 1`` and ``tick``.
    """

    tick: int
    kind: str
    robots: tuple[int, ...]
    cells: tuple[int, ...]


def tick_conflicts(
    grid: Grid | None,
    starts: Mapping[int, int],
    moves: Iterable[Sequence[int]] | np.ndarray,
) -> list[TickConflict]:
    """Vertex and swap conflicts of an executed-move log, tick by tick.

    ``moves`` are ``(tick, robot, from, to)`` (any order; an ``(M, 4)`` integer
    array is taken as is).  A robot's cell at tick ``t`` is where its last move
    with tick ``<= t`` left it, else its start (the ``from`` column is not
    trusted: the previous cell is reconstructed).  ``grid`` is not needed for
    these two checks (kept for a uniform signature; may be ``None``).

    Only the ticks at which some robot moved are materialised -- the
    configuration cannot change in between, so nothing is lost and huge tick
    numbers cost nothing.  A vertex conflict (two or more robots on one cell)
    is reported once, at the tick it begins (and again if the set of robots on
    the cell changes); a swap (two robots exchanging cells between tick
    ``t - 1`` and ``t``) at tick ``t``.  Conflicts among the starts are
    reported at tick ``-1``.  Sorted by (tick, kind, robots).  ``ValueError``
    for a move of a robot not in ``starts`` or two moves of one robot at one
    tick.
    """
    del grid
    if isinstance(moves, np.ndarray):
        m = moves
    else:
        m = np.array(list(moves), dtype=np.int64)
    if m.size == 0:
        m = np.zeros((0, 4), np.int64)
    if m.ndim != 2 or m.shape[1] != 4:
        raise ValueError(
            f"moves must be (tick, robot, from, to) rows, got shape {m.shape}"
        )
    return _tick_conflicts(
        {int(r): int(c) for r, c in starts.items()}, m.astype(np.int64, copy=False)
    )


def _tick_conflicts(starts: Mapping[int, int], m: np.ndarray) -> list[TickConflict]:
    ids = np.array(sorted(starts), dtype=np.int64)
    n = len(ids)
    if n == 0 or len(m) == 0:
        return _start_conflicts(starts) if n > 1 else []
    if len(m) > 1 and not (m[1:, 0] >= m[:-1, 0]).all():
        # near-sorted in practice (the world logs in completion order): timsort is cheap
        m = m[np.argsort(m[:, 0], kind="stable")]
    ticks, rob, to = m[:, 0], m[:, 1], m[:, 3]
    if ids[0] == 0 and ids[-1] == n - 1:
        cols = rob  # ids are 0 .. n-1
        known = (cols >= 0) & (cols < n)
    else:
        cols = np.minimum(np.searchsorted(ids, rob), n - 1)
        known = ids[cols] == rob
    if not known.all():
        raise ValueError(f"move of robot {int(rob[~known][0])}, which has no start")
    new = np.empty(len(ticks), bool)
    new[0] = True
    np.not_equal(ticks[1:], ticks[:-1], out=new[1:])
    uniq = ticks[new]
    rows = np.cumsum(new)  # 1-based: row 0 holds the starts (tick -1)
    n_rows = len(uniq) + 1
    row_tick = [-1] + uniq.tolist()

    cells = np.zeros((n_rows, n), np.int64)
    cells[0] = [starts[int(r)] for r in ids]
    has = np.zeros((n_rows, n), bool)
    has[0] = True
    cells[rows, cols] = to
    has[rows, cols] = True
    if int(np.count_nonzero(has)) != n + len(m):
        raise ValueError("two moves of one robot at one tick")
    # forward fill: a robot keeps its cell through the rows it did not move in
    src = np.where(has, np.arange(n_rows)[:, None], 0)
    np.maximum.accumulate(src, axis=0, out=src)
    configs = cells[src, np.arange(n)[None, :]]
    prev = configs[rows - 1, cols]

    lo = int(configs.min())
    if lo < 0:  # off-map cells in a hand-made log: rank them
        vals, dense = np.unique(configs, return_inverse=True)
        dconf = dense.reshape(configs.shape)
        u = len(vals)
    else:
        dconf = configs
        u = int(configs.max()) + 1
    out: list[TickConflict] = []

    # vertex: one sort of all (row, cell) keys; equal neighbours are
    # conflicts (details are gathered only for the rows that have one)
    if n_rows * u >= 2**62:  # pragma: no cover - absurd sizes
        raise ValueError("log too large to check")
    keys = np.sort((np.arange(n_rows, dtype=np.int64)[:, None] * u + dconf).ravel())
    dup = keys[1:] == keys[:-1]
    bad_rows = np.unique(keys[1:][dup] // u).tolist() if dup.any() else []
    groups: dict[int, set[tuple[tuple[int, ...], int]]] = {}
    for r in bad_rows:
        by_cell: dict[int, list[int]] = {}
        for i, c in enumerate(configs[r].tolist()):
            by_cell.setdefault(c, []).append(int(ids[i]))
        found = {(tuple(rs), c) for c, rs in by_cell.items() if len(rs) > 1}
        groups[r] = found
        for robots, cell in sorted(found - groups.get(r - 1, set())):
            out.append(TickConflict(row_tick[r], "vertex", robots, (cell,)))

    # swap: two moves of one row along one edge in opposite directions.  Key
    # every move by (row, unordered edge); equal neighbours in the sorted keys
    # are candidates (more than two only with a vertex conflict).
    moving = prev != to
    if moving.any():
        r_m, c_m, a_m, b_m = rows[moving], cols[moving], prev[moving], to[moving]
        a_d = dconf[r_m - 1, c_m]
        b_d = dconf[r_m, c_m]
        if n_rows * u * u < 2**62:
            edge = (r_m * u + np.minimum(a_d, b_d)) * u + np.maximum(a_d, b_d)
        else:  # pragma: no cover - absurd sizes: rank the edges first
            _, edge = np.unique(
                np.stack([r_m, np.minimum(a_d, b_d), np.maximum(a_d, b_d)], 1),
                axis=0,
                return_inverse=True,
            )
            edge = edge.reshape(-1)
        order = np.argsort(edge, kind="stable")
        es = edge[order]
        same = np.flatnonzero(es[1:] == es[:-1])
        pairs: set[tuple[int, int]] = set()
        k = 0
        while k < len(same):  # runs of equal keys: try every pair in the run
            start = same[k]
            end = start + 1
            while k + 1 < len(same) and same[k + 1] == end:
                k += 1
                end += 1
            run = order[start : end + 1].tolist()
            for x in run:
                for y in run:
                    if (
                        a_m[x] == b_m[y]
                        and b_m[x] == a_m[y]
                        and ids[c_m[x]] < ids[c_m[y]]
                    ):
                        pairs.add((x, y))
            k += 1
        for x, y in sorted(pairs):
            r = int(r_m[x])
            out.append(
                TickConflict(
                    row_tick[r],
                    "swap",
                    (int(ids[c_m[x]]), int(ids[c_m[y]])),
                    (int(a_m[x]), int(a_m[y])),
                )
            )
    out.sort(key=lambda c: (c.tick, c.kind, c.robots))
    return out


def _start_conflicts(starts: Mapping[int, int]) -> list[TickConflict]:
    by_cell: dict[int, list[int]] = {}
    for r in sorted(starts):
        by_cell.setdefault(int(starts[r]), []).append(int(r))
    return sorted(
        TickConflict(-1, "vertex", tuple(rs), (c,))
        for c, rs in by_cell.items()
        if len(rs) > 1
    )
