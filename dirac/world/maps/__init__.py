"""Maps shipped with DiRAC.

``paper-30x30.map`` is the paper's setup: a 30x30 grid of static rectangular
obstacles, cut into 3x3 zones of 10x10. Every zone holds 3-4 rectangles, each
kept inside the zone's inner 8x8 (rows and columns 1..8 of the zone), so the
two cells on either side of every zone border are free: robots can cross
between zones anywhere, and all free cells form one component. 139 of 900
cells (15.4%) are blocked.
"""

from __future__ import annotations

from importlib.resources import files
from typing import TYPE_CHECKING

from dirac.world.grid import Grid
from dirac.world.movingai import parse_map

if TYPE_CHECKING:  # importlib.resources.abc is 3.11+; we support 3.10
    from importlib.resources.abc import Traversable

PAPER_MAP: Traversable = files(__name__) / "paper-30x30.map"


def load_paper_map() -> Grid:
    # Read through importlib.resources: works from a wheel or a zip as well.
    return parse_map(PAPER_MAP.read_text(encoding="ascii"), str(PAPER_MAP), name="paper-30x30")
