"""The kinematic world (sim_backend.world): commands, timing, the following
interlock and its violations, the tick-indexed check, digest, bad input."""

from __future__ import annotations


import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dirac.world.grid import Grid
from sim_backend.validator import validate
from sim_backend.world import Feedback, TickConflict, World, tick_conflicts


def grid_of(*rows: str) -> Grid:
    """'.' free, '@' obstacle."""
    return Grid(np.array([[ch == "." for ch in row] for row in rows]))


# 3 x 4, one obstacle at cell 5 (row 1, col 1):
#   0  1  2  3
#   4  @  6  7
#   8  9 10 11
G = grid_of("....", ".@..", "....")


def reasons(fbs: list[Feedback]) -> list[tuple[int, str]]:
    return [(f.robot, f.reason) for f in fbs]


# --------------------------------------------------------------------------- #
# Construction
# --------------------------------------------------------------------------- #


def test_starts_are_validated() -> None:
    with pytest.raises(ValueError, match="obstacle"):
        World(G, {1: 5})
    with pytest.raises(ValueError, match="off the 3x4 map"):
        World(G, {1: 12})
    with pytest.raises(ValueError, match="off the 3x4 map"):
        World(G, {1: -1})
    with pytest.raises(ValueError, match="robots 1 and 2 both start on cell 3"):
        World(G, {2: 3, 1: 3})
    with pytest.raises(ValueError, match="step_ms"):
        World(G, {1: 0}, step_ms=0)
    w = World(G, {7: 0, 3: 11})
    assert w.positions == {3: 11, 7: 0}
    assert list(w.positions) == [3, 7]
    assert w.next_event_time() is None
    assert not w.busy(3) and not w.busy(7)


# --------------------------------------------------------------------------- #
# Refusals
# --------------------------------------------------------------------------- #


@pytest.mark.parametrize(
    "robot, cell, why",
    [
        (1, 5, "obstacle"),  # robot 1 on 4; its right neighbour 5 is the obstacle
        (1, 12, "off the 3x4 map"),
        (1, -4, "off the 3x4 map"),
        (1, 6, "not a 4-neighbour"),  # two columns away (4 -> 6)
        (1, 9, "not a 4-neighbour"),  # diagonal (4 -> 9)
        (2, 4, "not a 4-neighbour"),  # row wrap: 3 is the end of row 0, 4 starts row 1
        (1, 3, "not a 4-neighbour"),  # row wrap the other way: 4 -> 3
        (99, 0, "unknown robot"),
    ],
)
def test_refused_cells(robot: int, cell: int, why: str) -> None:
    w = World(G, {1: 4, 2: 3})
    before = w.positions
    w.command(0.0, robot, 1, cell)
    [f] = w.poll(0.0)
    assert not f.ok and f.reason.startswith("refused:") and why in f.reason
    assert f.robot == robot and f.tick == 1 and f.time == 0.0
    assert w.refused == 1 and w.violations == 0
    assert w.positions == before
    assert w.next_event_time() is None and w.log() == []
    if robot in before:
        assert not w.busy(robot)
        assert w.last_tick(robot) == -1  # a refusal consumes no tick
        w.command(0.0, robot, 1, before[robot])  # the same tick is still usable
        assert w.poll(0.0)[0].ok


def test_stale_and_repeated_ticks_never_move_twice() -> None:
    w = World(G, {1: 0})
    w.command(0.0, 1, 3, 1)
    assert w.poll(100.0) == [Feedback(1, 3, 1, True, "", 100.0)]
    # the same command again (a retransmission) and an older tick: refused
    w.command(100.0, 1, 3, 2)
    w.command(100.0, 1, 2, 2)
    w.command(100.0, 1, -1, 2)
    fbs = w.poll(200.0)
    assert [f.ok for f in fbs] == [False, False, False]
    assert "not after" in fbs[0].reason and "last accepted tick 3" in fbs[0].reason
    assert "negative" in fbs[2].reason
    assert w.refused == 3
    assert w.cell_of(1) == 1
    assert w.log() == [(3, 1, 0, 1)]


