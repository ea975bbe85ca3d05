"""Two buses as one: some channels on one, the rest on the other.

The world serves its HAL channels on LCM, whatever the fleet runs on; to
watch the fleet's own traffic (tick acks, leader assignments, heartbeats:
its invariant monitor) over Cyclone DDS it takes those channels from a
second transport. Publishing goes to the primary bus.
"""

from __future__ import annotations

import select
from collections.abc import Iterable

from .base import Received, Transport


class Split(Transport):
    scheme = ()

    def __init__(self, primary: Transport, other: Transport, channels: Iterable[str]) -> None:
        super().__init__(primary.url)
        self.primary, self.other = primary, other
        self.on_other = frozenset(channels)
        self.stats = primary.stats  # (the other's: other.stats)
        self._poll = select.epoll()
        for t in (primary, other):
            self._poll.register(t.fileno(), select.EPOLLIN)

    def _bus(self, channel: str) -> Transport:
        return self.other if channel in self.on_other else self.primary

    def publish(self, channel: str, data: bytes) -> None:
        self.primary.publish(channel, data)

    def subscribe(self, channel: str) -> None:
        self._bus(channel).subscribe(channel)

    def unsubscribe(self, channel: str) -> None:
        self._bus(channel).unsubscribe(channel)

    def fileno(self) -> int:
        return self._poll.fileno()  # readable while either bus is

    def receive(self, timeout_s: float = 0.0) -> list[Received]:
        out = self.primary.receive(0.0) + self.other.receive(0.0)
        if not out and timeout_s > 0 and self._poll.poll(timeout_s):
            out = self.primary.receive(0.0) + self.other.receive(0.0)
        return out

    def close(self) -> None:
        self._poll.close()
        self.primary.close()
        self.other.close()
