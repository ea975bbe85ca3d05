"""What :func:`sim_backend.validator.validate` returns: each safety violation
found, the solution's cost, and the report that holds both."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Optional

KINDS: tuple[str, ...] = (
    "shape",
    "off_map",
    "obstacle",
    "non_neighbor",
    "vertex",
    "swap",
    "rotation",
)
COLLISION_KINDS: tuple[str, ...] = ("vertex", "swap", "rotation")


@dataclass(frozen=True)
class Violation:
    """One safety violation.

    ``robots`` and ``cells`` depend on the kind:

    * ``off_map`` / ``obstacle``: ``(robot,)``, ``(cell,)``;
    * ``non_neighbor``: ``(robot,)``, ``(from_cell, to_cell)``;
    * ``vertex``: all robots on the cell (ascending), ``(cell,)``;
    * ``swap``: ``(i, j)`` with ``i < j``, ``(cell of i, cell of j)`` before the
      step;
    * ``rotation``: the cycle in order, starting at its lowest id --
      ``robots[k]`` enters the cell ``robots[k+1]`` leaves (cyclically);
      ``cells[k]`` is the cell ``robots[k]`` leaves;
    * ``shape``: ``()``, ``()`` and an explanation in ``detail``.
    """

    kind: str
    step: int
    robots: tuple[int, ...]
    cells: tuple[int, ...]
    detail: str = ""

    @property
    def cell(self) -> Optional[int]:
        """The first (for single-cell kinds: the) cell, or ``None``."""
        return self.cells[0] if self.cells else None

    def __str__(self) -> str:
        s = f"{self.kind} at step {self.step}"
        if self.robots:
            s += f": robots {list(self.robots)}"
        if self.cells:
            s += f", cells {list(self.cells)}"
        if self.detail:
            s += f" ({self.detail})"
        return s


@dataclass(frozen=True)
class Cost:
    """Solution cost under the standard MAPF convention.

    A robot's cost is (the last configuration index at which it is off its
    goal) + 1, and 0 if it is on its goal throughout.  A robot that never
    reaches its goal costs ``T + 1``; ``at_goal`` tells how many did.
    """

    soc: int
    makespan: int
    at_goal: int
    num_robots: int
    per_robot: tuple[int, ...] = field(repr=False, default=())

    @property
    def all_at_goal(self) -> bool:
        return self.at_goal == self.num_robots


@dataclass(frozen=True)
class Report:
    """Result of :func:`validate`.

    ``violations`` holds at most ``max_violations`` entries (the earliest ones,
    ordered by step); ``counts`` is exact for every kind regardless of the cap.
    """

    ok: bool
    violations: list[Violation]
    counts: Mapping[str, int]
    num_steps: int  # number of configurations, T + 1
    num_robots: int
    forbid_rotations: bool
    truncated: bool
    cost: Optional[Cost] = None

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    @property
    def collisions(self) -> int:
        return sum(self.counts[k] for k in COLLISION_KINDS)

    @property
    def off_map(self) -> int:
        return self.counts["off_map"]

    @property
    def obstacle(self) -> int:
        return self.counts["obstacle"]

    @property
    def non_neighbor(self) -> int:
        return self.counts["non_neighbor"]

    @property
    def vertex(self) -> int:
        return self.counts["vertex"]

    @property
    def swap(self) -> int:
        return self.counts["swap"]

    @property
    def rotation(self) -> int:
        return self.counts["rotation"]

    @property
    def shape(self) -> int:
        return self.counts["shape"]

    def by_kind(self, kind: str) -> list[Violation]:
        if kind not in KINDS:
            raise ValueError(f"unknown violation kind {kind!r}")
        return [v for v in self.violations if v.kind == kind]

    def __bool__(self) -> bool:  # pragma: no cover - convenience
        return self.ok

    def __str__(self) -> str:
        head = (
            f"{self.num_robots} robots, {self.num_steps} configurations"
            f" ({max(self.num_steps - 1, 0)} steps)"
            + (", rotations forbidden" if self.forbid_rotations else "")
        )
        if self.cost is not None:
            head += (
                f"; soc {self.cost.soc}, makespan {self.cost.makespan},"
                f" {self.cost.at_goal}/{self.cost.num_robots} at goal"
            )
        if self.ok:
            return f"OK: {head}, no violations"
        parts = ", ".join(f"{k} {self.counts[k]}" for k in KINDS if self.counts[k])
        lines = [
            f"INVALID: {head}: {self.total} violations ({parts});"
            f" collisions {self.collisions}"
        ]
        shown = self.violations[:10]
        for v in shown:
            lines.append(f"  {v}")
        hidden = self.total - len(shown)
        if hidden > 0:
            lines.append(
                f"  ... and {hidden} more"
                + (" (list truncated)" if self.truncated else "")
            )
        return "\n".join(lines)
