"""Independent plan validator: the safety judge for every benchmark and scenario.

This module deliberately shares no code with the planner (``dirac.planning``) or
with the grid's neighbour logic (``dirac.world.grid``).  Its only inputs are a
boolean occupancy array ``free[row, col]`` (True = passable, as produced by the
map reader) and a trajectory; everything else -- neighbourhood, conflicts,
costs -- is recomputed here from first principles.

A trajectory is a sequence of ``T + 1`` configurations; each configuration is a
sequence of ``N`` flat cells ``row * W + col``.  The step ``t -> t + 1`` is one
synchronous move of all robots; a robot either waits or moves to one of its four
neighbours.

Checks (``Violation.kind``):

``off_map``       a cell outside ``[0, H * W)``;
``obstacle``      a cell on the map that is not free;
``non_neighbor``  a move that is neither a wait nor a unit 4-neighbour step
                  (a jump from the end of one row to the start of the next is
                  *not* a neighbour step);
``vertex``        two or more robots on one cell in one configuration;
``swap``          two robots exchanging their cells in one step;
``rotation``      (only with ``forbid_rotations=True``) three or more robots
                  each entering the cell another one of them leaves in the same
                  step, closing a cycle.  DiRAC's robots enter a cell only after
                  its occupant has left it, so such a cycle would wait forever;
                  an open train (a chain that ends at a cell nobody occupies) is
                  legal;
``shape``         configurations with differing robot counts (or goals that do
                  not match the robot count).

``step`` of a violation is the index of the configuration where it happens; for
a move (``non_neighbor``, ``swap``, ``rotation``) it is the index of the arrival
configuration.  Off-map / obstacle cells are reported for every configuration in
which a robot stands on them.  Moves from or to an off-map cell are not
additionally judged as ``non_neighbor``.  Vertex, swap and rotation checks
compare raw cell numbers, so they also apply to off-map cells.

Everything is vectorised over the ``(T + 1) x N`` array; 1000 robots x 1000
steps validate in a fraction of a second.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping, Optional, Sequence

import numpy as np

__all__ = [
    "KINDS",
    "COLLISION_KINDS",
    "DEFAULT_MAX_VIOLATIONS",
    "Violation",
    "Report",
    "Cost",
    "validate",
    "solution_cost",
    "configs_from_paths",
]

KINDS: tuple[str, ...] = (
    "shape",
    "off_map",
    "obstacle",
    "non_neighbor",
    "vertex",
    "swap",
    "rotation",
)
COLLISION_KINDS: tuple[str, ...] = ("vertex", "swap", "rotation")
DEFAULT_MAX_VIOLATIONS = 1000

_KIND_ORDER = {k: i for i, k in enumerate(KINDS)}
_INT64_SAFE = 2**62


# --------------------------------------------------------------------------- #
# Result types
# --------------------------------------------------------------------------- #


@dataclass(frozen=True)
class Violation:
    """One safety violation.

    ``robots`` and ``cells`` depend on the kind:

    * ``off_map`` / ``obstacle``: ``(robot,)``, ``(cell,)``;
    * ``non_neighbor``: ``(robot,)``, ``(from_cell, to_cell)``;
    * ``vertex``: all robots on the cell (ascending), ``(cell,)``;
    * ``swap``: ``(i, j)`` with ``i < j``, ``(cell of i, cell of j)`` before the
      step;
    * ``rotation``: the cycle in order, starting at its lowest id --
      ``robots[k]`` enters the cell ``robots[k+1]`` leaves (cyclically);
      ``cells[k]`` is the cell ``robots[k]`` leaves;
    * ``shape``: ``()``, ``()`` and an explanation in ``detail``.
    """

    kind: str
    step: int
    robots: tuple[int, ...]
    cells: tuple[int, ...]
    detail: str = ""

    @property
    def cell(self) -> Optional[int]:
        """The first (for single-cell kinds: the) cell, or ``None``."""
        return self.cells[0] if self.cells else None

    def __str__(self) -> str:
        s = f"{self.kind} at step {self.step}"
        if self.robots:
            s += f": robots {list(self.robots)}"
        if self.cells:
            s += f", cells {list(self.cells)}"
        if self.detail:
            s += f" ({self.detail})"
        return s


@dataclass(frozen=True)
class Cost:
    """Solution cost under the standard MAPF convention.

    A robot's cost is (the last configuration index at which it is off its
    goal) + 1, and 0 if it is on its goal throughout.  A robot that never
    reaches its goal costs ``T + 1``; ``at_goal`` tells how many did.
    """

    soc: int
    makespan: int
    at_goal: int
    num_robots: int
    per_robot: tuple[int, ...] = field(repr=False, default=())

    @property
    def all_at_goal(self) -> bool:
        return self.at_goal == self.num_robots


@dataclass(frozen=True)
class Report:
    """Result of :func:`validate`.

    ``violations`` holds at most ``max_violations`` entries (the earliest ones,
    ordered by step); ``counts`` is exact for every kind regardless of the cap.
    """

    ok: bool
    violations: list[Violation]
    counts: Mapping[str, int]
    num_steps: int  # number of configurations, T + 1
    num_robots: int
    forbid_rotations: bool
    truncated: bool
    cost: Optional[Cost] = None

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    @property
    def collisions(self) -> int:
        return sum(self.counts[k] for k in COLLISION_KINDS)

    @property
    def off_map(self) -> int:
        return self.counts["off_map"]

    @property
    def obstacle(self) -> int:
        return self.counts["obstacle"]

    @property
    def non_neighbor(self) -> int:
        return self.counts["non_neighbor"]

    @property
    def vertex(self) -> int:
        return self.counts["vertex"]

    @property
    def swap(self) -> int:
        return self.counts["swap"]

    @property
    def rotation(self) -> int:
        return self.counts["rotation"]

    @property
    def shape(self) -> int:
        return self.counts["shape"]

    def by_kind(self, kind: str) -> list[Violation]:
        if kind not in _KIND_ORDER:
            raise ValueError(f"unknown violation kind {kind!r}")
        return [v for v in self.violations if v.kind == kind]

    def __bool__(self) -> bool:  # pragma: no cover - convenience
        return self.ok

    def __str__(self) -> str:
        head = (
            f"{self.num_robots} robots, {self.num_steps} configurations"
            f" ({max(self.num_steps - 1, 0)} steps)"
            + (", rotations forbidden" if self.forbid_rotations else "")
        )
        if self.cost is not None:
            head += (
                f"; soc {self.cost.soc}, makespan {self.cost.makespan},"
                f" {self.cost.at_goal}/{self.cost.num_robots} at goal"
            )
        if self.ok:
            return f"OK: {head}, no violations"
        parts = ", ".join(f"{k} {self.counts[k]}" for k in KINDS if self.counts[k])
        lines = [
            f"INVALID: {head}: {self.total} violations ({parts});"
            f" collisions {self.collisions}"
        ]
        shown = self.violations[:10]
        for v in shown:
            lines.append(f"  {v}")
        hidden = self.total - len(shown)
        if hidden > 0:
            lines.append(
                f"  ... and {hidden} more"
                + (" (list truncated)" if self.truncated else "")
            )
        return "\n".join(lines)


# --------------------------------------------------------------------------- #
# Input normalisation
# --------------------------------------------------------------------------- #


def _as_free(free) -> np.ndarray:
    a = np.asarray(free)
    if a.ndim != 2:
        raise ValueError(f"free must be a 2-D array, got shape {a.shape}")
    if a.dtype != np.bool_:
        if not np.issubdtype(a.dtype, np.integer):
            raise TypeError(f"free must be a boolean array, got dtype {a.dtype}")
        a = a != 0
    return a


def _as_int_array(x, what: str) -> np.ndarray:
    a = np.asarray(x)
    if a.size == 0:
        return a.astype(np.int64).reshape(a.shape)
    if a.dtype == np.bool_ or not np.issubdtype(a.dtype, np.integer):
        raise TypeError(f"{what} must hold integer flat cells, got dtype {a.dtype}")
    return a.astype(np.int64, copy=False)


def _split_configs(configs) -> tuple[np.ndarray, list[Violation], int, int]:
    """Return (array of the consistent prefix, shape violations, their count,
    number of configurations given)."""
    if isinstance(configs, np.ndarray):
        if configs.ndim != 2:
            raise ValueError(
                f"configs must be 2-D (T+1, N), got shape {configs.shape}"
            )
        if configs.shape[0] == 0:
            return (
                np.zeros((0, configs.shape[1]), np.int64),
                [Violation("shape", 0, (), (), "no configurations")],
                1,
                0,
            )
        return _as_int_array(configs, "configs"), [], 0, configs.shape[0]
    configs = list(configs)
    if not configs:
        return (
            np.zeros((0, 0), np.int64),
            [Violation("shape", 0, (), (), "no configurations")],
            1,
            0,
        )
    lengths = [len(c) for c in configs]
    n = lengths[0]
    bad = [t for t, m in enumerate(lengths) if m != n]
    shape_v = [
        Violation(
            "shape",
            t,
            (),
            (),
            f"configuration {t} has {lengths[t]} robots, configuration 0 has {n}",
        )
        for t in bad
    ]
    prefix = configs[: bad[0]] if bad else configs
    arr = _as_int_array(prefix, "configs")
    if arr.ndim != 2:  # e.g. N == 0 gives shape (S, 0) already; guard oddities
        arr = arr.reshape(len(prefix), n)
    return arr, shape_v, len(bad), len(configs)


# --------------------------------------------------------------------------- #
# Individual checks (each returns (count, first <= cap violations in step order))
# --------------------------------------------------------------------------- #


def _check_cells(arr, free_flat, size, cap):
    on_map = (arr >= 0) & (arr < size)
    off = ~on_map
    obst = np.zeros_like(on_map)
    obst[on_map] = ~free_flat[arr[on_map]]
    out = {}
    for kind, mask in (("off_map", off), ("obstacle", obst)):
        count = int(np.count_nonzero(mask))
        vs = []
        if count:
            tt, ii = np.nonzero(mask)
            for t, i in zip(tt[:cap].tolist(), ii[:cap].tolist()):
                vs.append(Violation(kind, t, (i,), (int(arr[t, i]),)))
        out[kind] = (count, vs)
    return out, on_map


def _check_moves(arr, on_map, width, cap):
    a, b = arr[:-1], arr[1:]
    judged = (a != b) & on_map[:-1] & on_map[1:]
    dr = np.abs(a // width - b // width)
    dc = np.abs(a % width - b % width)
    bad = judged & (dr + dc != 1)
    count = int(np.count_nonzero(bad))
    vs = []
    if count:
        tt, ii = np.nonzero(bad)
        for t, i in zip(tt[:cap].tolist(), ii[:cap].tolist()):
            vs.append(
                Violation(
                    "non_neighbor", t + 1, (i,), (int(arr[t, i]), int(arr[t + 1, i]))
                )
            )
    return count, vs


def _dense_ids(arr, size):
    """Cells as ids in ``[0, U)`` preserving equality (identity when on-map)."""
    if arr.size == 0 or (arr.min() >= 0 and arr.max() < size):
        return arr, max(size, 1)
    uniq, inv = np.unique(arr, return_inverse=True)
    return inv.reshape(arr.shape).astype(np.int64), len(uniq)


class _Sorted:
    """Per-configuration sort of the cells, shared by the conflict checks.

    ``order[t]`` sorts robots by cell in configuration ``t``; ``keys`` is the
    flattened ``t * U + cell`` in that order, hence globally ascending.
    """

    def __init__(self, dense: np.ndarray, u: int):
        s_count, n = dense.shape
        if s_count * u >= _INT64_SAFE:  # pragma: no cover - absurd sizes
            raise ValueError("trajectory too large to validate")
        self.n = n
        self.u = u
        self.order = np.argsort(dense, axis=1, kind="stable")
        self.srt = np.take_along_axis(dense, self.order, axis=1)
        self.keys = (np.arange(s_count, dtype=np.int64)[:, None] * u + self.srt).ravel()


def _check_vertex(arr, srt: _Sorted, cap):
    s_count, n = arr.shape
    if n < 2:
        return 0, []
    eq = srt.srt[:, 1:] == srt.srt[:, :-1]  # (S, N-1): position j+1 equals j
    if not eq.any():
        return 0, []
    starts = eq.copy()
    starts[:, 1:] &= ~eq[:, :-1]
    count = int(np.count_nonzero(starts))
    vs = []
    tt, jj = np.nonzero(starts)
    for t, j in zip(tt[:cap].tolist(), jj[:cap].tolist()):
        k = j
        row = eq[t]
        while k < n - 1 and row[k]:
            k += 1
        robots = tuple(sorted(srt.order[t, j : k + 1].tolist()))
        vs.append(Violation("vertex", t, robots, (int(arr[t, robots[0]]),)))
    return count, vs


def _entered_occupants(srt: _Sorted):
    """For every (t, i), t < T: the range ``[lo, hi)`` of positions in
    ``srt.keys`` of the robots that stand, in configuration t, on the cell robot
    i stands on in configuration t + 1.  (Normally 0 or 1 robots; more only when
    configuration t already has a vertex conflict.)  Both arrays are (T, N)."""
    n = srt.n
    t_count = srt.order.shape[0] - 1
    if n >= 256:
        # row by row: each search stays inside one cache-sized row
        lo_s = np.empty((t_count, n), np.int64)
        hi_s = np.empty((t_count, n), np.int64)
        rows = srt.srt
        for t in range(t_count):
            base = t * n
            lo_s[t] = np.searchsorted(rows[t], rows[t + 1], "left") + base
            hi_s[t] = np.searchsorted(rows[t], rows[t + 1], "right") + base
    else:
        # one global search: configuration t+1's cells keyed with step t
        # (ascending, as the keys are)
        before = srt.keys[: t_count * n]
        queries = srt.keys[n:] - srt.u
        lo_s = np.searchsorted(before, queries, "left").reshape(t_count, n)
        hi_s = np.searchsorted(before, queries, "right").reshape(t_count, n)
    lo = np.empty_like(lo_s)
    hi = np.empty_like(hi_s)
    np.put_along_axis(lo, srt.order[1:], lo_s, axis=1)
    np.put_along_axis(hi, srt.order[1:], hi_s, axis=1)
    return lo, hi


def _check_swap(arr, dense, moving, srt: _Sorted, lo, hi, cap):
    sel = moving & (hi > lo)
    tt, ii = np.nonzero(sel)
    if len(tt) == 0:
        return 0, []
    cnt = (hi - lo)[tt, ii]
    if (cnt == 1).all():
        pos = lo[tt, ii]
    else:  # several robots on the entered cell: consider each of them
        tt, ii = np.repeat(tt, cnt), np.repeat(ii, cnt)
        offs = np.repeat(np.cumsum(cnt) - cnt, cnt)
        pos = np.repeat(lo[sel], cnt) + (np.arange(len(tt)) - offs)
    jj = srt.order.ravel()[pos]  # robots standing at t on i's target
    # i < j dedupes; j must leave exactly for the cell i leaves
    hit = (ii < jj) & moving[tt, jj] & (dense[tt + 1, jj] == dense[tt, ii])
    tt, ii, jj = tt[hit], ii[hit], jj[hit]
    count = len(tt)
    vs = []
    if count:
        order = np.lexsort((jj, ii, tt))[:cap]
        for k in order.tolist():
            t, i, j = int(tt[k]), int(ii[k]), int(jj[k])
            vs.append(
                Violation("swap", t + 1, (i, j), (int(arr[t, i]), int(arr[t, j])))
            )
    return count, vs


def _check_rotation(arr, moving, srt: _Sorted, lo, hi, cap):
    """Cycles of length >= 3 in the per-step graph "i enters the cell j leaves".

    Nodes are the moving (t, i); i -> j when j stands, in configuration t, on
    the cell i moves to and j moves too.  (If several robots stand there --
    a vertex conflict, reported on its own -- the edge goes to one of them.)
    Node sets of one step are disjoint from other steps', so the graph is a
    union of per-step functional graphs, handled all at once by pointer
    doubling.
    """
    t_count, n = moving.shape
    if n < 3:
        return 0, []
    flat_moving = moving.ravel()
    m = int(np.count_nonzero(flat_moving))
    if m < 3:
        return 0, []
    compact = np.cumsum(flat_moving) - 1  # flat (t, i) -> node id, if moving
    tt, ii = np.nonzero(moving)  # node id k <-> (tt[k], ii[k])
    has = hi[tt, ii] > lo[tt, ii]
    j = np.where(has, srt.order.ravel()[np.where(has, lo[tt, ii], 0)], 0)
    target_flat = tt * n + j
    ok = has & flat_moving[target_flat]
    f = np.full(m + 1, m, dtype=np.int64)  # m is a sink mapping to itself
    f[:m][ok] = compact[target_flat[ok]]
    if not ok.any():
        return 0, []
    # After 2^k >= n + 1 jumps every path that has not fallen into the sink is
    # on a cycle (a step's cycles have at most n nodes); `low` is the minimum
    # node id over the first 2^k nodes of the path from x.
    ident = np.arange(m + 1, dtype=np.int64)
    low = ident.copy()
    fk = f.copy()
    span = 1
    while span < n + 1:
        low = np.minimum(low, low[fk])
        fk = fk[fk]
        span *= 2
    on_cycle = np.zeros(m + 1, dtype=bool)
    on_cycle[fk] = True
    on_cycle[m] = False
    rot = on_cycle & (f[f] != ident)  # 2-cycles are swaps
    leaders = np.nonzero(rot & (low == ident))[0]
    count = len(leaders)
    vs = []
    for x in leaders[:cap].tolist():
        t = int(tt[x])
        cyc = [x]
        y = int(f[x])
        while y != x:
            cyc.append(y)
            y = int(f[y])
        robots = [int(ii[c]) for c in cyc]
        r0 = robots.index(min(robots))
        robots = robots[r0:] + robots[:r0]
        cells = tuple(int(arr[t, r]) for r in robots)
        vs.append(Violation("rotation", t + 1, tuple(robots), cells))
    return count, vs


# --------------------------------------------------------------------------- #
# Public API
# --------------------------------------------------------------------------- #


def validate(
    free,
    configs: Sequence[Sequence[int]] | np.ndarray,
    *,
    forbid_rotations: bool = False,
    goals: Optional[Sequence[int]] = None,
    max_violations: int = DEFAULT_MAX_VIOLATIONS,
) -> Report:
    """Judge a trajectory on the map ``free`` (``free[row, col]`` True = passable).

    ``configs`` is a sequence (or a ``(T+1, N)`` integer array) of
    configurations of flat cells ``row * W + col``.  If ``goals`` is given, the
    report also carries the :class:`Cost`.  At most ``max_violations``
    violations are listed (the earliest); counts stay exact.
    """
    free = _as_free(free)
    height, width = free.shape
    size = height * width
    free_flat = free.ravel()
    cap = max(int(max_violations), 0)

    arr, shape_v, shape_count, given = _split_configs(configs)
    s_count, n = arr.shape if arr.ndim == 2 else (0, 0)

    counts = {k: 0 for k in KINDS}
    per_kind: dict[str, list[Violation]] = {k: [] for k in KINDS}
    counts["shape"] = shape_count
    per_kind["shape"] = shape_v[:cap]

    goals_arr = None
    if goals is not None:
        goals_arr = _as_int_array(goals, "goals").ravel()
        if len(goals_arr) != n:
            counts["shape"] += 1
            per_kind["shape"].append(
                Violation(
                    "shape", 0, (), (), f"goals has {len(goals_arr)} entries, {n} robots"
                )
            )
            goals_arr = None

    if s_count and n:
        cell_res, on_map = _check_cells(arr, free_flat, size, cap)
        for k, (c, vs) in cell_res.items():
            counts[k], per_kind[k] = c, vs
        if s_count > 1:
            counts["non_neighbor"], per_kind["non_neighbor"] = _check_moves(
                arr, on_map, max(width, 1), cap
            )
        if n > 1:
            dense, u = _dense_ids(arr, size)
            srt = _Sorted(dense, u)
            counts["vertex"], per_kind["vertex"] = _check_vertex(arr, srt, cap)
            if s_count > 1:
                moving = dense[:-1] != dense[1:]
                lo, hi = _entered_occupants(srt)
                counts["swap"], per_kind["swap"] = _check_swap(
                    arr, dense, moving, srt, lo, hi, cap
                )
                if forbid_rotations:
                    counts["rotation"], per_kind["rotation"] = _check_rotation(
                        arr, moving, srt, lo, hi, cap
                    )

    merged = [v for k in KINDS for v in per_kind[k]]
    merged.sort(key=lambda v: (v.step, _KIND_ORDER[v.kind], v.robots))
    total = sum(counts.values())
    violations = merged[:cap]

    cost = None
    if goals_arr is not None and s_count:
        cost = _cost(arr, goals_arr)

    return Report(
        ok=total == 0,
        violations=violations,
        counts=MappingProxyType(counts),
        num_steps=given,
        num_robots=n,
        forbid_rotations=forbid_rotations,
        truncated=total > len(violations),
        cost=cost,
    )


def _cost(arr: np.ndarray, goals: np.ndarray) -> Cost:
    s_count, n = arr.shape
    if n == 0:
        return Cost(0, 0, 0, 0, ())
    off = arr != goals[None, :]
    any_off = off.any(axis=0)
    last_off = (s_count - 1) - np.argmax(off[::-1], axis=0)
    per = np.where(any_off, last_off + 1, 0).astype(np.int64)
    return Cost(
        soc=int(per.sum()),
        makespan=int(per.max()),
        at_goal=int(np.count_nonzero(~off[-1])),
        num_robots=n,
        per_robot=tuple(per.tolist()),
    )


def solution_cost(
    configs: Sequence[Sequence[int]] | np.ndarray, goals: Sequence[int]
) -> Cost:
    """Sum of costs, makespan and robots at goal (standard MAPF convention).

    A robot's cost is the last configuration index at which it is off its goal,
    plus one; 0 if it stands on its goal from the first configuration on.
    ``soc`` sums it, ``makespan`` is its maximum, ``at_goal`` counts the robots
    on their goal in the final configuration.
    """
    arr, shape_v, _, _ = _split_configs(configs)
    if shape_v:
        raise ValueError(shape_v[0].detail)
    g = _as_int_array(goals, "goals").ravel()
    if len(g) != arr.shape[1]:
        raise ValueError(f"goals has {len(g)} entries, {arr.shape[1]} robots")
    return _cost(arr, g)


def configs_from_paths(paths: Sequence[Sequence[int]]) -> np.ndarray:
    """Per-robot paths (possibly of different lengths) -> ``(T+1, N)`` array.

    A robot whose path is shorter than the longest one waits on its last cell.
    """
    paths = [list(p) for p in paths]
    if not paths:
        return np.zeros((0, 0), np.int64)
    if any(len(p) == 0 for p in paths):
        raise ValueError("every path needs at least one cell")
    length = max(len(p) for p in paths)
    out = np.empty((length, len(paths)), np.int64)
    for i, p in enumerate(paths):
        a = _as_int_array(p, "paths")
        out[: len(a), i] = a
        out[len(a) :, i] = a[-1]
    return out
