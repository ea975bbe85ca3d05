"""ZoneLayout: cores, owners, overlap bands, memberships, neighbours; parse_zones."""

from __future__ import annotations

import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dirac.world.zones import ZoneLayout, parse_zones


@st.composite
def layouts(draw: st.DrawFn) -> ZoneLayout:
    height = draw(st.integers(1, 30))
    width = draw(st.integers(1, 30))
    rows = draw(st.integers(1, min(height, 5)))
    cols = draw(st.integers(1, min(width, 5)))
    overlap = draw(st.integers(1, 3))
    return ZoneLayout(height, width, rows, cols, overlap)


def band_holds(layout: ZoneLayout, zone: int, row: int, col: int) -> bool:
    """Core widened by overlap on every side, clipped to the map: computed here."""
    z, ov = layout.zones[zone], layout.overlap
    r0, r1 = max(0, z.row0 - ov), min(layout.height - 1, z.row1 + ov)
    c0, c1 = max(0, z.col0 - ov), min(layout.width - 1, z.col1 + ov)
    return r0 <= row <= r1 and c0 <= col <= c1


def cells(layout: ZoneLayout):
    for row in range(layout.height):
        for col in range(layout.width):
            yield row * layout.width + col, row, col


def test_30x30_with_3x3_zones_has_the_papers_cores() -> None:
    layout = ZoneLayout(30, 30, 3, 3, overlap=1)
    spans = [(0, 9), (10, 19), (20, 29)]
    assert len(layout) == 9
    assert [(z.id, (z.row0, z.row1), (z.col0, z.col1)) for z in layout.zones] == [
        (i * 3 + j, spans[i], spans[j]) for i in range(3) for j in range(3)
    ]


def test_zone_4_is_the_centre_with_centroid_14_5() -> None:
    layout = ZoneLayout(30, 30, 3, 3)
    centre = layout.zones[4]
    assert (centre.row0, centre.row1, centre.col0, centre.col1) == (10, 19, 10, 19)
    assert centre.centroid == (14.5, 14.5)
    assert layout.owner(15 * 30 + 15) == 4


def test_centroid_is_column_row_order() -> None:
    z = ZoneLayout(30, 30, 3, 3).zones[1]  # rows 0..9, columns 10..19
    assert z.centroid == (14.5, 4.5)


def test_uneven_split_puts_the_remainder_in_the_last_strip() -> None:
    layout = ZoneLayout(10, 7, 3, 2)
    assert [(z.row0, z.row1) for z in layout.zones[::2]] == [(0, 2), (3, 5), (6, 9)]
    assert [(z.col0, z.col1) for z in layout.zones[:2]] == [(0, 2), (3, 6)]


def test_centroid_dist4_is_exact() -> None:
    layout = ZoneLayout(30, 30, 3, 3)
    centre, corner = layout.zones[4], layout.zones[0]
    assert centre.centroid_dist4(14, 14) == 2  # (0.5^2 + 0.5^2) * 4
    assert centre.centroid_dist4(10, 10) == 2 * 81
    assert centre.centroid_dist4(14, 20) == 1 + 11 * 11
    assert corner.centroid_dist4(0, 0) == 162
    assert corner.centroid_dist4(4, 5) == 1 + 1


@given(st.integers(0, 29), st.integers(0, 29), st.integers(0, 8))
def test_centroid_dist4_is_four_times_squared_euclidean(row: int, col: int, zone: int) -> None:
    z = ZoneLayout(30, 30, 3, 3).zones[zone]
    x, y = z.centroid
    assert z.centroid_dist4(row, col) == 4 * ((col - x) ** 2 + (row - y) ** 2)


def test_exact_memberships_on_the_30x30_map() -> None:
    one = ZoneLayout(30, 30, 3, 3, overlap=1)
    assert one.memberships(0) == (0,)
    assert one.memberships(15 * 30 + 15) == (4,)
    assert one.memberships(9 * 30 + 9) == (0, 1, 3, 4)
    assert one.memberships(10 * 30 + 15) == (1, 4)
    assert one.memberships(8 * 30 + 15) == (1,)
    two = ZoneLayout(30, 30, 3, 3, overlap=2)
    assert two.memberships(8 * 30 + 15) == (1, 4)
    assert two.memberships(7 * 30 + 15) == (1,)


def test_exact_neighbours_on_the_30x30_map() -> None:
    layout = ZoneLayout(30, 30, 3, 3)
    assert layout.neighbours(4) == (0, 1, 2, 3, 5, 6, 7, 8)
    assert layout.neighbours(0) == (1, 3, 4)
    assert layout.neighbours(1) == (0, 2, 3, 4, 5)


def test_band_is_clipped_to_the_map() -> None:
    layout = ZoneLayout(30, 30, 3, 3, overlap=2)
    assert layout.band(0) == (0, 11, 0, 11)
    assert layout.band(4) == (8, 21, 8, 21)
    assert layout.in_band(4, 8 * 30 + 21) and not layout.in_band(4, 7 * 30 + 15)
    assert not any(layout.in_band(z, c) for z in range(len(layout)) for c in (-1, -31, 900, 10**9))  # off the map