def test_busy_robot_refuses_a_new_command() -> None:
    w = World(G, {1: 0})
    w.command(0.0, 1, 1, 1)
    assert w.busy(1) and w.moving(1)
    w.command(50.0, 1, 2, 2)
    [f] = w.poll(50.0)
    assert f.reason.startswith("refused:") and "busy" in f.reason
    assert w.refused == 1
    assert w.poll(100.0) == [Feedback(1, 1, 1, True, "", 100.0)]
    assert w.cell_of(1) == 1 and not w.busy(1)
    w.command(100.0, 1, 2, 2)  # tick 2 was not consumed by the refusal
    assert w.poll(200.0) == [Feedback(1, 2, 2, True, "", 200.0)]


def test_non_integer_tick_and_cell_are_refused() -> None:
    w = World(G, {1: 0})
    w.command(0.0, 1, 1.5, 1)
    w.command(0.0, 1, 1, "1")
    w.command(0.0, "1", 1, 1)
    assert [f.ok for f in w.poll(0.0)] == [False, False, False]
    assert w.refused == 3 and w.cell_of(1) == 0


def test_time_cannot_go_backwards() -> None:
    w = World(G, {1: 0})
    w.command(10.0, 1, 1, 0)
    with pytest.raises(ValueError, match="backwards"):
        w.command(5.0, 1, 2, 0)


# --------------------------------------------------------------------------- #
# Waits and moves
# --------------------------------------------------------------------------- #


def test_wait_completes_at_once() -> None:
    w = World(G, {1: 6})
    w.command(42.0, 1, 1, 6)
    assert not w.busy(1)
    assert w.next_event_time() == 42.0  # unpolled feedback
    assert w.poll(42.0) == [Feedback(1, 1, 6, True, "", 42.0)]
    assert w.next_event_time() is None
    assert w.log() == [] and w.cell_of(1) == 6


def test_move_timing() -> None:
    w = World(G, {1: 0}, step_ms=100.0)
    w.command(10.0, 1, 1, 4)
    assert w.busy(1) and w.moving(1)
    assert w.cell_of(1) == 0  # stands on the old cell until it arrives
    assert w.next_event_time() == 110.0
    assert w.poll(109.9) == []
    assert w.cell_of(1) == 0
    assert w.poll(110.0) == [Feedback(1, 1, 4, True, "", 110.0)]
    assert w.cell_of(1) == 4 and not w.busy(1)
    assert w.log() == [(1, 1, 0, 4)]
    assert w.next_event_time() is None


def test_command_processes_due_events_first() -> None:
    """A command at the completion time sees the robot idle on its new cell."""
    w = World(G, {1: 0})
    w.command(0.0, 1, 1, 1)
    w.command(
        100.0, 1, 2, 2
    )  # would be refused as busy if the arrival were not processed
    assert w.refused == 0
    assert w.poll(200.0) == [
        Feedback(1, 1, 1, True, "", 100.0),
        Feedback(1, 2, 2, True, "", 200.0),
    ]


def test_poll_is_sorted_by_time_then_robot() -> None:
    w = World(G, {2: 0, 1: 3})
    w.command(0.0, 2, 1, 1)
    w.command(0.0, 1, 1, 2)
    w.command(0.0, 1, 2, 2)  # busy: refused at 0
    fbs = w.poll(1000.0)
    assert [(f.time, f.robot) for f in fbs] == [(0.0, 1), (100.0, 1), (100.0, 2)]


# --------------------------------------------------------------------------- #
# Following
# --------------------------------------------------------------------------- #


def test_follower_starts_when_occupant_starts_leaving() -> None:
    w = World(G, {1: 0, 2: 1})
    w.command(0.0, 1, 1, 1)  # into robot 2's cell: waits
    assert w.busy(1) and not w.moving(1)
    assert w.next_event_time() == 1000.0  # its timeout
    w.command(30.0, 2, 1, 2)  # robot 2 leaves for tick 1: robot 1 starts now
    assert w.moving(1) and w.moving(2)
    assert w.poll(1000.0) == [
        Feedback(1, 1, 1, True, "", 130.0),
        Feedback(2, 1, 2, True, "", 130.0),
    ]
    assert w.positions == {1: 1, 2: 2}
    assert w.violations == 0 and w.tick_conflicts() == []


def test_follower_into_a_cell_being_left_starts_at_once() -> None:
    w = World(G, {1: 0, 2: 1})
    w.command(0.0, 2, 4, 2)
    w.command(40.0, 1, 4, 1)
    assert w.moving(1)
    fbs = w.poll(1000.0)
    assert [(f.robot, f.time, f.ok) for f in fbs] == [
        (2, 100.0, True),
        (1, 140.0, True),
    ]


