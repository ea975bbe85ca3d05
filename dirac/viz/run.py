"""A picture of a launched run: map, zones, the leaders at the end, every
robot's path from the world's ground-truth log, and the job cells."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .paths import draw_paths, map_axes, save


def configs_from_log(starts: dict[int, int], log: list[tuple[int, int, int, int]], ticks: int) -> np.ndarray:
    """(ticks + 1) x N cells: each robot's cell at the end of each tick."""
    n = len(starts)
    out = np.empty((ticks + 1, n), dtype=np.int64)
    cur = np.array([starts[r] for r in range(n)], dtype=np.int64)
    out[0] = cur
    by_tick: dict[int, list[tuple[int, int]]] = {}
    for tick, robot, _, to in log:
        by_tick.setdefault(tick, []).append((robot, to))
    for k in range(ticks + 1):
        for robot, to in by_tick.get(k, ()):
            cur[robot] = to
        out[k] = cur
    return out


def render_run(run, out: str | Path) -> Path:
    """``run``: a ``dirac.runtime.results.ProcessRun``."""
    world, grid, layout = run.world, run.world.grid, run.sc.layout
    ticks = max(run.max_tick, 0)
    traj = configs_from_log(world._starts, world.log(), ticks)
    w = grid.width
    fig, ax = map_axes(grid, layout)
    for i, color in enumerate(draw_paths(ax, traj, w, lw=1.1, alpha=0.75)):
        rows, cols = np.divmod(traj[:, i], w)
        ax.plot(cols[-1], rows[-1], "s", color=color, ms=4, mfc="none")
    for rec in run.controller.records().values():
        r, c = divmod(rec.job.cell, w)
        ax.plot(c, r, "x", color="k" if rec.done else "red", ms=4, mew=1)
    leaders = {int(z): r for z, r in run.world_report.get("leader_of", {}).items() if r >= 0}
    for z, r in sorted(leaders.items()):
        rr, cc = divmod(int(traj[-1, r]), w)
        ax.plot(cc, rr, "*", color="gold", ms=13, mec="k", mew=0.8)
        ax.text(cc + 0.6, rr, f"L{z}:r{r}", fontsize=7, color="k")
    s = run.controller.summary()
    title = (f"dirac launch: {traj.shape[1]} robot processes, {ticks} ticks, {s['jobs_done']}/{s['jobs_total']} "
             "jobs\n(o start, square end, x job, star zone leader at the end)")
    return save(fig, ax, grid, title, out, dpi=110, fontsize=9)