@pytest.mark.parametrize("text, expected", [("3x3", (3, 3)), ("2X5", (2, 5)), (" 4 x 1 ", (4, 1)),
                                            ("10x12", (10, 12))])
def test_parse_zones_accepts_rxc(text: str, expected: tuple[int, int]) -> None:
    assert parse_zones(text) == expected


@pytest.mark.parametrize("text", ["", "3", "3x", "x3", "3x3x3", "axb", "3*3", "-1x3", "3,3", "1.5x2"])
def test_parse_zones_rejects_malformed_text(text: str) -> None:
    with pytest.raises(ValueError, match=re.escape(f"zones must look like RxC (e.g. 3x3), got {text!r}")):
        parse_zones(text)


@pytest.mark.parametrize("text", ["0x3", "3x0", "0x0"])
def test_parse_zones_rejects_zero_rows_or_columns(text: str) -> None:
    with pytest.raises(ValueError, match=re.escape(f"at least 1 row and 1 column, got {text!r}")):
        parse_zones(text)


@pytest.mark.parametrize("rows, cols", [(0, 3), (3, 0), (-1, 2)])
def test_layout_rejects_zero_rows_or_columns(rows: int, cols: int) -> None:
    with pytest.raises(ValueError, match=rf"at least 1 row and 1 column, got {rows}x{cols}"):
        ZoneLayout(30, 30, rows, cols)


@pytest.mark.parametrize("height, width, rows, cols", [(2, 30, 3, 3), (30, 2, 3, 3), (1, 1, 1, 2)])
def test_layout_rejects_more_zones_than_cells(height: int, width: int, rows: int, cols: int) -> None:
    with pytest.raises(ValueError, match=rf"{rows}x{cols} zones do not fit a {height}x{width} map"):
        ZoneLayout(height, width, rows, cols)


@pytest.mark.parametrize("overlap", [0, -1])
def test_layout_rejects_overlap_below_one(overlap: int) -> None:
    with pytest.raises(ValueError, match=rf"overlap must be at least 1 cell, got {overlap}"):
        ZoneLayout(30, 30, 3, 3, overlap=overlap)


@settings(deadline=None)
@given(layouts())
def test_every_cell_has_exactly_one_owner_whose_core_holds_it(layout: ZoneLayout) -> None:
    for cell, row, col in cells(layout):
        holders = [z.id for z in layout.zones if z.contains(row, col)]
        assert holders == [layout.owner(cell)]
        assert layout.home(cell) == layout.owner(cell)


@settings(deadline=None)
@given(layouts())
def test_memberships_are_the_zones_whose_band_holds_the_cell(layout: ZoneLayout) -> None:
    for cell, row, col in cells(layout):
        ms = layout.memberships(cell)
        assert ms == tuple(z for z in range(len(layout)) if band_holds(layout, z, row, col))
        assert layout.owner(cell) in ms
        assert list(ms) == sorted(set(ms))
        assert all(layout.in_band(z, cell) == (z in ms) for z in range(len(layout)))


@settings(deadline=None)
@given(layouts())
def test_every_robot_that_could_enter_a_cell_is_a_member_of_its_owner(layout: ZoneLayout) -> None:
    h, w = layout.height, layout.width
    for cell, row, col in cells(layout):
        owner = layout.owner(cell)
        for r, c in ((row, col), (row - 1, col), (row, col - 1), (row, col + 1), (row + 1, col)):
            if 0 <= r < h and 0 <= c < w:
                assert owner in layout.memberships(r * w + c), (cell, (r, c))


@settings(deadline=None)
@given(layouts())
def test_neighbours_are_symmetric_and_exactly_the_zones_sharing_a_membership(layout: ZoneLayout) -> None:
    n = len(layout)
    share = [set() for _ in range(n)]
    for cell, row, col in cells(layout):
        holders = [z for z in range(n) if band_holds(layout, z, row, col)]
        for z in holders:
            share[z].update(holders)
    for z in range(n):
        assert layout.neighbours(z) == tuple(sorted(share[z] - {z}))
        assert z not in layout.neighbours(z)
        assert all(z in layout.neighbours(y) for y in layout.neighbours(z))


@settings(deadline=None)
@given(layouts())
def test_tables_agree_with_the_methods(layout: ZoneLayout) -> None:
    size = layout.height * layout.width
    assert len(layout.owner_table) == len(layout.membership_table) == size
    assert layout.owner_table == [layout.owner(c) for c in range(size)]
    assert layout.membership_table == [layout.memberships(c) for c in range(size)]
    assert layout.neighbour_table == [layout.neighbours(z) for z in range(len(layout))]


@settings(deadline=None)
@given(layouts())
def test_zone_ids_are_row_major_and_cores_tile_the_map(layout: ZoneLayout) -> None:
    assert [z.id for z in layout.zones] == list(range(layout.rows * layout.cols))
    area = sum((z.row1 - z.row0 + 1) * (z.col1 - z.col0 + 1) for z in layout.zones)
    assert area == layout.height * layout.width
    for z in layout.zones:
        assert z.row0 <= z.row1 and z.col0 <= z.col1
