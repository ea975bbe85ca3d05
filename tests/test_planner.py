"""The resolver as zone members run it (dirac/protocol/planner.py): grants
from a snapshot, cached per (zone, tick, digest), and detours round the
cells of dead robots."""
import numpy as np

from dirac.planning.state import RobotState
from dirac.protocol import snapshot as snap
from dirac.protocol.agent_state import to_message
from dirac.protocol.planner import DETOUR_AFTER, ZonePlanner
from dirac.protocol.snapshot import Blocked
from dirac.world.grid import Grid
from dirac.world.zones import ZoneLayout

GRID = Grid(np.ones((3, 7), dtype=bool))
LAYOUT = ZoneLayout(3, 7, 1, 1, 1)


def zone_snapshot(stuck, blocked=((9, 3),)):
    """Robot 1 at (1, 1) on its way to (1, 5); robot 9 died at (1, 3)."""
    s = to_message(RobotState(1, GRID.cell(1, 1), GRID.cell(1, 5), stuck=stuck), 0, 4, 1, GRID.cell(1, 1), (0,))
    return snap.build(0, 1, 1, 4, [s], [], [], [Blocked(r, GRID.cell(1, c)) for r, c in blocked], [], [])


def test_a_robot_stuck_behind_a_dead_one_is_routed_round_it():
    p = ZonePlanner(GRID, LAYOUT)
    route = p.grants(zone_snapshot(DETOUR_AFTER)).routes[1]
    field = p.fields(GRID.cell(1, 5))
    assert route[0] == GRID.cell(1, 1)  # from where it stands
    assert all(b in GRID.neighbors(a) for a, b in zip(route, route[1:]))
    assert GRID.cell(1, 3) not in route
    assert field[route[-1]] < field[route[0]] and all(field[c] >= field[route[0]] for c in route[1:-1])


def test_no_detour_before_it_is_stuck_or_without_a_blocked_cell():
    p = ZonePlanner(GRID, LAYOUT)
    assert 1 not in p.grants(zone_snapshot(DETOUR_AFTER - 1)).routes
    assert 1 not in p.grants(zone_snapshot(DETOUR_AFTER, blocked=())).routes


def test_a_walled_in_robot_gets_no_route():
    p = ZonePlanner(GRID, LAYOUT)
    column = frozenset(GRID.cell(r, 3) for r in range(3))  # dead robots across the whole map
    assert p._path_round(GRID.cell(1, 1), GRID.cell(1, 5), column) == ()


def test_grants_are_cached_per_snapshot_and_tick():
    p = ZonePlanner(GRID, LAYOUT, cache=4)
    s = zone_snapshot(0)
    assert p.grants(s) is p.grants(s) and p.resolved == 1