def test_conga_line_starts_together() -> None:
    # robots 1..4 on cells 0..3 of the top row; all move right... except the
    # head (robot 4 on 3) moves down into 7.  Commands arrive tail first.
    w = World(G, {1: 0, 2: 1, 3: 2, 4: 3})
    w.command(0.0, 1, 1, 1)
    w.command(5.0, 2, 1, 2)
    w.command(10.0, 3, 1, 3)
    assert not any(w.moving(r) for r in (1, 2, 3))
    w.command(20.0, 4, 1, 7)  # the head leaves: the whole line starts at 20
    assert all(w.moving(r) for r in (1, 2, 3, 4))
    fbs = w.poll(500.0)
    assert [(f.robot, f.time, f.cell, f.ok) for f in fbs] == [
        (1, 120.0, 1, True),
        (2, 120.0, 2, True),
        (3, 120.0, 3, True),
        (4, 120.0, 7, True),
    ]
    assert w.violations == 0 and w.tick_conflicts() == []
    assert w.log() == [(1, 1, 0, 1), (1, 2, 1, 2), (1, 3, 2, 3), (1, 4, 3, 7)]


def test_follower_into_occupant_that_waits_is_a_violation() -> None:
    w = World(G, {1: 0, 2: 1})
    w.command(0.0, 1, 1, 1)
    w.command(10.0, 2, 1, 1)  # the occupant waits at the same tick
    fbs = w.poll(10.0)
    assert reasons(fbs) == [(1, "occupant stayed"), (2, "")]
    assert fbs[0] == Feedback(1, 1, 0, False, "occupant stayed", 10.0)
    assert w.violations == 1
    [v] = w.violation_log
    assert (v.time, v.robot, v.tick, v.kind) == (10.0, 1, 1, "occupant stayed")
    assert "robot 2 waited in cell 1" in v.detail
    assert w.positions == {1: 0, 2: 1}
    assert w.next_event_time() is None  # the timeout is gone with the command
    assert w.collisions() == 1


def test_follower_after_occupant_waited_is_a_violation_at_once() -> None:
    w = World(G, {1: 0, 2: 1})
    w.command(0.0, 2, 1, 1)
    w.command(10.0, 1, 1, 1)
    assert reasons(w.poll(10.0)) == [(2, ""), (1, "occupant stayed")]
    assert w.violations == 1


def test_follower_into_occupant_that_skipped_the_tick_is_blocked() -> None:
    w = World(G, {1: 0, 2: 1})
    w.command(0.0, 1, 1, 1)
    w.command(10.0, 2, 2, 2)  # robot 2 skips tick 1 (it waited through it in cell 1)
    fbs = w.poll(10.0)
    assert fbs == [Feedback(1, 1, 0, False, "blocked", 10.0)]
    assert w.violations == 0 and w.refused == 0
    assert w.poll(110.0) == [Feedback(2, 2, 2, True, "", 110.0)]
    # and the other order: the occupant is already at a later tick
    w2 = World(G, {1: 0, 2: 1})
    w2.command(0.0, 2, 5, 1)
    w2.command(0.0, 1, 3, 1)
    assert reasons(w2.poll(0.0)) == [(1, "blocked"), (2, "")]
    assert w2.violations == 0


def test_follower_times_out_when_nothing_happens() -> None:
    w = World(G, {1: 0, 2: 1}, follow_timeout_ms=500.0)
    w.command(100.0, 1, 1, 1)
    assert w.poll(599.9) == []
    assert w.next_event_time() == 600.0
    assert w.follow_timeouts == 0
    assert w.poll(600.0) == [Feedback(1, 1, 0, False, "timeout", 600.0)]
    assert w.violations == 0 and not w.busy(1) and w.follow_timeouts == 1
    # the occupant leaving later changes nothing, and tick 1 cannot be retried
    w.command(700.0, 2, 1, 2)
    w.command(700.0, 1, 1, 1)
    fbs = w.poll(10_000.0)
    assert [(f.robot, f.ok, f.time) for f in fbs] == [(1, False, 700.0), (2, True, 800.0)]
    assert fbs[0].reason.startswith("refused:") and "not after" in fbs[0].reason
    assert w.positions == {1: 0, 2: 2}


