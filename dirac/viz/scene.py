"""The map and zones a run is drawn on: the log's own scenario when it has
one (``dirac sim --record``), else the options given (default: the paper's
map, 3x3 zones, overlap 1, as ``dirac launch``)."""

from __future__ import annotations

from dataclasses import dataclass

from ..world.grid import Grid
from ..world.maps import load_paper_map
from ..world.movingai import read_map
from ..world.zones import ZoneLayout, parse_zones


@dataclass(frozen=True)
class Scene:
    grid: Grid
    layout: ZoneLayout
    step_ms: float = 100.0


def scene_of(scenario: dict | None, map_path: str | None = None, zones: str | None = None,
             overlap: int | None = None) -> Scene:
    """Options given win over the log's scenario, which wins over the defaults."""
    sc = scenario or {}
    path = map_path or sc.get("map")
    grid = read_map(path) if path else load_paper_map()
    rows, cols = parse_zones(zones or sc.get("zones") or "3x3")
    ov = overlap if overlap is not None else int(sc.get("overlap", 1))
    return Scene(grid, ZoneLayout(grid.height, grid.width, rows, cols, ov), float(sc.get("step_ms", 100.0)))


def meta(scene: Scene) -> dict:
    """What the page draws once: the map (one char per cell, '1' an obstacle) and the zones
    as [id, core row0, row1, col0, col1, band row0, row1, col0, col1]."""
    g, lay = scene.grid, scene.layout
    free = "".join("0" if f else "1" for f in g.free.ravel().tolist())
    zones = [[z.id, z.row0, z.row1, z.col0, z.col1, *lay.band(z.id)] for z in lay.zones]
    return {"width": g.width, "height": g.height, "cells": free, "zones": zones, "map": g.name}
