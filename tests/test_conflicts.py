"""sim_backend.conflicts: vertex, swap and rotation between robots, on small
trajectories of flat cells (a 1x4 corridor and a 2x2 square)."""

from __future__ import annotations

import numpy as np

from sim_backend.conflicts import check_conflicts


def kinds(configs: list[list[int]], forbid_rotations: bool = False, size: int = 4) -> dict:
    out = check_conflicts(np.array(configs, dtype=np.int64), size, forbid_rotations, cap=10)
    return {k: [(v.step, v.robots, v.cells) for v in vs] for k, (c, vs) in out.items() if c}


def test_two_robots_on_one_cell_and_a_swap():
    assert kinds([[0, 1], [1, 1]]) == {"vertex": [(1, (0, 1), (1,))]}
    assert kinds([[0, 1], [1, 0]]) == {"swap": [(1, (0, 1), (0, 1))]}


def test_a_cycle_is_a_rotation_only_where_forbidden_and_an_open_train_never():
    square = [[0, 1, 3, 2], [1, 3, 2, 0]]  # 0 -> 1 -> 3 -> 2 -> 0 on a 2x2 square
    assert kinds(square) == {}
    assert kinds(square, forbid_rotations=True) == {"rotation": [(1, (0, 1, 2, 3), (0, 1, 3, 2))]}
    train = [[0, 1, 2], [1, 2, 3]]  # each enters the cell the next leaves; cell 3 was free
    assert kinds(train, forbid_rotations=True) == {}


def test_one_configuration_has_no_moves_to_judge():
    assert set(check_conflicts(np.array([[0, 1]]), 4, True, 10)) == {"vertex"}
