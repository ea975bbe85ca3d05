"""sim_backend.verdict: what the validator returns (its wording, its lookups)."""

from __future__ import annotations

from types import MappingProxyType

import pytest

from sim_backend.verdict import COLLISION_KINDS, KINDS, Cost, Report, Violation


def report(violations: list[Violation], cost: Cost | None = None) -> Report:
    counts = dict.fromkeys(KINDS, 0)
    for v in violations:
        counts[v.kind] += 1
    return Report(not violations, violations, MappingProxyType(counts), 3, 2, False, False, cost)


def test_a_violation_says_its_kind_step_robots_and_cells():
    v = Violation("swap", 2, (0, 1), (5, 6))
    assert str(v) == "swap at step 2: robots [0, 1], cells [5, 6]" and v.cell == 5
    assert Violation("shape", 0, (), (), "3 robots, then 2").cell is None


def test_counts_by_kind_and_collisions_are_the_collision_kinds():
    vs = [Violation("vertex", 1, (0, 1), (4,)), Violation("obstacle", 2, (1,), (7,)),
          Violation("swap", 2, (0, 1), (4, 5))]
    rep = report(vs)
    assert (rep.total, rep.collisions, rep.vertex, rep.obstacle, rep.rotation) == (3, 2, 1, 1, 0)
    assert set(COLLISION_KINDS) <= set(KINDS) and rep.by_kind("swap") == [vs[2]]
    with pytest.raises(ValueError, match="unknown violation kind 'crash'"):
        rep.by_kind("crash")


def test_the_report_reads_ok_or_lists_what_is_wrong():
    assert str(report([], Cost(4, 3, 2, 2))) == \
        "OK: 2 robots, 3 configurations (2 steps); soc 4, makespan 3, 2/2 at goal, no violations"
    bad = str(report([Violation("vertex", 1, (0, 1), (4,))]))
    assert bad.splitlines() == ["INVALID: 2 robots, 3 configurations (2 steps): 1 violations (vertex 1); collisions 1",
                                "  vertex at step 1: robots [0, 1], cells [4]"]
    assert Cost(4, 3, 1, 2).all_at_goal is False
