"""sim_backend.body.FreeBody: a kinematic robot at a set speed."""

import pytest

from hal.frame import CellFrame
from sim_backend.body import FreeBody

F = CellFrame(4, 4, cell_size=0.5)


def test_move_takes_cell_over_speed():
    b = FreeBody(1, 5, F, speed=0.25)  # 0.5 m at 0.25 m/s: 2 s
    b.command(0, 6, now=1000.0)
    assert b.poll(2999.0) == [] and b.pose() == 5
    assert b.xy(2000.0) == (0.75 + 0.25, 0.75)  # half-way
    [r] = b.poll(3000.0)
    assert (r.tick, r.cell, r.ok) == (0, 6, True) and b.pose() == 6 and b.moves == 1


def test_wait_refusals_and_busy():
    free = [True] * 16
    free[7] = False
    b = FreeBody(1, 5, F, free, speed=1.0)
    b.command(0, 5, 0.0)
    b.command(1, 7, 0.0)  # not a neighbour
    b.command(2, 4, 0.0)
    b.command(3, 6, 0.0)  # busy
    got = b.poll(0.0)
    assert [(r.tick, r.ok, r.reason.split(":")[0]) for r in got] == [(0, True, ""), (1, False, "refused"),
                                                                    (3, False, "refused")]
    assert b.poll(500.0)[0].cell == 4
    b2 = FreeBody(2, 6, F, free)
    b2.command(0, 7, 0.0)  # an obstacle
    assert b2.poll(0.0)[0].reason.startswith("refused")


def test_a_start_off_the_map_or_on_an_obstacle_is_refused():
    free = [True] * 16
    free[7] = False
    with pytest.raises(ValueError, match="start cell 16 is off the map"):
        FreeBody(1, 16, F)
    with pytest.raises(ValueError, match="start cell 7 is an obstacle"):
        FreeBody(1, 7, F, free)
