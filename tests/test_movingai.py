"""MovingAI .map / .scen readers and the .map writer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dirac.world.errors import MapFormatError
from dirac.world.grid import Grid
from dirac.world.movingai import ScenEntry, format_map, parse_map, parse_scen, read_map, read_scen, write_map

LOCAL = Path(__file__).resolve().parent / "data" / "mapf"
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "mapf"
needs_shared = pytest.mark.skipif(not SHARED.is_dir(), reason=f"shared MAPF data not found at {SHARED}")

SMALL_MAP = "type octile\nheight 3\nwidth 4\nmap\n....\n.@..\n....\n"  # (x=1, y=1) blocked


def small_grid() -> Grid:
    return parse_map(SMALL_MAP, name="small")


def scen_line(sx: int, sy: int, gx: int, gy: int, w: int = 4, h: int = 3, length: str = "2.5") -> str:
    return f"0\tsmall.map\t{w}\t{h}\t{sx}\t{sy}\t{gx}\t{gy}\t{length}"


def assert_error(excinfo: pytest.ExceptionInfo[MapFormatError], path: Path, line: int | None, fragment: str) -> None:
    err = excinfo.value
    assert err.path == str(path)
    assert err.line == line
    assert fragment in err.reason
    prefix = f"{path}: " if line is None else f"{path}:{line}: "
    assert str(err) == prefix + err.reason


# --- good maps ---------------------------------------------------------------


def test_local_random_32_32_10() -> None:
    grid = read_map(LOCAL / "random-32-32-10.map")
    assert (grid.height, grid.width, grid.name) == (32, 32, "random-32-32-10")
    assert int(grid.free.sum()) == 922
    assert grid.is_free(0) and not grid.is_free(7)  # first row starts '.......@'


def test_all_map_characters() -> None:
    grid = parse_map("type octile\nheight 1\nwidth 8\nmap\n.GSE@OTW\n")
    assert grid.free.tolist() == [[True] * 4 + [False] * 4]


@pytest.mark.parametrize(
    "text",
    [
        SMALL_MAP,
        SMALL_MAP.rstrip("\n"),
        SMALL_MAP.replace("\n", "\r\n"),
        SMALL_MAP.replace("width 4", "width  4 "),  # header whitespace
    ],
    ids=["newline", "no-final-newline", "crlf", "header-spaces"],
)
def test_tolerated_layouts(text: str) -> None:
    assert np.array_equal(parse_map(text).free, small_grid().free)


def test_parse_map_names() -> None:
    assert parse_map(SMALL_MAP).name == ""
    assert parse_map(SMALL_MAP, "dir/foo.map").name == "foo"
    assert parse_map(SMALL_MAP, "dir/foo.map", name="bar").name == "bar"


def test_format_map_exact() -> None:
    assert format_map(small_grid()) == SMALL_MAP


def test_write_read_round_trip(tmp_path: Path) -> None:
    grid = read_map(LOCAL / "random-32-32-10.map")
    out = tmp_path / "copy.map"
    write_map(grid, out)
    assert out.read_bytes() == (LOCAL / "random-32-32-10.map").read_bytes()  # only '.' and '@' in it
    again = read_map(out)
    assert again.name == "copy" and np.array_equal(again.free, grid.free)


@settings(max_examples=200, deadline=None)
@given(arrays(np.bool_, st.tuples(st.integers(1, 12), st.integers(1, 12))))
def test_random_grids_round_trip(free: np.ndarray) -> None:
    text = format_map(Grid(free))
    assert np.array_equal(parse_map(text).free, free)
    assert format_map(parse_map(text)) == text


# --- bad maps ----------------------------------------------------------------

HEAD = "type octile\nheight 2\nwidth 3\nmap\n"
BAD_MAPS = [
    ("empty", "", None, "empty file"),
    ("wrong-type", "type octal\nheight 2\nwidth 3\nmap\n...\n...\n", 1, "unsupported map type 'octal'"),
    ("no-type", "height 2\nwidth 3\nmap\n...\n...\n", 1, "expected header 'type octile', found 'height 2'"),
    ("only-type", "type octile\n", 2, "expected header 'height H', found end of file"),
    ("height-word", "type octile\nheight two\nwidth 3\nmap\n...\n...\n", 2, "height is not an integer: 'two'"),
    ("width-float", "type octile\nheight 2\nwidth 3.5\nmap\n...\n...\n", 3, "width is not an integer: '3.5'"),
    ("height-zero", "type octile\nheight 0\nwidth 3\nmap\n", 2, "height must be positive, got 0"),
    ("swapped", "type octile\nwidth 3\nheight 2\nmap\n...\n...\n", 2, "expected header 'height H', found 'width 3'"),
    ("no-map-line", "type octile\nheight 2\nwidth 3\n...\n...\n", 4, "expected header 'map', found '...'"),
    ("header-only", "type octile\nheight 2\nwidth 3\n", 4, "expected header 'map', found end of file"),
    ("too-few-rows", HEAD + "...\n", 6, "expected 2 rows (height 2), found 1"),
    ("too-many-rows", HEAD + "...\n...\n...\n", 7, "unexpected line after the last of 2 rows"),
    ("blank-line-after", HEAD + "...\n...\n\n", 7, "unexpected line after the last of 2 rows"),
    ("short-row", HEAD + "...\n..\n", 6, "row 1 has 2 characters, expected 3"),
    ("long-row", HEAD + "....\n...\n", 5, "row 0 has 4 characters, expected 3"),
    ("unknown-char", HEAD + "...\n.x.\n", 6, "unknown map character 'x' at column 1"),
    ("lowercase-e", HEAD + "..e\n...\n", 5, "unknown map character 'e' at column 2"),
    ("lone-cr", HEAD + ".\r.\n...\n", 5, "unknown map character '\\r' at column 1"),
]


@pytest.mark.parametrize(("name", "text", "line", "fragment"), BAD_MAPS, ids=[c[0] for c in BAD_MAPS])
def test_bad_map(tmp_path: Path, name: str, text: str, line: int | None, fragment: str) -> None:
    path = tmp_path / f"{name}.map"
    path.write_bytes(text.encode())
    with pytest.raises(MapFormatError) as excinfo:
        read_map(path)
    assert_error(excinfo, path, line, fragment)


def test_undecodable_byte_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "latin1.map"
    path.write_bytes(HEAD.encode() + b"...\n.\xff.\n")
    with pytest.raises(MapFormatError) as excinfo:
        read_map(path)
    assert_error(excinfo, path, 6, "unknown map character '\ufffd' at column 1")


def test_map_error_is_value_error() -> None:
    with pytest.raises(ValueError, match=r"^<string>: empty file$"):
        parse_map("")


# --- good scenarios -----------------------------------------------------------


def test_local_scen_head() -> None:
    grid = read_map(LOCAL / "random-32-32-10.map")
    entries = read_scen(LOCAL / "random-32-32-10-random-1-head20.scen", grid)
    assert len(entries) == 20
    # first line: 3  random-32-32-10.map  32 32  11 6  7 18  13.65685425
    assert entries[0] == ScenEntry(3, "random-32-32-10.map", 32, 32, 6 * 32 + 11, 18 * 32 + 7, 13.65685425)
    assert read_scen(LOCAL / "random-32-32-10-random-1-head20.scen", grid, n=5) == entries[:5]
    assert read_scen(LOCAL / "random-32-32-10-random-1-head20.scen", n=0) == []


def test_scen_without_grid_skips_obstacle_check() -> None:
    text = "version 1\n" + scen_line(1, 1, 0, 0) + "\n"
    assert parse_scen(text)[0].start == 1 * 4 + 1


def test_scen_tolerates_crlf_and_version_1_0() -> None:
    text = "version 1.0\r\n" + scen_line(0, 0, 3, 2) + "\r\n"
    assert parse_scen(text, grid=small_grid()) == [ScenEntry(0, "small.map", 4, 3, 0, 11, 2.5)]


def test_scen_negative_n() -> None:
    with pytest.raises(ValueError, match="non-negative"):
        parse_scen("version 1\n", n=-1)


# --- bad scenarios ------------------------------------------------------------

GOOD = scen_line(0, 0, 3, 2)
BAD_SCENS = [
    ("empty", "", None, "empty file"),
    ("bad-version", "version 2\n" + GOOD, 1, "expected 'version 1', found 'version 2'"),
    ("no-version", GOOD + "\n" + GOOD, 1, "expected 'version 1'"),
    ("eight-fields", f"version 1\n{GOOD}\n{GOOD.rsplit(chr(9), 1)[0]}\n", 3, "expected 9 tab-separated fields, found 8"),
    ("spaces", "version 1\n" + GOOD.replace("\t", " "), 2, "expected 9 tab-separated fields, found 1"),
    ("blank-line", f"version 1\n\n{GOOD}\n", 2, "expected 9 tab-separated fields, found 1"),
    ("x-not-int", "version 1\n" + scen_line(0, 0, 3, 2).replace("\t0\t0\t", "\ta\t0\t"), 2, "start x is not an integer: 'a'"),
    ("width-not-int", "version 1\n" + GOOD.replace("\t4\t3\t", "\tfour\t3\t"), 2, "map width is not an integer: 'four'"),
    ("length-not-number", "version 1\n" + scen_line(0, 0, 3, 2, length="long"), 2, "optimal length is not a non-negative number: 'long'"),
    ("length-nan", "version 1\n" + scen_line(0, 0, 3, 2, length="nan"), 2, "optimal length is not a non-negative number"),
    ("start-off-map", f"version 1\n{GOOD}\n{scen_line(4, 0, 3, 2)}\n", 3, "start (x=4, y=0) is off the map (width 4, height 3)"),
    ("goal-negative", "version 1\n" + scen_line(0, 0, 3, -1), 2, "goal (x=3, y=-1) is off the map"),
    ("start-on-obstacle", "version 1\n" + scen_line(1, 1, 3, 2), 2, "start (x=1, y=1) is on an obstacle"),
    ("goal-on-obstacle", f"version 1\n{GOOD}\n{GOOD}\n{scen_line(0, 0, 1, 1)}\n", 4, "goal (x=1, y=1) is on an obstacle"),
    ("size-mismatch", "version 1\n" + scen_line(0, 0, 3, 2, w=5), 2, "does not match the grid's width 4, height 3"),
    ("mixed-sizes", f"version 1\n{GOOD}\n{scen_line(0, 0, 3, 2, h=4)}\n", 3, "differs from line 2's width 4, height 3"),
]


@pytest.mark.parametrize(("name", "text", "line", "fragment"), BAD_SCENS, ids=[c[0] for c in BAD_SCENS])
def test_bad_scen(tmp_path: Path, name: str, text: str, line: int | None, fragment: str) -> None:
    path = tmp_path / f"{name}.scen"
    path.write_text(text)
    with pytest.raises(MapFormatError) as excinfo:
        read_scen(path, small_grid())
    assert_error(excinfo, path, line, fragment)


def test_scen_fewer_than_n(tmp_path: Path) -> None:
    path = tmp_path / "short.scen"
    path.write_text(f"version 1\n{GOOD}\n{GOOD}\n")
    with pytest.raises(MapFormatError) as excinfo:
        read_scen(path, small_grid(), n=3)
    assert_error(excinfo, path, None, "expected at least 3 entries, found 2")


def test_scen_lines_past_n_are_not_read() -> None:
    text = f"version 1\n{GOOD}\nnot a scen line\n"
    assert len(parse_scen(text, grid=small_grid(), n=1)) == 1


# --- the shared benchmark data -------------------------------------------------

# (file, width, height, passable) as listed in shared/data/mapf/README.md
MOVINGAI_MAPS = [
    ("random-32-32-10.map", 32, 32, 922),
    ("random-32-32-20.map", 32, 32, 819),
    ("empty-32-32.map", 32, 32, 1024),
    ("warehouse-10-20-10-2-1.map", 161, 63, 5699),
    ("warehouse-10-20-10-2-2.map", 170, 84, 9776),
    ("warehouse-20-40-10-2-1.map", 321, 123, 22599),
    ("warehouse-20-40-10-2-2.map", 340, 164, 38756),
]


@needs_shared
@pytest.mark.parametrize(("name", "width", "height", "passable"), MOVINGAI_MAPS)
def test_shared_movingai_maps(name: str, width: int, height: int, passable: int) -> None:
    grid = read_map(SHARED / "movingai" / "maps" / name)
    assert (grid.width, grid.height, int(grid.free.sum())) == (width, height, passable)


@needs_shared
def test_local_copy_matches_shared() -> None:
    name = "random-32-32-10.map"
    assert (LOCAL / name).read_bytes() == (SHARED / "movingai" / "maps" / name).read_bytes()


@needs_shared
def test_lorr_warehouse_large_map_counts_e_and_s_as_free() -> None:
    path = SHARED / "lorr" / "2024-main-round" / "warehouse.domain" / "maps" / "warehouse_large.map"
    grid = read_map(path)
    assert (grid.width, grid.height, int(grid.free.sum())) == (500, 140, 38586)
    rows = path.read_text().splitlines()[4:]
    chars = np.array([list(r) for r in rows])
    assert int((chars == "E").sum()) == 352
    assert grid.free[chars == "E"].all() and grid.free[chars == "S"].all()
    assert not grid.free[chars == "@"].any()


@needs_shared
def test_shared_first_scen_line() -> None:
    grid = read_map(SHARED / "movingai" / "maps" / "random-32-32-10.map")
    entries = read_scen(SHARED / "movingai" / "scen-random" / "random-32-32-10-random-1.scen", grid)
    assert len(entries) == 461
    assert (entries[0].start, entries[0].goal) == (203, 583)  # (x=11, y=6) -> (x=7, y=18)
    assert entries[:20] == read_scen(LOCAL / "random-32-32-10-random-1-head20.scen", grid)


@needs_shared
def test_shared_10000_agent_scen() -> None:
    grid = read_map(SHARED / "movingai" / "maps" / "warehouse-20-40-10-2-2.map")
    path = SHARED / "movingai" / "scen-warehouse" / "warehouse-20-40-10-2-2-10000agents-1.scen"
    entries = read_scen(path, grid, n=10000)
    assert len(entries) == 10000
    first = entries[0]
    assert first.map_name == "/home/ubuntu/MAPF-instances/warehouse-20-40-10-2-2.map"
    assert (first.start, first.goal) == (121 * 340 + 176, 54 * 340 + 79)
    assert all(e.optimal_length == 0 for e in entries)  # this file leaves the column at 0
    assert len({e.start for e in entries}) == 10000 and len({e.goal for e in entries}) == 10000


@needs_shared
def test_every_shared_scen_fits_its_map() -> None:
    maps: dict[str, Grid] = {}
    scens = sorted((SHARED / "movingai").glob("scen-*/*.scen"))
    assert len(scens) == 136
    for scen in scens:
        stem = scen.read_text().split("\n")[1].split("\t")[1].rsplit("/", 1)[-1].removesuffix(".map")
        if stem not in maps:
            maps[stem] = read_map(SHARED / "movingai" / "maps" / f"{stem}.map")
        entries = read_scen(scen, maps[stem])
        assert entries and all(e.map_name.endswith(f"{stem}.map") for e in entries)


def test_map_error_pickles() -> None:
    # Errors cross process boundaries (one process per robot, launcher).
    import pickle

    err = pickle.loads(pickle.dumps(MapFormatError(Path("a.map"), 3, "bad")))
    assert (err.path, err.line, err.reason, str(err)) == ("a.map", 3, "bad", "a.map:3: bad")
