"""What the resolver sees of a robot, its priority, and seeded tie-breaks.

A zone's resolver is a pure function of the agreed snapshot: the members'
``RobotState`` (a subset of ``agent_state_t``), the tick and the seed. Every
member of the zone runs it and gets the same answer.
"""

from __future__ import annotations

from typing import NamedTuple

from ..world.grid import Cell

NO_GOAL = -1
_MASK = (1 << 64) - 1


Key = tuple[int, int, int, int, int, int]


class ZonePlan(NamedTuple):
    """A zone's decision: every member's proposed next cell (its own cell to
    wait), and the evictions it asks of other zones, by robot id."""

    moves: list[Cell]
    evictions: dict[int, "Eviction"]
    routes: dict[int, tuple[Cell, ...]] = {}  # knots untied this round, by robot id
    order: list[int] | None = None  # member indices by priority, if the resolver ranked them


class Eviction(NamedTuple):
    """A zone could not make room for a pusher because the robot in the way
    can only escape into another zone's cell. The robot carries the request
    in its next state; the owner of ``cell`` then pushes it there with the
    pusher's priority: priority inheritance across zones, one tick late."""

    cell: Cell
    key: Key


class RobotState(NamedTuple):
    """A zone member as the snapshot records it."""

    robot: int
    cell: Cell
    goal: Cell = NO_GOAL  # NO_GOAL: it just holds its cell
    job_priority: int = 0
    waiting: int = 0  # ticks since it was last at its goal or got a new one
    stuck: int = 0  # consecutive ticks it wanted to move and did not
    evict: Eviction | None = None  # asked last round to step into evict.cell
    route: tuple[Cell, ...] = ()  # committed cells for the next ticks (an untied knot)
    rank: int = 0  # static tie-break before the id (one-shot MAPF: distance at the start)


def target(s: RobotState) -> Cell:
    """Where the robot wants to be: its goal, or where it stands."""
    return s.cell if s.goal == NO_GOAL else s.goal


COMMITTED = 1 << 30  # robots on a committed route outrank every other


def own_key(s: RobotState) -> Key:
    """The robot's own rank: (job priority, waiting time, static rank, lower
    id); robots on a committed route come first."""
    lead = s.job_priority + (COMMITTED if s.route else 0)
    return (lead, s.waiting, s.rank, -s.robot, 1, -s.robot)


def priority(s: RobotState) -> Key:
    """Total order, highest first: its own rank, or the rank it inherited
    with an eviction (just below the pusher's own)."""
    own = own_key(s)
    if s.evict is not None and s.evict.key > own:
        return s.evict.key
    return own


def inherited(key: Key, robot: int) -> Key:
    """The rank an evicted robot carries into the next round: just below the
    pusher's rank *then*, when every waiting time has grown by one tick."""
    return (key[0], key[1] + 1, key[2], key[3], 0, -robot)


def by_priority(states: list[RobotState]) -> list[int]:
    """Indices of ``states``, highest priority first."""
    return sorted(range(len(states)), key=lambda k: priority(states[k]), reverse=True)


def tie_hash(seed: int, tick: int, robot: int) -> int:
    """The per-robot, per-tick tie-break word: one multiply-xorshift round of
    a linear combination (cheaper than ``mix``; its low 20 bits are what the
    resolvers use, and they are well mixed)."""
    h = (seed * 0x9E3779B97F4A7C15 + tick * 0xC2B2AE3D27D4EB4F + robot * 0x165667B19E3779F9) & _MASK
    h = (h ^ (h >> 31)) * 0xBF58476D1CE4E5B9 & _MASK
    return h ^ (h >> 29)


def mix(*words: int) -> int:
    """A 64-bit hash of integers (splitmix64 chained): the seeded generator
    keyed by (seed, robot, tick) that DESIGN §2 asks for, cheap enough to
    call once per robot per tick."""
    h = 0x9E3779B97F4A7C15
    for w in words:
        h = (h ^ (w & _MASK)) * 0xBF58476D1CE4E5B9 & _MASK
        h = (h ^ (h >> 31)) * 0x94D049BB133111EB & _MASK
        h ^= h >> 29
    return h
