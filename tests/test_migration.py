"""Where migrating robots go (dirac/protocol/migration.py)."""
import numpy as np

from dirac.protocol.migration import migration_targets
from dirac.world.grid import Grid
from dirac.world.zones import ZoneLayout


def test_nearest_idle_robots_go_to_the_nearest_core_cells():
    free = np.ones((4, 8), dtype=bool)
    free[1, 4] = False  # an obstacle at the border of zone 1
    grid = Grid(free)
    layout = ZoneLayout(4, 8, 1, 2, 1)  # zone 1: columns 4-7
    idle = {5: grid.cell(1, 3), 6: grid.cell(0, 1), 7: grid.cell(3, 0), 8: grid.cell(2, 6)}
    # robot 8 is already in zone 1's core: not sent; robot 5 (2 steps, around the
    # obstacle) before robot 6 (3 steps)
    assert migration_targets(grid, layout, 1, idle, 2) == [(5, grid.cell(0, 4)), (6, grid.cell(0, 4))]
    assert migration_targets(grid, layout, 1, idle, 0) == []
    assert [r for r, _ in migration_targets(grid, layout, 1, idle, 9)] == [5, 6, 7]
