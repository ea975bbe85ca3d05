"""LCM as a Transport: ``udpm://`` (multicast), ``memq://`` (in-process),
``file://`` (``mode=r``: replay a log; ``mode=w``: write one), ``tcpq://``
(clients of an LCM TCPService hub).

Subscriptions are exact channel names: LCM takes a regex, so the name is
escaped and anchored (``DIRAC_Z1_TICK`` must not also receive
``DIRAC_Z1_TICK_ACK``). What arrives is checked only for what the bus
itself can tell: at least an 8-byte fingerprint, and a fingerprint of one
of our types; the rest is the node's strict decoding. Nothing raised by a
datagram leaves :meth:`receive`: it is dropped and counted by reason.
"""

from __future__ import annotations

import re
import select
import time
from urllib.parse import parse_qs, urlsplit

import lcm

import dirac_msgs

from .base import Received, Transport, TransportError

FINGERPRINT_BYTES = 8


def known_fingerprints() -> frozenset[bytes]:
    """The 8-byte fingerprints of every generated dirac_msgs type."""
    out = set()
    for name in dir(dirac_msgs):
        cls = getattr(dirac_msgs, name)
        fp = getattr(cls, "_get_packed_fingerprint", None)
        if callable(fp):
            out.add(bytes(fp()))
    return frozenset(out)


_KNOWN = known_fingerprints()


def exact(channel: str) -> str:
    """The LCM regex that matches ``channel`` and nothing else."""
    return "^" + re.escape(channel) + "$"


class LcmTransport(Transport):
    scheme = ("udpm", "memq", "file", "tcpq")

    def __init__(self, url: str, check_fingerprint: bool = True) -> None:
        super().__init__(url)
        parts = urlsplit(url)
        if parts.scheme not in self.scheme:
            raise TransportError(f"not an LCM URL: {url!r}")
        self.replay = parts.scheme == "file" and parse_qs(parts.query).get("mode", ["r"])[0] == "r"
        self.eof = False
        self.check = check_fingerprint
        try:
            self.lc = lcm.LCM(url)
        except Exception as e:  # lcm raises RuntimeError / IOError with no detail
            raise TransportError(f"cannot open LCM {url!r}: {e}") from e
        self.subs: dict[str, object] = {}
        self.inbox: list[Received] = []
        self.closed = False

    # ----------------------------------------------------------- sending
    def publish(self, channel: str, data: bytes) -> None:
        try:
            self.lc.publish(channel, data)
        except Exception:  # e.g. EPERM from an nftables output drop: a lost datagram
            self.stats.dropped["send_error"] += 1
            return
        self.stats.published += 1
        self.stats.bytes_published += len(data)

    # ----------------------------------------------------------- subscriptions
    def subscribe(self, channel: str) -> None:
        if channel not in self.subs:
            self.subs[channel] = self.lc.subscribe(exact(channel), self._on_message)

    def unsubscribe(self, channel: str) -> None:
        sub = self.subs.pop(channel, None)
        if sub is not None:
            self.lc.unsubscribe(sub)

    # ----------------------------------------------------------- receiving
    def _on_message(self, channel: str, data: bytes) -> None:
        try:
            data = bytes(data)
            if len(data) < FINGERPRINT_BYTES:
                self.stats.dropped["truncated"] += 1
            elif self.check and data[:FINGERPRINT_BYTES] not in _KNOWN:
                self.stats.dropped["fingerprint"] += 1
            elif channel not in self.subs:
                self.stats.dropped["unsubscribed"] += 1  # (queued before an unsubscribe)
            else:
                self.inbox.append(Received(channel, data))
        except Exception:
            self.stats.dropped["handler"] += 1

    def fileno(self) -> int:
        return self.lc.fileno()

    def receive(self, timeout_s: float = 0.0) -> list[Received]:
        """Everything pending; waits up to ``timeout_s`` for the first."""
        if self.closed or self.eof:
            return []
        deadline = time.monotonic() + max(0.0, timeout_s)
        wait = max(0.0, timeout_s)
        while True:
            if self.replay:
                self._handle_file(wait)
            elif self._readable(wait):
                self._drain()
            if self.inbox or self.eof or time.monotonic() >= deadline:
                break
            wait = max(0.0, deadline - time.monotonic())
        out, self.inbox = self.inbox, []
        self.stats.received += len(out)
        return out

    def _readable(self, timeout_s: float) -> bool:
        try:
            r, _, _ = select.select([self.lc.fileno()], [], [], timeout_s)
        except (OSError, ValueError):
            return False
        return bool(r)

    def _drain(self, limit: int = 4096) -> None:
        """Handle every datagram already there (bounded: a flood cannot starve the caller)."""
        for _ in range(limit):
            try:
                self.lc.handle_timeout(0)
            except Exception:
                self.stats.dropped["receive_error"] += 1
            if not self._readable(0.0):
                return

    def _handle_file(self, timeout_s: float) -> None:
        """A log replay: one event per handle; the end of the log raises OSError."""
        try:
            self.lc.handle_timeout(max(1, int(timeout_s * 1000)))
        except OSError:
            self.eof = True
        except Exception:
            self.stats.dropped["receive_error"] += 1

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        for ch in list(self.subs):
            self.unsubscribe(ch)
        self.lc = None  # the C instance is freed with the object
