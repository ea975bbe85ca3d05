"""What a role returns: messages to publish and commands for the HAL.

Roles never touch a socket or a clock: the runtime (or the simulator)
publishes ``Publish`` outputs, hands ``Move`` to the robot's HAL, writes
``Persist`` to stable storage before handling what follows it, and
changes subscriptions on ``Subscribe``/``Unsubscribe``.
"""

from __future__ import annotations

from typing import NamedTuple, Union

from ..world.grid import Cell


class Publish(NamedTuple):
    channel: str
    data: bytes  # an encoded LCM message


class Move(NamedTuple):
    """Be at ``cell`` at the end of ``tick`` (``cell`` == the current cell: wait)."""

    robot: int
    tick: int
    cell: Cell


class Persist(NamedTuple):
    """Write ``value`` under ``key`` to stable storage before handling the
    outputs after it; a restarted robot's node is built from what was
    written (Raft's currentTerm/votedFor and log). Keys: ``vote`` (without
    it a restarted robot could vote twice in one super-leader term),
    ``agent`` (its last tick and the snapshots it executed), ``zone/Z``
    (the snapshots it decided as zone Z's leader): a zone's agreed state,
    jobs included, survives its only holder's power cycle."""

    key: str
    value: object  # an immutable record; the runtime chooses the encoding


class Subscribe(NamedTuple):
    channel: str


class Unsubscribe(NamedTuple):
    channel: str


Output = Union[Publish, Move, Persist, Subscribe, Unsubscribe]


def publish(channel: str, msg) -> Publish:
    return Publish(channel, msg.encode())