def test_leader_timeout_cascades_as_blocked() -> None:
    """Robot 2 waits on robot 3, who never answers; robot 1 follows robot 2.
    When robot 2 times out, robot 1 fails at once as "blocked" (before its own
    timeout), and neither is a violation."""
    w = World(G, {1: 0, 2: 1, 3: 2}, follow_timeout_ms=300.0)
    w.command(0.0, 2, 1, 2)  # times out at 300
    w.command(100.0, 1, 1, 1)  # would time out at 400
    assert w.poll(1000.0) == [  # sorted by (time, robot)
        Feedback(1, 1, 0, False, "blocked", 300.0),
        Feedback(2, 1, 1, False, "timeout", 300.0),
    ]
    assert w.violations == 0 and w.follow_timeouts == 1  # (robot 1's failure is robot 2's, not the clock's)
    assert w.positions == {1: 0, 2: 1, 3: 2}


def test_follow_an_earlier_tick_then_a_later_one() -> None:
    """Robot 1 wants cell 1 at tick 3; robot 2 stands there, commanded only up
    to tick 0: robot 1 waits; robot 2 leaving at tick 2 (earlier) lets it in."""
    w = World(G, {1: 0, 2: 1})
    w.command(0.0, 2, 0, 1)
    w.command(0.0, 1, 3, 1)
    assert w.busy(1) and not w.moving(1)
    w.command(50.0, 2, 2, 2)
    assert w.moving(1)
    assert [f.ok for f in w.poll(1000.0)] == [True, True, True]
    assert w.tick_conflicts() == []


def test_two_robots_into_one_empty_cell() -> None:
    w = World(G, {1: 0, 2: 2})
    w.command(0.0, 1, 1, 1)  # starts at once
    w.command(10.0, 2, 1, 1)  # the cell is being entered at the same tick
    assert w.moving(1) and not w.busy(2)
    fbs = w.poll(1000.0)
    assert fbs == [
        Feedback(2, 1, 2, False, "occupant stayed", 10.0),
        Feedback(1, 1, 1, True, "", 100.0),
    ]
    assert w.violations == 1
    assert "robot 1 also enters cell 1 at tick 1" in w.violation_log[0].detail
    assert w.tick_conflicts() == []


def test_two_followers_into_one_cell() -> None:
    """Two robots wait to follow the same occupant at the same tick: the
    second is a violation at once; the first follows normally."""
    g = grid_of("....", "....")
    w = World(g, {1: 0, 2: 1, 3: 2})
    w.command(0.0, 1, 1, 1)
    w.command(0.0, 3, 1, 1)
    assert reasons(w.poll(0.0)) == [(3, "occupant stayed")]
    assert w.violations == 1
    w.command(10.0, 2, 1, 5)
    assert reasons(w.poll(1000.0)) == [(1, ""), (2, "")]
    assert w.positions == {1: 1, 2: 5, 3: 2}


def test_entering_a_cell_a_robot_entered_at_a_later_tick_is_blocked() -> None:
    w = World(G, {1: 0, 2: 2})
    w.command(0.0, 2, 5, 1)  # fast robot: tick 5 into cell 1
    w.command(10.0, 1, 4, 1)  # slow robot: tick 4 into cell 1
    assert reasons(w.poll(10.0)) == [(1, "blocked")]
    assert w.violations == 0


def test_entering_after_a_fast_robot_left_at_a_later_tick_is_blocked() -> None:
    """Robot 2 (fast) left cell 1 at tick 2 and is gone; robot 1 (slow) then
    asks for cell 1 at tick 1.  Physically the cell is empty, but in tick terms
    robot 2 still stood there at tick 1: blocked, so the tick-indexed log stays
    clean.  At tick 2 it may enter."""
    w = World(G, {1: 0, 2: 1})
    w.command(0.0, 2, 2, 2)
    w.poll(100.0)
    w.command(200.0, 1, 1, 1)
    assert reasons(w.poll(200.0)) == [(1, "blocked")]
    assert w.violations == 0
    w.command(300.0, 1, 2, 1)
    assert w.poll(400.0) == [Feedback(1, 2, 1, True, "", 400.0)]
    assert w.tick_conflicts() == []


