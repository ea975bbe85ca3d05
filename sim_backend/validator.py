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

from types import MappingProxyType
from typing import Optional, Sequence

import numpy as np

from sim_backend.conflicts import check_conflicts
from sim_backend.verdict import COLLISION_KINDS, KINDS, Cost, Report, Violation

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

DEFAULT_MAX_VIOLATIONS = 1000

_KIND_ORDER = {k: i for i, k in enumerate(KINDS)}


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
            for k, (c, vs) in check_conflicts(arr, size, forbid_rotations, cap).items():
                counts[k], per_kind[k] = c, vs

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
