"""The body an emulated robot's firmware drives: ``FreeBody``, a kinematic
robot on its own (moves to a 4-neighbour at a set speed), or the
``sim_backend`` world over LCM (``hal.sim.SimHal``: the world then decides
when a move starts and ends, and the world monitor sees the robot).

Both are ``Hal``s: the emulator is the world's client on the robot's behalf.
"""

from __future__ import annotations

from hal.base import Hal, Health, MoveResult
from hal.frame import CellFrame


class FreeBody(Hal):
    """A robot alone on a grid with ``free`` cells, moving at ``speed`` m/s."""

    def __init__(self, robot: int, cell: int, frame: CellFrame, free=None, speed: float = 1.0) -> None:
        super().__init__(robot, "free")
        if speed <= 0:
            raise ValueError(f"speed must be positive, got {speed}")
        n = frame.width * frame.height
        if not 0 <= cell < n or (free is not None and not free[cell]):
            raise ValueError(f"start cell {cell} is {'an obstacle' if 0 <= cell < n else 'off the map'} "
                             f"({frame.height}x{frame.width} cells)")
        self.cell, self.frame, self.free, self.speed = cell, frame, free, speed
        self.move: tuple[int, int, float, float] | None = None  # (tick, to, start, end)
        self.results: list[MoveResult] = []
        self.moves = 0

    def step_ms(self) -> float:
        return 1000.0 * self.frame.cell_size / self.speed

    def _problem(self, cell: int) -> str:
        w, n = self.frame.width, self.frame.width * self.frame.height
        if not 0 <= cell < n or (self.free is not None and not self.free[cell]):
            return "refused: off the map or an obstacle"
        r0, c0 = divmod(self.cell, w)
        r1, c1 = divmod(cell, w)
        if abs(r0 - r1) + abs(c0 - c1) > 1:
            return "refused: not a neighbour"
        return ""

    def command(self, tick: int, cell: int, now: float) -> None:
        why = "refused: busy" if self.move else self._problem(cell)
        if why:
            self.results.append(MoveResult(tick, self.cell, False, why))
        elif cell == self.cell:
            self.results.append(MoveResult(tick, cell, True, ""))
        else:
            self.move = (tick, cell, now, now + self.step_ms())

    def poll(self, now: float) -> list[MoveResult]:
        if self.move is not None and now >= self.move[3]:
            tick, cell, _, _ = self.move
            self.move, self.cell = None, cell
            self.moves += 1
            self.results.append(MoveResult(tick, cell, True, ""))
        out, self.results = self.results, []
        return out

    def xy(self, now: float) -> tuple[float, float]:
        x0, y0 = self.frame.to_metres(self.cell)
        if self.move is None:
            return x0, y0
        _, to, t0, t1 = self.move
        x1, y1 = self.frame.to_metres(to)
        f = min(1.0, max(0.0, (now - t0) / (t1 - t0)))
        return x0 + f * (x1 - x0), y0 + f * (y1 - y0)

    def pose(self) -> int:
        return self.cell

    def health(self) -> Health:
        return Health(1.0, 0, True)

    def next_deadline(self) -> float:
        return self.move[3] if self.move else float("inf")

    def stop(self) -> None:
        """Nothing new is started by the caller; the step under way completes (a grid
        robot stops on a cell, never between two: as the world's robot does)."""


def body_xy(body: Hal, frame: CellFrame, now: float) -> tuple[float, float]:
    """Where the body is in metres (the world's cell centre for a world body)."""
    if isinstance(body, FreeBody):
        return body.xy(now)
    return frame.to_metres(body.pose())