def test_swap_is_a_violation() -> None:
    w = World(G, {1: 0, 2: 1})
    w.command(0.0, 1, 1, 1)
    w.command(20.0, 2, 1, 0)
    fbs = w.poll(20.0)
    assert fbs == [
        Feedback(1, 1, 0, False, "swap", 20.0),
        Feedback(2, 1, 1, False, "swap", 20.0),
    ]
    assert w.violations == 1
    [v] = w.violation_log
    assert (v.robot, v.tick, v.kind) == (2, 1, "swap")
    assert w.positions == {1: 0, 2: 1}
    assert not w.busy(1) and not w.busy(2)
    assert w.next_event_time() is None


def test_exchange_at_different_ticks_is_not_a_swap() -> None:
    """Robot 2 wants cell 0 at tick 1, robot 1 wants cell 1 at tick 2: robot 1
    stands in cell 0 at tick 1, so robot 2 is blocked -- no violation."""
    w = World(G, {1: 0, 2: 1})
    w.command(0.0, 2, 1, 0)
    w.command(0.0, 1, 2, 1)
    assert reasons(w.poll(0.0)) == [(2, "blocked")]
    assert w.violations == 0
    assert w.busy(1)  # robot 1 still waits for robot 2's next command


def test_ring_of_4_is_a_violation() -> None:
    # 2x2 block 0 1 / 4 5 is not free (5 is an obstacle); use 2 3 / 6 7
    w = World(G, {1: 2, 2: 3, 3: 7, 4: 6})
    w.command(0.0, 1, 1, 3)  # clockwise
    w.command(0.0, 2, 1, 7)
    w.command(0.0, 3, 1, 6)
    assert w.violations == 0 and all(w.busy(r) for r in (1, 2, 3))
    w.command(5.0, 4, 1, 2)  # closes the ring
    fbs = w.poll(5.0)
    assert fbs == [
        Feedback(r, 1, c, False, "ring", 5.0)
        for r, c in ((1, 2), (2, 3), (3, 7), (4, 6))
    ]
    assert w.violations == 1
    [v] = w.violation_log
    assert (v.robot, v.kind) == (4, "ring") and "[4, 1, 2, 3]" in v.detail
    assert w.positions == {1: 2, 2: 3, 3: 7, 4: 6}
    assert w.next_event_time() is None


def test_ring_of_6_is_a_violation() -> None:
    # 2 x 3 loop on rows 1-2, cols 1-3 of a free 3x4 map: 5 6 7 / 11 10 9
    g = grid_of("....", "....", "....")
    loop = [5, 6, 7, 11, 10, 9]
    w = World(g, {i: c for i, c in enumerate(loop)})
    for i in range(5):
        w.command(0.0, i, 1, loop[i + 1])
    assert w.violations == 0
    w.command(0.0, 5, 1, loop[0])
    fbs = w.poll(0.0)
    assert [(f.robot, f.reason) for f in fbs] == [(i, "ring") for i in range(6)]
    assert w.violations == 1


def test_ring_of_3_cannot_arise_on_a_4_connected_grid() -> None:
    """The grid graph is bipartite, so a rotation needs an even number of
    robots; the third leg of a would-be triangle is refused as a non-neighbour."""
    g = grid_of("..", "..")
    w = World(g, {1: 0, 2: 1, 3: 3})
    w.command(0.0, 1, 1, 1)
    w.command(0.0, 2, 1, 3)
    w.command(0.0, 3, 1, 0)  # diagonal
    fbs = w.poll(0.0)
    assert [f.reason.startswith("refused:") for f in fbs] == [True]
    assert w.violations == 0


def test_open_train_with_pending_tail_into_ring_member_is_not_a_ring() -> None:
    """A follower chain that ends at a robot leaving into an empty cell moves."""
    g = grid_of("....", "....")
    w = World(g, {1: 0, 2: 1, 3: 5, 4: 4})
    w.command(0.0, 4, 1, 0)  # 4 -> 0 (robot 1 there)
    w.command(0.0, 1, 1, 1)  # 1 -> 1 (robot 2 there)
    w.command(0.0, 2, 1, 2)  # 2 -> 2 (empty): starts, 1 and 4 follow
    assert all(w.moving(r) for r in (1, 2, 4))
    assert [f.ok for f in w.poll(1000.0)] == [True, True, True]
    assert w.violations == 0 and w.tick_conflicts() == []


# --------------------------------------------------------------------------- #
# Tick-indexed check
# --------------------------------------------------------------------------- #


