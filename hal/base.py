"""The hardware abstraction layer: what the runtime asks of a robot.

A robot executes one granted step at a time: "be at ``cell`` at the end of
``tick``" (a wait when ``cell`` is its cell). The HAL reports each
command's outcome once, as a :class:`MoveResult` from :meth:`Hal.poll`, and
keeps the latest pose and health. Retransmission over a lossy link, and
executing a repeated command at most once, are the backend's business.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple


class MoveResult(NamedTuple):
    tick: int
    cell: int  # where the robot stands after the command
    ok: bool
    reason: str  # "" | "blocked" | "timeout" | "fault" | "refused: ..."


class Health(NamedTuple):
    battery: float  # 0..1
    fault_code: int  # 0: healthy
    link_ok: bool  # the HAL hears the robot


class HalError(OSError):
    """A HAL that cannot be opened (a bad spec, an unreachable robot)."""


class Hal(ABC):
    """One robot's driver. ``spec`` is the backend's own address string."""

    def __init__(self, robot: int, spec: str) -> None:
        self.robot, self.spec = robot, spec

    @abstractmethod
    def command(self, tick: int, cell: int, now: float) -> None:
        """Start the move for ``tick`` (``now``: the runtime's ms clock)."""

    @abstractmethod
    def poll(self, now: float) -> list[MoveResult]:
        """Outcomes that arrived since the last poll (each command's once)."""

    @abstractmethod
    def pose(self) -> int | None:
        """The robot's cell as last reported; None before any report."""

    @abstractmethod
    def health(self) -> Health: ...

    def wait_pose(self, timeout_s: float) -> int:
        """Block until the robot reports where it stands (at start-up)."""
        raise HalError(f"{type(self).__name__} cannot report a pose")

    def next_deadline(self) -> float:
        """When :meth:`on_timer` wants to run (retransmits); inf: never."""
        return float("inf")

    def on_timer(self, now: float) -> None:
        """Retransmit what is unanswered."""

    def stop(self) -> None:
        """Halt the robot where it is (best effort)."""

    def fileno(self) -> int | None:
        """A descriptor readable when :meth:`poll` may have news; None: poll on timers only."""
        return None

    def close(self) -> None:
        """Release the link; idempotent."""
