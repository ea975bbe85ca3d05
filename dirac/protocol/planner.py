"""The resolver as members run it: a pure function of a zone's snapshot.

Every member of a zone computes the same grants from the same snapshot.
A real robot computes them itself; the fleet simulator may share one
``ZonePlanner`` among all its robots, so each (zone, tick, digest) is
resolved once — the shortcut issue 3 allows, and a test runs without it.
"""

from __future__ import annotations

from collections import OrderedDict

import dirac_msgs as m

from ..planning.decision import PlannerConfig, ZoneGrants, make_resolver, zone_grants
from ..planning.guidance import FieldMemo
from ..planning.state import RobotState
from ..world.distance import Distances
from ..world.grid import Grid
from ..world.zones import ZoneLayout
from .agent_state import from_message


class ZonePlanner:
    def __init__(self, grid: Grid, layout: ZoneLayout, config: PlannerConfig | None = None,
                 distances: Distances | None = None, cache: int = 0) -> None:
        self.grid, self.layout = grid, layout
        self.distances = distances or Distances(grid)
        self.config = config or PlannerConfig.lifelong()
        self.resolver, fields = make_resolver(self.config, grid, layout, self.distances)
        self.fields = FieldMemo(fields)
        self.owner, self.nbr = layout.owner_table, grid.neighbor_table
        self._cache: OrderedDict[tuple[int, int, bytes], ZoneGrants] = OrderedDict()
        self._cache_size = cache
        self.resolved = 0  # snapshots actually resolved (not served from the cache)

    def members(self, snap: m.zone_snapshot_t) -> list[RobotState]:
        return [from_message(s) for s in snap.states]

    def grants(self, snap: m.zone_snapshot_t) -> ZoneGrants:
        key = (snap.zone, snap.tick, bytes(snap.digest))
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        self.resolved += 1
        g = zone_grants(self.resolver, snap.zone, self.members(snap), snap.tick, self.owner, self.nbr,
                        frozenset(snap.dead_cells))
        if self._cache_size:
            self._cache[key] = g
            while len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)
        return g

    def distance(self, goal: int, cell: int) -> float:
        return float(self.fields(goal)[cell])