def test_tick_conflicts_on_a_hand_made_log() -> None:
    g = grid_of("....", "....")
    starts = {1: 0, 2: 2, 3: 5, 4: 6}
    moves = [
        (1, 1, 0, 1),  # robots 1 and 2 both on cell 1 from tick 1 on
        (1, 2, 2, 1),
        (3, 3, 5, 6),  # robots 3 and 4 exchange cells 5 and 6 at tick 3
        (3, 4, 6, 5),
    ]
    assert tick_conflicts(g, starts, moves) == [
        TickConflict(1, "vertex", (1, 2), (1,)),
        TickConflict(3, "swap", (3, 4), (5, 6)),
    ]
    # robot 2 leaves at tick 4, comes back at tick 6: a second vertex conflict
    more = moves + [(4, 2, 1, 2), (6, 2, 2, 1)]
    assert [(c.tick, c.kind) for c in tick_conflicts(g, starts, more)] == [
        (1, "vertex"),
        (3, "swap"),
        (6, "vertex"),
    ]
    # a swap at the very first tick (against the starts), with huge tick numbers
    assert tick_conflicts(g, {7: 0, 8: 1}, [(0, 7, 0, 1), (0, 8, 1, 0)]) == [
        TickConflict(0, "swap", (7, 8), (0, 1))
    ]
    assert (
        tick_conflicts(g, {7: 0, 8: 1}, [(10**12, 7, 0, 4), (10**12 + 1, 8, 1, 0)])
        == []
    )
    # the clean version: no conflicts
    clean = [(1, 1, 0, 1), (2, 2, 2, 3), (3, 3, 5, 4), (4, 4, 6, 5)]
    assert tick_conflicts(g, starts, clean) == []


def test_tick_conflicts_of_a_clean_world_run_is_empty() -> None:
    w = World(G, {1: 0, 2: 1, 3: 2, 4: 3})
    t = 0.0
    # a conga line: head 4 goes down 3 -> 7 -> 11, the others follow it
    (
        w.command(t, 1, 1, 1),
        w.command(t, 2, 1, 2),
        w.command(t, 3, 1, 3),
        w.command(t, 4, 1, 7),
    )
    t = 100.0
    w.poll(t)
    (
        w.command(t, 4, 2, 11),
        w.command(t, 3, 2, 7),
        w.command(t, 2, 2, 3),
        w.command(t, 1, 2, 2),
    )
    w.poll(1000.0)
    assert w.positions == {1: 2, 2: 3, 3: 7, 4: 11}
    assert w.violations == 0 and w.refused == 0
    assert w.tick_conflicts() == [] and w.collisions() == 0
    assert len(w.log()) == 8


def test_tick_conflicts_at_scale() -> None:
    """1,000 robots x 2,000 ticks, every robot moving every tick (robot i bobs
    between cell i and the cell below it), plus one planted swap and one
    planted vertex conflict at tick 2000: exactly those two are found (its
    speed is a benchmark's business, not a test's)."""
    n, ticks, width = 1000, 2000, 1000
    g = Grid(np.ones((2, width), dtype=bool))
    starts = {i: i for i in range(n)}
    t = np.repeat(np.arange(ticks), n)
    i = np.tile(np.arange(n), ticks)
    down = t % 2 == 0
    moves = np.stack(
        [t, i, np.where(down, i, i + width), np.where(down, i + width, i)], 1
    )
    planted = np.array([(ticks, 0, 0, 1), (ticks, 1, 1, 0), (ticks, 2, 2, 3)])
    moves = np.concatenate([moves, planted])
    found = tick_conflicts(g, starts, moves)
    assert found == [
        TickConflict(ticks, "swap", (0, 1), (0, 1)),
        TickConflict(ticks, "vertex", (2, 3), (3,)),
    ]


# --------------------------------------------------------------------------- #
# Digest and determinism
# --------------------------------------------------------------------------- #


def _run(times_scale: float = 1.0, last_cell: int = 11) -> World:
    w = World(G, {1: 0, 2: 1, 3: 10})
    s = times_scale
    w.command(0.0 * s, 1, 1, 1)
    w.command(3.0 * s, 2, 1, 2)
    w.command(4.0 * s, 3, 1, 9)
    w.command(7.0 * s, 3, 1, 9)  # busy: refused
    w.poll(200.0 * s)
    w.command(200.0 * s, 2, 2, 3)
    w.command(210.0 * s, 3, 3, 8)
    w.command(220.0 * s, 1, 4, 0)
    w.poll(400.0 * s)
    w.command(400.0 * s, 2, 5, 7)
    w.command(400.0 * s, 3, 5, 4 if last_cell == 11 else 9)
    w.poll(5000.0 * s)
    return w


