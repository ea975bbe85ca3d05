"""The resolver as members run it: a pure function of a zone's snapshot.

Every member of a zone computes the same grants from the same snapshot.
A real robot computes them itself; the fleet simulator may share one
``ZonePlanner`` among all its robots, so each (zone, tick, digest) is
resolved once — the shortcut issue 3 allows, and a test runs without it.
"""

from __future__ import annotations

from collections import OrderedDict, deque

import dirac_msgs as m

from ..planning.decision import PlannerConfig, ZoneGrants, make_resolver, zone_grants
from ..planning.guidance import FieldMemo
from ..planning.state import NO_GOAL, RobotState
from ..world.distance import Distances
from ..world.grid import Grid
from ..world.zones import ZoneLayout
from .agent_state import from_message


DETOUR_AFTER = 8  # stuck ticks before a robot is routed round its zone's blocked cells
DETOUR_MAX = 40  # cells of a detour route at most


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
        members, blocked = self.members(snap), frozenset(snap.dead_cells)
        g = zone_grants(self.resolver, snap.zone, members, snap.tick, self.owner, self.nbr, blocked)
        if blocked:
            g = g._replace(routes={**self.detours(members, blocked), **g.routes})
        if self._cache_size:
            self._cache[key] = g
            while len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)
        return g

    def detours(self, members: list[RobotState], blocked: frozenset[int]) -> dict[int, tuple[int, ...]]:
        """Routes round the cells of dead or silent robots, for members stuck
        behind them: the resolver's fields know only the static map, so a
        robot whose way is blocked waits in a local minimum for ever. The
        route is the shortest way round, up to the first cell nearer the
        goal (by the fields) than where it is stuck; a committed route
        outranks other robots, which make way."""
        out: dict[int, tuple[int, ...]] = {}
        for s in sorted(members, key=lambda s: s.robot):
            if s.goal != NO_GOAL and s.stuck >= DETOUR_AFTER and not s.route and s.cell != s.goal:
                path = self._path_round(s.cell, s.goal, blocked)
                if path:
                    out[s.robot] = path
        return out

    def _path_round(self, start: int, goal: int, blocked: frozenset[int]) -> tuple[int, ...]:
        prev = {start: start}
        q = deque([start])
        while q and goal not in prev:
            c = q.popleft()
            for u in self.nbr[c]:
                if u not in prev and u not in blocked:
                    prev[u] = c
                    q.append(u)
        if goal not in prev:
            return ()
        path = [goal]
        while path[-1] != start:
            path.append(prev[path[-1]])
        path.reverse()
        # it starts where the robot stands (this round's move was decided without it)
        field, here = self.fields(goal), self.fields(goal)[start]
        for i, c in enumerate(path[1:DETOUR_MAX + 1], 1):
            if field[c] < here:
                return tuple(path[:i + 1])
        return tuple(path[:DETOUR_MAX + 1])

    def distance(self, goal: int, cell: int) -> float:
        return float(self.fields(goal)[cell])
