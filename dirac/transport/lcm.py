"""LCM as a Transport: ``udpm://`` (multicast), ``memq://`` (in-process),
``file://`` (``mode=r``: replay a log; ``mode=w``: write one), ``tcpq://``
(clients of an LCM TCPService hub).

``udpm://GROUP:PORT?...&zone_ports=1``: each channel on the port of its
audience (``ports.py``: the fleet-wide channels, what goes to the
super-leader, to the controller, the world's HAL channels, and each zone's
traffic to its members, to its leader and between leaders). A socket is
opened on a port only when something there is subscribed, and closed when
the last subscription there goes, so a robot receives what it listens to,
not the whole fleet's traffic (LCM's receive thread reads every datagram of
its port, and a publish is copied to every socket on it). lcm-logger and
lcm-spy listen on one port: ``dirac launch --record`` runs a logger per
port and merges their logs (``runtime/recorder.py``).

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
from collections.abc import Callable
from urllib.parse import parse_qs, urlsplit

import lcm

import dirac_msgs

from .base import Received, Transport, TransportError
from .ports import offsets, port_offset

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


def udpm_base_port(url: str) -> tuple[str, int]:
    """(group, port) of a udpm URL (LCM's default port when none is given)."""
    host, _, port = urlsplit(url).netloc.partition(":")
    return host, int(port or 7667)


def zone_port_urls(url: str) -> Callable[[int], str] | None:
    """port offset -> its URL, for a ``zone_ports=1`` udpm URL; None otherwise."""
    parts = urlsplit(url)
    query = parse_qs(parts.query)
    if query.get("zone_ports", ["0"])[0] in ("0", ""):
        return None
    if parts.scheme != "udpm":
        raise TransportError(f"zone_ports is for udpm:// only: {url!r}")
    host, base = udpm_base_port(url)
    rest = "&".join(f"{k}={v[0]}" for k, v in sorted(query.items()) if k != "zone_ports")
    return lambda off: f"udpm://{host}:{base + off}" + (f"?{rest}" if rest else "")


def udpm_ports(url: str, zones: int, robots: int) -> tuple[int, int]:
    """The lowest and highest UDP port a fleet of ``zones`` zones and ``robots``
    robots uses on a udpm URL (every port of the plan with ``zone_ports=1``)."""
    if urlsplit(url).scheme != "udpm":
        raise TransportError(f"not a udpm:// URL: {url!r}")
    base = udpm_base_port(url)[1]
    hi = base + (max(offsets(zones, robots)) if zone_port_urls(url) else 0)
    if hi > 65535:
        raise TransportError(f"{zones} zones on {url!r} need ports {base}-{hi}, past 65535: a lower base port")
    return base, hi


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
        self.zoned = zone_port_urls(url)
        self._poll = select.epoll()
        self.lcs: dict[int, object] = {}  # port offset (0 unzoned) -> its LCM instance
        self.by_fd: dict[int, object] = {}  # a listening instance's fileno -> the instance (what epoll reports)
        self.listeners: dict[int, int] = {}  # port offset -> subscriptions there
        self.subs: dict[str, tuple[int, object, object]] = {}  # channel -> (offset, instance, subscription)
        self.inbox: list[Received] = []
        self.closed = False
        self.lc = self._instance(0)
        if self.zoned is None and not self.replay and parts.scheme != "file":
            self._listen(0)  # (one instance: its socket is the transport's fileno anyway)

    def _instance(self, off: int):
        """The LCM instance of the port at ``off``, opened when first needed (to
        publish, it opens no receiving socket: lc.fileno() would)."""
        lc = self.lcs.get(off)
        if lc is None:
            url = self.url if self.zoned is None else self.zoned(off)
            try:
                lc = lcm.LCM(url)
            except Exception as e:  # lcm raises RuntimeError / IOError with no detail
                raise TransportError(f"cannot open LCM {url!r}: {e}") from e
            self.lcs[off] = lc
        return lc

    def _listen(self, off: int) -> None:
        lc = self.lcs[off]
        if off not in self.listeners:
            self.listeners[off] = 0
            fd = lc.fileno()  # (opens the port's receiving socket)
            self.by_fd[fd] = lc
            self._poll.register(fd, select.EPOLLIN)

    def _unlisten(self, off: int) -> None:
        """The last subscription on a zone port is gone: close its socket (LCM
        has no close: the instance goes when nothing holds it)."""
        if self.zoned is None or off not in self.listeners or self.listeners[off] > 0:
            return
        lc = self.lcs.pop(off)
        del self.listeners[off]
        for fd, inst in list(self.by_fd.items()):
            if inst is lc:
                self._poll.unregister(fd)
                del self.by_fd[fd]

    def _offset(self, channel: str) -> int:
        return 0 if self.zoned is None else port_offset(channel)

    # ----------------------------------------------------------- sending
    def publish(self, channel: str, data: bytes) -> None:
        try:
            self._instance(self._offset(channel)).publish(channel, data)
        except Exception:  # e.g. EPERM from an nftables output drop: a lost datagram
            self.stats.dropped["send_error"] += 1
            return
        self.stats.published += 1
        self.stats.bytes_published += len(data)
        self.stats.sent[channel] += 1

    # ----------------------------------------------------------- subscriptions
    def subscribe(self, channel: str) -> None:
        if channel in self.subs:
            return
        off = self._offset(channel)
        lc = self._instance(off)
        sub = lc.subscribe(exact(channel), self._on_message)
        self.subs[channel] = (off, lc, sub)
        if not self.replay and self.url.partition("://")[0] != "file":
            self._listen(off)
            self.listeners[off] += 1

    def unsubscribe(self, channel: str) -> None:
        got = self.subs.pop(channel, None)
        if got is None:
            return
        off, lc, sub = got
        lc.unsubscribe(sub)
        if off in self.listeners:
            self.listeners[off] -= 1
            self._unlisten(off)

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
        if self.zoned is None and (self.replay or self.url.startswith("file")):
            return self.lc.fileno()
        return self._poll.fileno()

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
        return self.stats.count(out)

    def _readable(self, timeout_s: float) -> bool:
        try:
            r, _, _ = select.select([self.fileno()], [], [], timeout_s)
        except (OSError, ValueError):
            return False
        return bool(r)

    def _drain(self, limit: int = 4096) -> None:
        """Handle every datagram already there (bounded: a flood cannot
        starve the caller): one epoll_wait over every instance per message
        handled (a select per instance and message cost 5 system calls each)."""
        by_fd = self.by_fd
        for _ in range(limit):
            try:
                ready = self._poll.poll(0)
            except (OSError, ValueError):
                return
            if not ready:
                return
            for fd, _ in ready:
                try:
                    by_fd[fd].handle_timeout(0)
                except Exception:
                    self.stats.dropped["receive_error"] += 1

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
        self._poll.close()
        self.lc, self.lcs, self.by_fd, self.listeners = None, {}, {}, {}  # the C instances are freed with the objects