def test_digest_is_deterministic_and_sensitive() -> None:
    a, b = _run(), _run()
    assert a.digest() == b.digest()
    assert a.log() == b.log()
    assert a.violation_log == b.violation_log
    # the same commands at other times: same moves, same digest
    assert _run(times_scale=2.5).digest() == a.digest()
    # one move different: a different digest
    c = _run(last_cell=9)
    assert c.log() != a.log() and c.digest() != a.digest()
    assert len(a.digest()) == 64


def test_digest_up_to_a_tick_ignores_later_moves() -> None:
    a = _run()
    last = max(t for t, *_ in a.log())
    assert a.digest(upto_tick=last) == a.digest()  # nothing after the last move: the whole digest
    # a world stopped after tick 3: the same moves up to 3, the same positions they leave
    w = World(G, {1: 0, 2: 1, 3: 10})
    w.command(0.0, 1, 1, 1)
    w.command(3.0, 2, 1, 2)
    w.command(4.0, 3, 1, 9)
    w.poll(200.0)
    w.command(200.0, 2, 2, 3)
    w.command(210.0, 3, 3, 8)
    w.poll(5000.0)
    assert [m for m in a.log() if m[0] <= 3] == w.log()
    assert a.digest(upto_tick=3) == w.digest() == w.digest(upto_tick=3)
    assert a.digest(upto_tick=3) != a.digest() and a.digest(upto_tick=1) != a.digest(upto_tick=3)


def test_identical_runs_give_identical_feedback() -> None:
    def run() -> list[Feedback]:
        w = World(G, {1: 0, 2: 1, 3: 2, 4: 3})
        w.command(0.0, 1, 1, 1)
        w.command(0.0, 2, 1, 2)
        w.command(0.0, 4, 1, 7)
        w.command(1.0, 3, 1, 3)
        w.command(1.0, 4, 1, 7)
        return w.poll(10_000.0)

    assert run() == run()


# --------------------------------------------------------------------------- #
# Properties
# --------------------------------------------------------------------------- #

H = grid_of(".....", ".@.@.", ".....", "..@..")


@settings(max_examples=150, deadline=None)
@given(
    start=st.sampled_from([int(c) for c in H.free_cells()]),
    steps=st.lists(
        st.tuples(st.integers(1, 3), st.integers(0, 4), st.floats(0.0, 300.0)),
        max_size=40,
    ),
)
def test_valid_single_robot_commands_never_violate(start, steps) -> None:
    w = World(H, {0: start})
    now, tick, cell = 0.0, 0, start
    expect = start
    for gap, choice, pause in steps:
        tick += gap
        options = [cell, *H.neighbors(cell)]
        target = options[choice % len(options)]
        w.command(now, 0, tick, target)
        done = (
            now if target == cell else now + 100.0
        )  # a wait at once, a move a step later
        assert w.next_event_time() == done
        assert w.busy(0) == (target != cell)
        now = done + pause
        fbs = w.poll(now)
        assert fbs == [Feedback(0, tick, target, True, "", done)]
        cell = expect = target
        assert w.cell_of(0) == target and not w.busy(0)
    assert w.violations == 0 and w.refused == 0
    assert w.cell_of(0) == expect
    assert w.tick_conflicts() == []
    assert len(w.log()) == sum(
        1 for m in w.log() if m[2] != m[3]
    )  # waits are not logged


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    data=st.data(),
    n=st.integers(2, 6),
)
def test_random_fleet_commands_never_execute_a_conflict(data, n) -> None:
    """Whatever the commands (good, bad, racing, conflicting), the interlock
    never lets a vertex or swap conflict into the executed log, every robot
    stands on its own free cell, and every accepted command is answered once."""
    free = [int(c) for c in H.free_cells()]
    cells = data.draw(st.permutations(free))[:n]
    w = World(H, dict(enumerate(cells)), follow_timeout_ms=250.0)
    ticks = [0] * n
    now = 0.0
    sent = 0
    answers = 0
    for _ in range(data.draw(st.integers(0, 60))):
        r = data.draw(st.integers(0, n - 1))
        ticks[r] += data.draw(st.integers(-1, 2))
        here = w.cell_of(r)
        options = [here, *H.neighbors(here), here + 2, -1]
        target = data.draw(st.sampled_from(options))
        w.command(now, r, ticks[r], target)
        sent += 1
        now += data.draw(st.sampled_from([0.0, 0.0, 10.0, 50.0, 100.0, 300.0]))
        answers += len(w.poll(now))
        pos = list(w.positions.values())
        assert len(set(pos)) == len(pos)
        assert all(H.is_free(c) for c in pos)
    answers += len(w.poll(now + 10_000.0))
    assert answers == sent
    assert w.next_event_time() is None
    assert w.tick_conflicts() == []
    # the log replays to the final positions
    replay = dict(enumerate(cells))
    for _, r, a, b in w.log():
        assert replay[r] == a and H.manhattan(a, b) == 1
        replay[r] = b
    assert replay == w.positions


