"""hal.frame: cell <-> metres, both ways, with a rotation and an origin."""

import math

import pytest

from hal.frame import CellFrame


def test_cell_centres_and_back():
    f = CellFrame(4, 3, cell_size=0.5)
    assert f.to_metres(0) == (0.25, 0.25)
    assert f.to_metres(5) == (0.75, 0.75)  # row 1, col 1
    assert f.to_metres(11) == (1.75, 1.25)
    assert [f.to_cell(*f.to_metres(c)) for c in range(12)] == list(range(12))


def test_rotation_and_origin():
    f = CellFrame(10, 10, cell_size=2.0, origin=(100.0, -50.0), yaw_deg=90.0)
    x, y = f.to_metres(0)  # map (1, 1) turned a quarter: (-1, 1), shifted
    assert (round(x, 9), round(y, 9)) == (99.0, -49.0)
    for c in (0, 9, 37, 99):
        assert f.to_cell(*f.to_metres(c)) == c
    assert f.distance(37, *f.to_metres(37)) < 1e-9
    assert math.isclose(f.distance(37, *f.to_metres(38)), 2.0)


def test_off_grid():
    f = CellFrame(3, 3)
    assert f.to_cell(-0.1, 1.0) is None and f.to_cell(3.0, 0.5) is None
    with pytest.raises(ValueError):
        f.to_metres(9)


def test_config_and_errors():
    f = CellFrame.from_config(5, 4, {"cell_size": 1.5, "origin": [1, 2], "yaw_deg": 30})
    assert (f.cell_size, f.origin, f.yaw_deg) == (1.5, (1.0, 2.0), 30.0)
    assert CellFrame.from_config(5, 4, None) == CellFrame(5, 4)
    with pytest.raises(ValueError, match="unknown keys"):
        CellFrame.from_config(5, 4, {"cellsize": 1})
    with pytest.raises(ValueError):
        CellFrame(5, 4, cell_size=0)
    with pytest.raises(ValueError):
        CellFrame(0, 4)
