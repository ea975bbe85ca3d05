"""One tick for every zone: resolve, grant, and combine the grants into moves.

This is exactly what the protocol runs (DESIGN §3): every zone resolves
its own snapshot and grants moves into the cells it owns; a robot then
executes

1. the move its home zone granted, if any — a home grant is what lets
   another robot follow it into its cell, so it must be the one taken;
2. else the move granted by the lowest-numbered other zone it belongs to;
3. else it waits.

Why that is safe: a cell X is entered only with the grant of X's owner,
which saw every robot that could enter X; X's occupant is X's owner's own
member, and leaves exactly as that owner decided, so a follower never meets
it; a robot leaving by another zone's grant was planned by its home as
staying, so nobody follows it. Rings and swaps need every link granted by
one zone, which the grant rule forbids.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, NamedTuple, Protocol, Sequence

from ..world.distance import Distances
from ..world.grid import Cell, Grid
from ..world.zones import ZoneId, ZoneLayout
from .force import ForceResolver
from .grant import grant
from .guidance import Guidance, potentials
from .pibt import PibtResolver
from .state import Eviction, RobotState, ZonePlan, by_priority


class Resolver(Protocol):
    name: str

    def decide(self, zone: ZoneId, members: Sequence[RobotState], tick: int) -> ZonePlan:
        """Proposed next cell of every member (its own cell to wait), and
        the evictions the zone asks of others."""
        ...


RESOLVERS = {"pibt": PibtResolver, "force": ForceResolver}


@dataclass(frozen=True)
class PlannerConfig:
    """How a fleet plans; every robot of a fleet must use the same."""

    resolver: str = "pibt"
    seed: int = 0
    # soft one-way corridors: extra cost of a step against the flow (0: off)
    one_way: float = 2.0
    # extra cost of entering a cell where another robot will park (one-shot MAPF)
    goal_penalty: float = 0.5
    # corridor swaps (pibt): back out ahead of a robot met head-on
    swap: bool = True
    # untie knots after this many stuck ticks (pibt; 0: never)
    knot_after: int = 48
    # how many times the window of a knot that resists grows (one cell, one robot each)
    knot_grow: int = 1
    # one-shot MAPF: among equal waiting times, the robot farther from its goal first
    rank_by_distance: bool = True

    @classmethod
    def lifelong(cls, **kw) -> "PlannerConfig":
        """Defaults measured best for lifelong runs (goals change every few
        ticks): guidance only, with firmer one-way aisles (dense traffic
        gains most from them: warehouse_small 800 robots, 6.2 -> 7.8
        errands/step from one_way 2 to 5); corridor swaps and committed
        knot routes cost throughput there (bench/lifelong_bench.py shows it)."""
        return cls(**{"swap": False, "knot_after": 0, "goal_penalty": 0.0, "one_way": 5.0, **kw})

    def __post_init__(self) -> None:
        if self.knot_after < 0 or self.knot_grow < 0:
            raise ValueError("knot_after and knot_grow must be >= 0")
        if self.resolver not in RESOLVERS:
            raise ValueError(
                f"unknown resolver {self.resolver!r}; choose from {', '.join(sorted(RESOLVERS))}"
            )


def make_resolver(
    config: PlannerConfig,
    grid: Grid,
    zones: ZoneLayout,
    distances: Distances,
    goal_cells: Iterable[Cell] = (),
) -> tuple[Resolver, Distances | Guidance]:
    """The resolver, and the potential fields it descends."""
    fields = potentials(grid, distances, config.one_way, goal_cells, config.goal_penalty)
    if config.resolver == "pibt":
        resolver = PibtResolver(
            grid, zones, fields, seed=config.seed, swap=config.swap,
            knot_after=config.knot_after, knot_grow=config.knot_grow,
        )
    else:
        resolver = RESOLVERS[config.resolver](grid, zones, fields, seed=config.seed)
    return resolver, fields


class ZoneGrants(NamedTuple):
    """What one zone decides in a round: robot id -> cell it may enter,
    robot id -> the eviction it asks of the robot, and robot id -> the route
    it commits the robot to (an untied knot)."""

    moves: dict[int, Cell]
    evictions: dict[int, Eviction]
    routes: dict[int, tuple[Cell, ...]]


def zone_grants(
    resolver: Resolver,
    zone: ZoneId,
    members: Sequence[RobotState],
    tick: int,
    owner: Sequence[ZoneId],
    neighbors: Sequence[tuple[Cell, ...]],
    blocked: frozenset[Cell] = frozenset(),
) -> ZoneGrants:
    """Resolve one zone's snapshot and pass the proposals through the grant rule."""
    members = list(members)
    plan = resolver.decide(zone, members, tick)
    order = plan.order if plan.order is not None else by_priority(members)
    moves = grant(zone, members, plan.moves, order, owner, neighbors, blocked)
    return ZoneGrants(moves, plan.evictions, plan.routes)


def merge_evictions(decisions: Sequence[ZoneGrants]) -> dict[int, Eviction]:
    """The strongest eviction asked of each robot this round."""
    out: dict[int, Eviction] = {}
    for d in decisions:
        for robot, ev in d.evictions.items():
            if robot not in out or ev.key > out[robot].key:
                out[robot] = ev
    return out


def choose_move(
    state: RobotState, memberships: Sequence[ZoneId], home: ZoneId, grants: dict[ZoneId, ZoneGrants]
) -> Cell:
    """The one move a robot executes, given the grants of the zones it is in.
    A robot on a committed route takes only its home zone's grant."""
    if home in grants:
        own = grants[home].moves.get(state.robot)
        if own is not None:
            return own
    if state.route:
        return state.cell
    for z in memberships:
        if z != home and z in grants:
            g = grants[z].moves.get(state.robot)
            if g is not None:
                return g
    return state.cell


class FleetStep:
    """All zones of an in-process fleet, one synchronous tick at a time."""

    def __init__(self, grid: Grid, zones: ZoneLayout, resolver: Resolver) -> None:
        self.grid, self.zones, self.resolver = grid, zones, resolver
        self.owner = zones.owner_table
        self.member_of = zones.membership_table
        self.nbr = grid.neighbor_table

    def __call__(self, states: Sequence[RobotState], tick: int) -> "Tick":
        """Every robot's next cell, and what it carries into the next round."""
        by_zone: dict[ZoneId, list[RobotState]] = {}
        for s in states:
            for z in self.member_of[s.cell]:
                by_zone.setdefault(z, []).append(s)
        grants = {
            z: zone_grants(self.resolver, z, members, tick, self.owner, self.nbr)
            for z, members in sorted(by_zone.items())
        }
        moves = [choose_move(s, self.member_of[s.cell], self.owner[s.cell], grants) for s in states]
        decided = [grants[z] for z in sorted(grants)]
        routes = {r: route for d in decided for r, route in d.routes.items()}
        return Tick(moves, merge_evictions(decided), routes)


class Tick(NamedTuple):
    """The outcome of one tick for the whole fleet."""

    moves: list[Cell]
    evictions: dict[int, Eviction]
    routes: dict[int, tuple[Cell, ...]]  # routes committed this tick (first cell = this move)