def _reference_conflicts(starts, moves):
    """A naive tick-by-tick reference (Python loops over every tick)."""
    ids = sorted(starts)
    last = max((t for t, *_ in moves), default=-1)
    at = {t: {} for t in range(last + 1)}
    for t, r, _, b in moves:
        at[t][r] = b
    conf = [dict(starts)]
    for t in range(last + 1):
        c = dict(conf[-1])
        c.update(at[t])
        conf.append(c)
    out = set()
    prev_groups = set()
    for k, c in enumerate(conf):
        groups = set()
        for cell in set(c.values()):
            rs = tuple(r for r in ids if c[r] == cell)
            if len(rs) > 1:
                groups.add((rs, cell))
        for rs, cell in groups - prev_groups:
            out.add((k - 1, "vertex", rs, (cell,)))
        prev_groups = groups
        if k:
            p = conf[k - 1]
            for i in ids:
                for j in ids:
                    if i < j and p[i] != c[i] and p[i] == c[j] and p[j] == c[i]:
                        out.add((k - 1, "swap", (i, j), (p[i], p[j])))
    return sorted(out), np.array([[c[r] for r in ids] for c in conf])


@settings(max_examples=150, deadline=None)
@given(data=st.data(), n=st.integers(2, 5))
def test_tick_conflicts_matches_a_naive_reference_and_the_validator(data, n) -> None:
    g = grid_of("....", "....", "....")
    cells = data.draw(st.permutations(range(12)))[:n]
    ids = data.draw(st.lists(st.integers(0, 50), min_size=n, max_size=n, unique=True))
    starts = dict(zip(ids, cells))
    moves = []
    for r in ids:
        here, tick = starts[r], -1
        for _ in range(data.draw(st.integers(0, 6))):
            tick += data.draw(st.integers(1, 3))
            nxt = data.draw(st.sampled_from(list(g.neighbors(here))))
            moves.append((tick, r, here, nxt))
            here = nxt
    shuffled = data.draw(st.permutations(moves))
    got = tick_conflicts(g, starts, shuffled)
    expect, configs = _reference_conflicts(starts, moves)
    assert [tuple(c) for c in got] == expect
    report = validate(g.free, configs)
    assert (report.vertex == 0) == (not any(c.kind == "vertex" for c in got))
    ids_sorted = sorted(ids)
    assert sorted(
        (v.step - 1, tuple(ids_sorted[i] for i in v.robots))
        for v in report.by_kind("swap")
    ) == [(c.tick, c.robots) for c in got if c.kind == "swap"]


def test_tick_conflicts_rejects_bad_logs() -> None:
    g = grid_of("...")
    with pytest.raises(ValueError, match="robot 9"):
        tick_conflicts(g, {1: 0, 2: 2}, [(1, 9, 0, 1)])
    with pytest.raises(ValueError, match="two moves of one robot at one tick"):
        tick_conflicts(g, {1: 0, 2: 2}, [(1, 1, 0, 1), (1, 1, 1, 0)])
    with pytest.raises(ValueError, match="shape"):
        tick_conflicts(g, {1: 0}, np.zeros((2, 3), np.int64))
    # starts on one cell (never accepted by World) show as a conflict at tick -1
    assert tick_conflicts(g, {1: 0, 2: 0}, []) == [
        TickConflict(-1, "vertex", (1, 2), (0,))
    ]
