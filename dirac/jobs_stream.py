"""Where jobs come from: seeded random streams and job files.

A job file holds one job per line, ``x y priority [release_ms]``, with
``x`` the column and ``y`` the row (as in MovingAI scenarios); ``#`` starts
a comment, blank lines are skipped, job ids are 0, 1, ... in line order.
Errors raise :class:`~dirac.world.errors.MapFormatError` naming
``path:line:`` and the fault.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .controller import JobError, JobSpec, check_job
from .world._textio import parse_int, parse_length, read_text, split_lines
from .world.errors import MapFormatError
from .world.grid import Grid
from .world.zones import ZoneLayout

SPREADS = ("uniform", "skewed")
HOT_SHARE = 0.60  # skewed: share of the jobs in the hot zone
WARM_SHARE = 0.25  # skewed: share in the second zone


def random_jobs(
    grid: Grid,
    zones: ZoneLayout,
    n: int,
    rng: np.random.Generator,
    spread: str = "uniform",
    priorities: int = 3,
    window_ms: float = 0.0,
) -> list[JobSpec]:
    """``n`` jobs on distinct free cells, ids ``0..n-1``.

    Priorities are uniform in ``[0, priorities)``; release times are uniform
    in ``[0, window_ms]``, sorted so job i is released no earlier than job i-1.

    ``spread="uniform"``: cells uniform over the free cells.
    ``spread="skewed"`` (the paper's uneven load), exactly:

    1. the *hot* zone is drawn uniformly from the zones with a free cell, the
       *warm* zone uniformly from the remaining ones;
    2. ``0.60 n`` cells (rounded half up) are drawn uniformly from the hot
       zone's free cells and ``0.25 n`` (rounded half up) from the warm
       zone's, each capped at what the zone holds;
    3. the rest are drawn uniformly from all free cells not yet taken, any zone;
    4. the cells are shuffled before ids are given, so ids (and release
       order) do not follow the zones.

    The hot zone thus holds at least 60% of the jobs whenever it has the room.
    With a single zone, the warm share falls to the rest.
    """
    if spread not in SPREADS:
        raise ValueError(f"spread must be one of {', '.join(map(repr, SPREADS))}, got {spread!r}")
    if n < 0:
        raise ValueError(f"n must be non-negative, got {n}")
    if priorities < 1:
        raise ValueError(f"priorities must be at least 1, got {priorities}")
    if not (math.isfinite(window_ms) and window_ms >= 0):
        raise ValueError(f"window_ms must be a non-negative number, got {window_ms}")
    if (zones.height, zones.width) != (grid.height, grid.width):
        raise ValueError(
            f"zones are laid out for a {zones.height}x{zones.width} map, the grid is {grid.height}x{grid.width}"
        )
    free = grid.free_cells()
    if n > len(free):
        raise ValueError(f"{n} jobs need {n} distinct free cells, the map has {len(free)}")

    if spread == "uniform":
        cells = rng.choice(free, size=n, replace=False)
    else:
        cells = _skewed_cells(free, zones, n, rng)

    prio = rng.integers(0, priorities, size=n)
    release = np.sort(rng.uniform(0.0, window_ms, size=n)) if window_ms > 0 else np.zeros(n)
    return [JobSpec(i, int(cells[i]), int(prio[i]), float(release[i])) for i in range(n)]


def _skewed_cells(free: np.ndarray, zones: ZoneLayout, n: int, rng: np.random.Generator) -> np.ndarray:
    owner = np.asarray(zones.owner_table)[free]
    candidates = [z for z in range(len(zones)) if np.any(owner == z)]
    hot = int(rng.choice(candidates))
    rest = [z for z in candidates if z != hot]
    picks = [(hot, _half_up(HOT_SHARE * n))]
    if rest:
        picks.append((int(rng.choice(rest)), _half_up(WARM_SHARE * n)))
    taken = np.zeros(len(free), dtype=bool)
    for zone, want in picks:
        idx = np.flatnonzero(owner == zone)
        chosen = rng.choice(idx, size=min(want, len(idx)), replace=False)
        taken[chosen] = True
    left = np.flatnonzero(~taken)
    taken[rng.choice(left, size=n - int(taken.sum()), replace=False)] = True
    return rng.permutation(free[taken])


def _half_up(x: float) -> int:
    return math.floor(x + 0.5)


def read_jobs(path: str | os.PathLike[str], grid: Grid) -> list[JobSpec]:
    """Jobs of a job file (see the module doc), checked against ``grid``."""
    return parse_jobs(read_text(path), grid, os.fspath(path))


def parse_jobs(text: str, grid: Grid, path: str = "<string>") -> list[JobSpec]:
    jobs: list[JobSpec] = []
    for line, raw in enumerate(split_lines(text), start=1):
        tokens = raw.split("#", 1)[0].split()
        if not tokens:
            continue
        if len(tokens) not in (3, 4):
            reason = f"expected 3 or 4 fields 'x y priority [release_ms]', found {len(tokens)}"
            raise MapFormatError(path, line, reason)
        x = parse_int(tokens[0], "x", path, line)
        y = parse_int(tokens[1], "y", path, line)
        priority = parse_int(tokens[2], "priority", path, line)
        release = parse_length(tokens[3], "release_ms", path, line) if len(tokens) == 4 else 0.0
        job_id = len(jobs)
        if not (0 <= x < grid.width and 0 <= y < grid.height):
            reason = f"job {job_id} at (x={x}, y={y}) is off the map (width {grid.width}, height {grid.height})"
            raise MapFormatError(path, line, reason)
        job = JobSpec(job_id, y * grid.width + x, priority, release)
        try:
            check_job(grid, job)
        except (JobError, ValueError) as e:
            raise MapFormatError(path, line, str(e)) from None
        jobs.append(job)
    return jobs


def format_jobs(grid: Grid, jobs: Sequence[JobSpec]) -> str:
    """Job-file text for ``jobs``: ids must be 0..n-1 (the file numbers by line)."""
    ordered = sorted(jobs, key=lambda j: j.job_id)
    ids = [j.job_id for j in ordered]
    if ids != list(range(len(ordered))):
        raise ValueError("a job file numbers jobs 0..n-1 by line: job ids must be exactly 0..n-1")
    lines = ["# x y priority release_ms"]
    for job in ordered:
        check_job(grid, job)
        if job.release_ms < 0:
            raise ValueError(f"job {job.job_id}: release_ms must be non-negative in a job file")
        row, col = grid.coord(job.cell)
        lines.append(f"{col} {row} {job.priority} {float(job.release_ms)!r}")
    return "\n".join(lines) + "\n"


def write_jobs(path: str | os.PathLike[str], grid: Grid, jobs: Sequence[JobSpec]) -> None:
    """Write a job file that :func:`read_jobs` reads back as ``jobs``."""
    text = format_jobs(grid, jobs)
    with open(Path(path), "w", encoding="ascii", newline="\n") as f:
        f.write(text)
