"""The validator's conflict checks between robots (``vertex``, ``swap`` and
``rotation``), vectorised over a ``(T + 1) x N`` trajectory of flat cells.
Each check returns ``(count, the first <= cap violations in step order)``."""

from __future__ import annotations

import numpy as np

from sim_backend.verdict import Violation

_INT64_SAFE = 2**62
Found = dict[str, tuple[int, list[Violation]]]  # kind -> (count, the first violations)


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


def check_conflicts(arr: np.ndarray, size: int, forbid_rotations: bool, cap: int) -> Found:
    """Kind -> (count, first violations): vertex, and with two configurations
    or more swap (and rotation if forbidden), of two robots or more."""
    dense, u = _dense_ids(arr, size)
    srt = _Sorted(dense, u)
    out = {"vertex": _check_vertex(arr, srt, cap)}
    if arr.shape[0] > 1:
        moving = dense[:-1] != dense[1:]
        lo, hi = _entered_occupants(srt)
        out["swap"] = _check_swap(arr, dense, moving, srt, lo, hi, cap)
        if forbid_rotations:
            out["rotation"] = _check_rotation(arr, moving, srt, lo, hi, cap)
    return out
