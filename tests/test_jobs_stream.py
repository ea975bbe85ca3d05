"""Job streams: seeded random jobs (uniform, skewed) and job files."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from dirac.controller import JobSpec
from dirac.jobs_stream import random_jobs, read_jobs, write_jobs
from dirac.world.errors import MapFormatError
from dirac.world.grid import Grid
from dirac.world.maps import load_paper_map
from dirac.world.zones import ZoneLayout


def grid_of(*rows: str) -> Grid:
    """'.' free, '@' obstacle."""
    return Grid(np.array([[ch == "." for ch in row] for row in rows]))


GRID = grid_of("....", ".@..", "....")  # 3x4, cell 5 (x=1, y=1) blocked
PAPER = load_paper_map()
PAPER_ZONES = ZoneLayout(30, 30, 3, 3)


def zone_shares(jobs: list[JobSpec]) -> list[float]:
    counts = Counter(PAPER_ZONES.owner(j.cell) for j in jobs)
    return sorted((v / len(jobs) for v in counts.values()), reverse=True)


# -- random_jobs ----------------------------------------------------------------


@pytest.mark.parametrize("spread", ["uniform", "skewed"])
def test_deterministic_per_seed(spread: str) -> None:
    a = random_jobs(PAPER, PAPER_ZONES, 40, np.random.default_rng(7), spread, window_ms=500.0)
    b = random_jobs(PAPER, PAPER_ZONES, 40, np.random.default_rng(7), spread, window_ms=500.0)
    c = random_jobs(PAPER, PAPER_ZONES, 40, np.random.default_rng(8), spread, window_ms=500.0)
    assert a == b and a != c


@pytest.mark.parametrize("spread", ["uniform", "skewed"])
def test_fields_ids_cells_priorities_releases(spread: str) -> None:
    jobs = random_jobs(PAPER, PAPER_ZONES, 120, np.random.default_rng(1), spread, priorities=4, window_ms=1000.0)
    assert [j.job_id for j in jobs] == list(range(120))
    cells = [j.cell for j in jobs]
    assert len(set(cells)) == 120 and all(PAPER.is_free(c) for c in cells)
    assert all(type(c) is int for c in cells)
    assert {j.priority for j in jobs} == {0, 1, 2, 3}
    releases = [j.release_ms for j in jobs]
    assert releases == sorted(releases) and 0.0 <= releases[0] and releases[-1] <= 1000.0
    assert releases[-1] - releases[0] > 500.0  # spread over the window, not bunched


def test_zero_window_releases_everything_at_once() -> None:
    jobs = random_jobs(GRID, ZoneLayout(3, 4, 1, 2), 5, np.random.default_rng(0))
    assert [j.release_ms for j in jobs] == [0.0] * 5


@pytest.mark.parametrize("spread", ["uniform", "skewed"])
def test_all_free_cells_can_be_taken(spread: str) -> None:
    jobs = random_jobs(GRID, ZoneLayout(3, 4, 1, 2), 11, np.random.default_rng(3), spread)
    assert sorted(j.cell for j in jobs) == [c for c in range(12) if c != 5]


def test_more_jobs_than_free_cells_rejected() -> None:
    with pytest.raises(ValueError, match="12 jobs need 12 distinct free cells, the map has 11"):
        random_jobs(GRID, ZoneLayout(3, 4, 1, 2), 12, np.random.default_rng(0))


def test_unknown_spread_names_allowed_values() -> None:
    with pytest.raises(ValueError, match="'uniform', 'skewed'.*'gaussian'"):
        random_jobs(GRID, ZoneLayout(3, 4, 1, 2), 3, np.random.default_rng(0), spread="gaussian")


def test_zones_must_match_grid() -> None:
    with pytest.raises(ValueError, match="3x4"):
        random_jobs(GRID, PAPER_ZONES, 3, np.random.default_rng(0))


@pytest.mark.parametrize("seed", range(6))
def test_skewed_is_uneven(seed: int) -> None:
    jobs = random_jobs(PAPER, PAPER_ZONES, 50, np.random.default_rng(seed), "skewed")
    shares = zone_shares(jobs)
    assert shares[0] >= 0.60  # 0.6 * 50 = 30 drawn there, plus any of the rest
    assert shares[0] + shares[1] >= 0.86  # 12.5 rounds up: 13 in the warm zone


def test_skewed_hot_zone_varies_with_seed() -> None:
    hot = {
        Counter(
            PAPER_ZONES.owner(j.cell) for j in random_jobs(PAPER, PAPER_ZONES, 50, np.random.default_rng(s), "skewed")
        ).most_common(1)[0][0]
        for s in range(12)
    }
    assert len(hot) >= 3


def test_skewed_ids_do_not_follow_zones() -> None:
    jobs = random_jobs(PAPER, PAPER_ZONES, 50, np.random.default_rng(0), "skewed")
    hot = Counter(PAPER_ZONES.owner(j.cell) for j in jobs).most_common(1)[0][0]
    first = [PAPER_ZONES.owner(j.cell) == hot for j in jobs[:30]]
    assert not all(first)


@pytest.mark.parametrize("seed", range(4))
def test_uniform_is_not_skewed(seed: int) -> None:
    jobs = random_jobs(PAPER, PAPER_ZONES, 200, np.random.default_rng(seed), "uniform")
    assert zone_shares(jobs)[0] <= 0.30


# -- job files ------------------------------------------------------------------


def test_round_trip(tmp_path: Path) -> None:
    jobs = random_jobs(PAPER, PAPER_ZONES, 60, np.random.default_rng(5), "skewed", window_ms=777.7)
    path = tmp_path / "jobs.txt"
    write_jobs(path, PAPER, jobs)
    assert read_jobs(path, PAPER) == jobs
    assert read_jobs(str(path), PAPER) == jobs


def test_read_format_comments_blank_lines_optional_release(tmp_path: Path) -> None:
    path = tmp_path / "jobs.txt"
    path.write_text("# x y priority [release_ms]\n\n3 0 2\n  0 2 1 12.5  # a trailing comment\r\n\t\n2 1 0 0\n")
    assert read_jobs(path, GRID) == [JobSpec(0, 3, 2, 0.0), JobSpec(1, 8, 1, 12.5), JobSpec(2, 6, 0, 0.0)]


def test_written_file_is_readable_text(tmp_path: Path) -> None:
    path = tmp_path / "jobs.txt"
    write_jobs(path, GRID, [JobSpec(0, 3, 2, 0.0), JobSpec(1, 8, 1, 12.5)])
    assert path.read_text() == "# x y priority release_ms\n3 0 2 0.0\n0 2 1 12.5\n"


def test_write_rejects_ids_a_file_cannot_hold(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="0..n-1"):
        write_jobs(tmp_path / "j.txt", GRID, [JobSpec(1, 3)])


def test_empty_file_has_no_jobs(tmp_path: Path) -> None:
    path = tmp_path / "jobs.txt"
    path.write_text("# nothing\n")
    assert read_jobs(path, GRID) == []


@pytest.mark.parametrize(
    "line, reason",
    [
        ("1 2", r"expected 3 or 4 fields 'x y priority \[release_ms\]', found 2"),
        ("1 2 0 5 9", r"expected 3 or 4 fields .*found 5"),
        ("a 2 0", r"x is not an integer: 'a'"),
        ("1 2.5 0", r"y is not an integer: '2.5'"),
        ("1 2 high", r"priority is not an integer: 'high'"),
        ("1 2 0 soon", r"release_ms is not a non-negative number: 'soon'"),
        ("1 2 0 -3", r"release_ms is not a non-negative number: '-3'"),
        ("1 2 0 nan", r"release_ms is not a non-negative number: 'nan'"),
        ("4 0 0", r"job 1 at \(x=4, y=0\) is off the map \(width 4, height 3\)"),
        ("0 3 0", r"job 1 at \(x=0, y=3\) is off the map"),
        ("-1 0 0", r"job 1 at \(x=-1, y=0\) is off the map"),
        ("1 1 0", r"job 1: cell 5 \(x=1, y=1\) is on an obstacle"),
        ("1 2 99999999999", r"job 1: priority 99999999999 does not fit int32"),
    ],
)
def test_bad_line_names_path_and_line(tmp_path: Path, line: str, reason: str) -> None:
    path = tmp_path / "jobs.txt"
    path.write_text(f"# header\n0 0 0\n\n{line}\n2 2 0\n")
    with pytest.raises(MapFormatError, match=rf"^{path}:4: {reason}") as e:
        read_jobs(path, GRID)
    assert (e.value.path, e.value.line) == (str(path), 4)
