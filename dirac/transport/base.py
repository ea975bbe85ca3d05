"""The transport interface: a publish/subscribe bus of encoded LCM messages.

Every backend (LCM's providers, Cyclone DDS) carries the same thing: a
channel name (``DIRAC_Z4_DB_UPDATE``) and the message's LCM encoding. The
roles never see a transport; the runtime (``dirac.runtime``) moves bytes
between a transport and a sans-I/O node.

A transport never raises on what arrives: a datagram it cannot take (a
truncated frame, a body its backend cannot map) is dropped and counted in
``stats.dropped`` by reason; strict decoding of the payload itself is the
node's (``dirac.protocol.wire``), which counts its own rejects.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import Counter
from dataclasses import dataclass, field
from typing import ClassVar, NamedTuple


class Received(NamedTuple):
    channel: str
    data: bytes


class TransportError(OSError):
    """A transport that cannot be opened (a bad URL, no such provider, a socket error)."""


@dataclass
class TransportStats:
    published: int = 0
    received: int = 0
    dropped: Counter = field(default_factory=Counter)  # reason -> count
    bytes_published: int = 0  # payload bytes (backends that count them)
    sent: Counter = field(default_factory=Counter)  # channel -> published
    heard: Counter = field(default_factory=Counter)  # channel -> received (handed to the caller)

    def count(self, out: list[Received]) -> list[Received]:
        """``out`` handed to the caller: counted, in all and by channel."""
        self.received += len(out)
        for r in out:
            self.heard[r.channel] += 1
        return out

    def as_dict(self) -> dict:
        return {"published": self.published, "received": self.received, "dropped": dict(sorted(self.dropped.items())),
                "bytes_published": self.bytes_published,
                "sent": dict(sorted(self.sent.items())), "heard": dict(sorted(self.heard.items()))}


class Transport(ABC):
    """One endpoint on the bus. ``url`` is the backend's own address string
    (``udpm://239.255.76.67:7667?ttl=0``, ``memq://``, ``file:///tmp/run.log?mode=r``,
    ``dds://?domain=0``)."""

    scheme: ClassVar[tuple[str, ...]]  # the URL schemes this backend takes

    def __init__(self, url: str) -> None:
        self.url = url
        self.stats = TransportStats()

    @abstractmethod
    def publish(self, channel: str, data: bytes) -> None:
        """Send ``data`` on ``channel`` (best effort: a lost datagram is the protocol's business)."""

    @abstractmethod
    def subscribe(self, channel: str) -> None:
        """Receive ``channel`` (an exact name, not a pattern); idempotent."""

    @abstractmethod
    def unsubscribe(self, channel: str) -> None:
        """Stop receiving ``channel``; idempotent."""

    @abstractmethod
    def fileno(self) -> int:
        """A descriptor that is readable when :meth:`receive` has something (for ``select``)."""

    @abstractmethod
    def receive(self, timeout_s: float = 0.0) -> list[Received]:
        """Everything that has arrived on subscribed channels, in arrival order,
        waiting up to ``timeout_s`` for the first; ``[]`` when nothing came."""

    def close(self) -> None:
        """Release the backend's sockets and threads; idempotent."""

    def __enter__(self) -> "Transport":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
