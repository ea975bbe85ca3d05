"""What a role returns: messages to publish and commands for the HAL.

Roles never touch a socket or a clock: the runtime (or the simulator)
publishes ``Publish`` outputs, hands ``Move`` to the robot's HAL, and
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


class Subscribe(NamedTuple):
    channel: str


class Unsubscribe(NamedTuple):
    channel: str


Output = Union[Publish, Move, Subscribe, Unsubscribe]


def publish(channel: str, msg) -> Publish:
    return Publish(channel, msg.encode())
