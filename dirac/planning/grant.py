"""The grant rule of DESIGN §3, applied by one zone to proposed moves.

A zone grants a move into cell X only if it owns X, and:

* at most one robot gets X (the highest in priority order);
* never into a swap;
* never around a rotation cycle (robots enter a cell only after its
  occupant has left, so a ring would wait forever);
* into an occupied X only if the occupant is granted its move out in the
  same decision, by the same zone.

A robot that is not granted stays, so a move into its cell is not granted
either: validity follows each chain of followers to its end.
"""

from __future__ import annotations

from typing import Collection, Sequence

from ..world.grid import Cell
from ..world.zones import ZoneId
from .state import RobotState

_UNKNOWN, _OPEN, _GRANTED, _DENIED = 0, 1, 2, 3


def grant(
    zone: ZoneId,
    members: Sequence[RobotState],
    proposed: Sequence[Cell],
    order: Sequence[int],
    owner: Sequence[ZoneId],
    neighbors: Sequence[tuple[Cell, ...]],
    blocked: Collection[Cell] = (),
) -> dict[int, Cell]:
    """Robot id -> granted cell, for the members whose proposed move passes.

    ``order`` ranks member indices, highest priority first; ``blocked``
    are cells that stay occupied whatever happens (members declared dead).
    """
    cells = [m.cell for m in members]
    claimant: dict[Cell, int] = {}
    for k in order:
        t = proposed[k]
        if t == cells[k] or owner[t] != zone or t not in neighbors[cells[k]]:
            continue
        if t not in claimant and t not in blocked:
            claimant[t] = k
    movers = set(claimant.values())
    occupant = {c: k for k, c in enumerate(cells)}
    state = [_UNKNOWN] * len(members)
    for k in movers:
        if state[k] == _UNKNOWN:
            _resolve_chain(k, proposed, occupant, movers, state)
    return {members[k].robot: proposed[k] for k in sorted(movers) if state[k] == _GRANTED}


def _resolve_chain(
    k: int,
    proposed: Sequence[Cell],
    occupant: dict[Cell, int],
    movers: set[int],
    state: list[int],
) -> None:
    """Follow k -> occupant of its target -> ... and settle the whole chain."""
    chain = []
    while True:
        if k not in movers:
            ok = False  # the occupant stays
            break
        if state[k] in (_GRANTED, _DENIED):
            ok = state[k] == _GRANTED
            break
        if state[k] == _OPEN:
            ok = False  # a ring (a swap is a ring of two)
            break
        state[k] = _OPEN
        chain.append(k)
        nxt = occupant.get(proposed[k])
        if nxt is None:
            ok = True  # the chain ends in a free cell
            break
        k = nxt
    for j in chain:
        state[j] = _GRANTED if ok else _DENIED
