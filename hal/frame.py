"""Grid cell <-> metric frame: where a cell's centre is in the robot's
local frame (MAVLink's LOCAL_NED: x north, y east, metres).

Cell ``c = row * width + col``; its centre in the map frame is
``((col + 0.5) * size, (row + 0.5) * size)`` (x along columns, y along
rows), then rotated by ``yaw`` and shifted by ``origin``. Set in the
scenario's ``frame`` table: ``{"cell_size": 1.0, "origin": [0, 0], "yaw_deg": 0}``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Metres = tuple[float, float]


@dataclass(frozen=True)
class CellFrame:
    width: int  # grid columns
    height: int
    cell_size: float = 1.0  # metres
    origin: Metres = (0.0, 0.0)  # the map frame's corner in the local frame
    yaw_deg: float = 0.0  # the map frame's rotation in the local frame

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"grid {self.width}x{self.height}: both sides must be positive")
        if not (math.isfinite(self.cell_size) and self.cell_size > 0):
            raise ValueError(f"cell_size must be a positive number of metres, got {self.cell_size}")

    @classmethod
    def from_config(cls, width: int, height: int, cfg: dict | None) -> "CellFrame":
        cfg = dict(cfg or {})
        unknown = set(cfg) - {"cell_size", "origin", "yaw_deg"}
        if unknown:
            raise ValueError(f"frame: unknown keys {sorted(unknown)}")
        ox, oy = cfg.get("origin", (0.0, 0.0))
        return cls(width, height, float(cfg.get("cell_size", 1.0)), (float(ox), float(oy)),
                   float(cfg.get("yaw_deg", 0.0)))

    def _rot(self) -> tuple[float, float]:
        a = math.radians(self.yaw_deg)
        return math.cos(a), math.sin(a)

    def to_metres(self, cell: int) -> Metres:
        if not 0 <= cell < self.width * self.height:
            raise ValueError(f"cell {cell} is off the {self.width}x{self.height} grid")
        row, col = divmod(cell, self.width)
        mx, my = (col + 0.5) * self.cell_size, (row + 0.5) * self.cell_size
        c, s = self._rot()
        return self.origin[0] + c * mx - s * my, self.origin[1] + s * mx + c * my

    def to_cell(self, x: float, y: float) -> int | None:
        """The cell whose square holds ``(x, y)``; None off the grid."""
        c, s = self._rot()
        dx, dy = x - self.origin[0], y - self.origin[1]
        mx, my = c * dx + s * dy, -s * dx + c * dy
        col, row = math.floor(mx / self.cell_size), math.floor(my / self.cell_size)
        if not (0 <= col < self.width and 0 <= row < self.height):
            return None
        return row * self.width + col

    def distance(self, cell: int, x: float, y: float) -> float:
        cx, cy = self.to_metres(cell)
        return math.hypot(x - cx, y - cy)
