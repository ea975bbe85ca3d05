"""A seeded simulated publish/subscribe network: LCM multicast, with faults.

Sans-I/O: no clock and no thread. The caller passes ``now`` (simulated
milliseconds) to :meth:`SimNetwork.send`, gets back one :class:`Delivery` per
copy that will arrive, and schedules them in its own event queue.

What a send does, for each subscriber of the channel (ascending ids):

* a subscriber the partition separates from the sender gets nothing
  (``stats.cut``);
* the sender itself, if subscribed, gets its copy back (LCM loops multicast
  back to the publishing host) after the minimum delay, never lost,
  duplicated or reordered;
* every other copy is lost with probability ``loss`` (``stats.lost``);
  otherwise it arrives after a delay drawn uniformly from ``delay_ms``, plus,
  with probability ``reorder``, an extra delay uniform in
  ``[0, reorder_ms)`` (so it can overtake or be overtaken by copies of later
  or earlier sends), and with probability ``dup`` a second copy arrives a
  fresh link delay after the first (``stats.duplicated``).

Returned order: the first copies in ascending destination order, then the
second copies in ascending destination order; deliver by ``time``.

Determinism: every random number comes from one ``numpy.random.Generator``
(PCG64) seeded by ``seed``: ``fields x n`` numbers per send, a row of ``n``
for each active field (delay, reorder, loss, dup, in that order); the same
sequence of sends gives the same deliveries. A field whose fault is off
draws nothing, so a fault-free link with a fixed delay draws nothing at
all. The numbers are drawn ahead in blocks of ``DRAW_BLOCK`` (one numpy call
per block, not per send): the generator's stream is the same, so the
deliveries are exactly those of one ``random((fields, n))`` call per send.
"""

from __future__ import annotations

import math
import numbers
from bisect import bisect_left
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field
from itertools import compress, repeat
from typing import NamedTuple

import numpy as np

NodeId = int
"""Robots are 0..N-1; the job controller is -1."""

DRAW_BLOCK = 1 << 16  # uniforms drawn ahead at once


@dataclass(frozen=True)
class LinkModel:
    """How the network treats each delivery (a copy to one subscriber)."""

    delay_ms: tuple[float, float] = (1.0, 3.0)
    """Delay range in ms, drawn uniformly per delivery; ``(d, d)`` is fixed."""
    loss: float = 0.0
    """Probability a delivery is dropped."""
    dup: float = 0.0
    """Probability a delivery arrives twice (the second copy later)."""
    reorder: float = 0.0
    """Probability a delivery gets an extra delay of up to ``reorder_ms``."""
    reorder_ms: float = 20.0

    def __post_init__(self) -> None:
        for name in ("loss", "dup", "reorder"):
            p = getattr(self, name)
            if not isinstance(p, numbers.Real) or not 0.0 <= p <= 1.0:
                raise ValueError(f"LinkModel: {name}={p!r} is not a probability in [0, 1]")
        try:
            lo, hi = self.delay_ms
            lo, hi = float(lo), float(hi)
        except (TypeError, ValueError):
            raise ValueError(
                f"LinkModel: delay_ms={self.delay_ms!r} is not a (min, max) pair of ms"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"LinkModel: delay_ms={self.delay_ms!r} is not finite")
        if lo < 0:
            raise ValueError(f"LinkModel: delay_ms={self.delay_ms!r} has a negative delay")
        if hi < lo:
            raise ValueError(f"LinkModel: delay_ms={self.delay_ms!r} is inverted (max < min)")
        object.__setattr__(self, "delay_ms", (lo, hi))
        r = self.reorder_ms
        if not isinstance(r, numbers.Real) or not math.isfinite(r) or r < 0:
            raise ValueError(f"LinkModel: reorder_ms={r!r} is not a finite delay >= 0")


class Delivery(NamedTuple):
    """One copy of a message arriving at ``dst`` at simulated ``time`` (ms)."""

    time: float
    dst: int
    channel: str
    data: bytes


@dataclass
class NetStats:
    """Counters since the network was made.

    ``messages`` and ``bytes`` count sends and their payload bytes;
    ``deliveries`` counts the copies returned (second copies and self
    deliveries included); ``lost``, ``duplicated`` and ``cut`` count copies
    dropped by loss, second copies, and subscribers unreachable through the
    partition. So, over all sends, subscribers reached or not =
    ``deliveries - duplicated + lost + cut``.
    """

    messages: int = 0
    bytes: int = 0
    deliveries: int = 0
    lost: int = 0
    duplicated: int = 0
    cut: int = 0
    sent_msgs: dict[int, int] = field(default_factory=dict)
    sent_bytes: dict[int, int] = field(default_factory=dict)
    heard: dict[str, int] = field(default_factory=dict)  # channel -> copies returned (deliveries by channel)


def _deliveries(times, dsts, channel: str, data: bytes) -> list[Delivery]:
    # tuple.__new__ skips NamedTuple's Python-level __new__: twice as fast.
    return list(map(_tuple_new, repeat(Delivery), zip(times, dsts, repeat(channel), repeat(data))))


_tuple_new = tuple.__new__


class _Targets:
    """The subscribers one sender's group reaches on a channel (cached)."""

    __slots__ = ("ids", "cut", "_array")

    def __init__(self, ids: tuple[int, ...], cut: int) -> None:
        self.ids, self.cut = ids, cut
        self._array: np.ndarray | None = None

    def array(self) -> np.ndarray:
        """``ids`` as a read-only int64 array (made when first asked for)."""
        if self._array is None:
            self._array = np.array(self.ids, dtype=np.int64)
            self._array.flags.writeable = False
        return self._array


class SimNetwork:
    """Seeded simulated publish/subscribe network (see the module docstring)."""

    def __init__(self, seed: int, link: LinkModel = LinkModel()) -> None:
        self._rng = np.random.Generator(np.random.PCG64(seed))
        self._drawn = np.empty(0)  # uniforms drawn ahead; the next unused at _next
        self._drawn_list: list[float] = []  # the same, as floats
        self._next = 0
        self._link = link
        self._subs: dict[str, set[int]] = {}
        self._node_channels: dict[int, set[str]] = {}
        self._sorted: dict[str, tuple[int, ...]] = {}
        # channel -> sender's group -> reachable subscribers
        self._targets: dict[str, dict[int, _Targets]] = {}
        self._group: dict[int, int] | None = None
        self.stats = NetStats()

    # -- subscriptions ---------------------------------------------------

    def subscribe(self, node: int, channel: str) -> None:
        subs = self._subs.setdefault(channel, set())
        if node not in subs:
            subs.add(node)
            self._node_channels.setdefault(node, set()).add(channel)
            self._invalidate(channel)

    def unsubscribe(self, node: int, channel: str) -> None:
        subs = self._subs.get(channel)
        if subs is not None and node in subs:
            subs.discard(node)
            if not subs:
                del self._subs[channel]
            self._node_channels[node].discard(channel)
            self._invalidate(channel)

    def unsubscribe_all(self, node: int) -> None:
        """Drop every subscription of ``node`` (e.g. its process crashed)."""
        for channel in sorted(self._node_channels.pop(node, ())):
            subs = self._subs[channel]
            subs.discard(node)
            if not subs:
                del self._subs[channel]
            self._invalidate(channel)

    def subscribers(self, channel: str) -> tuple[int, ...]:
        """The channel's subscribers, ascending (cached until they change)."""
        ids = self._sorted.get(channel)
        if ids is None:
            ids = tuple(sorted(self._subs.get(channel, ())))
            self._sorted[channel] = ids
        return ids

    def _invalidate(self, channel: str) -> None:
        self._sorted.pop(channel, None)
        self._targets.pop(channel, None)

    # -- link and partition ----------------------------------------------

    @property
    def link(self) -> LinkModel:
        return self._link

    def set_link(self, link: LinkModel) -> None:
        self._link = link

    def partition(self, groups: Sequence[Collection[int]] | None) -> None:
        """Split the network: nodes in different groups cannot reach each other.

        Nodes named in no group form one more group together; ``None`` (or no
        groups) heals the network. A node named in two groups is an error.
        """
        self._targets.clear()
        if not groups:
            self._group = None
            return
        group: dict[int, int] = {}
        for g, members in enumerate(groups):
            for node in members:
                if group.setdefault(node, g) != g:
                    raise ValueError(f"partition: node {node} is in more than one group")
        self._group = group

    def reachable(self, a: int, b: int) -> bool:
        group = self._group
        if group is None or a == b:
            return True
        return group.get(a, -1) == group.get(b, -1)

    def _reached(self, channel: str, src: int) -> _Targets:
        group = self._group
        g = -1 if group is None else group.get(src, -1)
        by_group = self._targets.get(channel)
        if by_group is None:
            by_group = self._targets[channel] = {}
        targets = by_group.get(g)
        if targets is None:
            subs = self.subscribers(channel)
            if group is None:
                ids = subs
            else:
                ids = tuple(n for n in subs if group.get(n, -1) == g)
            targets = _Targets(ids, len(subs) - len(ids))
            by_group[g] = targets
        return targets

    # -- sending ---------------------------------------------------------

    def _take(self, k: int) -> tuple[int, int]:
        """Positions of the generator's next ``k`` uniforms in the drawn block."""
        start, end = self._next, self._next + k
        if end > len(self._drawn):
            self._draw_ahead(k)
            start, end = 0, k
        self._next = end
        return start, end

    def _uniforms(self, k: int) -> np.ndarray:
        """The generator's next ``k`` uniforms on [0, 1) (a read-only view)."""
        start, end = self._take(k)
        return self._drawn[start:end]

    def _uniform_list(self, k: int) -> list[float]:
        """As :meth:`_uniforms`, as a list of floats (for a few receivers)."""
        start, end = self._take(k)
        return self._drawn_list[start:end]

    def _draw_ahead(self, k: int) -> None:
        """Keep the numbers not used yet and draw a new block (at least ``k``) after them."""
        self._drawn = np.concatenate((self._drawn[self._next:], self._rng.random(max(DRAW_BLOCK, k))))
        self._drawn.flags.writeable = False
        self._drawn_list = self._drawn.tolist()
        self._next = 0

    def send(self, now: float, src: int, channel: str, data: bytes) -> list[Delivery]:
        """Publish ``data`` on ``channel``; the copies that will arrive."""
        times, dsts = self.send_arrays(now, src, channel, data)
        return _deliveries(times, dsts, channel, data)

    def send_arrays(self, now: float, src: int, channel: str, data: bytes) -> tuple[list[float], Sequence[int]]:
        """As :meth:`send` (the same draws and counts), the copies as their
        arrival times and destinations, in the same order: no tuple per copy
        for a caller that drops most of them."""
        copies = self._copies(now, src, channel, data, False)
        heard = self.stats.heard
        heard[channel] = heard.get(channel, 0) + len(copies[0])
        return copies

    def send_numpy(self, now: float, src: int, channel: str, data: bytes) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`send_arrays` (the same draws, counts and order), as numpy
        arrays (float64 times, int64 destinations): for a fan-out to a whole
        fleet whose copies the caller mostly drops."""
        copies = self._copies(now, src, channel, data, True)
        heard = self.stats.heard
        heard[channel] = heard.get(channel, 0) + len(copies[0])
        return copies

    def _copies(self, now: float, src: int, channel: str, data: bytes, arrays: bool):
        stats = self.stats
        size = len(data)
        stats.messages += 1
        stats.bytes += size
        stats.sent_msgs[src] = stats.sent_msgs.get(src, 0) + 1
        stats.sent_bytes[src] = stats.sent_bytes.get(src, 0) + size

        targets = self._reached(channel, src)
        stats.cut += targets.cut
        ids = targets.ids
        n = len(ids)
        if n == 0:
            return (np.empty(0), np.empty(0, dtype=np.int64)) if arrays else ([], ())
        link = self._link
        lo, hi = link.delay_ms
        span = hi - lo
        first = now + lo
        if span == 0.0 and link.loss == 0.0 and link.dup == 0.0 and link.reorder == 0.0:
            stats.deliveries += n
            return (np.full(n, first), targets.array()) if arrays else ([first] * n, ids)

        i = bisect_left(ids, src)
        me = i if i < n and ids[i] == src else -1
        if not arrays and link.reorder == 0.0 and link.loss == 0.0 and link.dup == 0.0:
            # a delay only (the fault-free link): in Python, the same numbers
            # and arithmetic as the arrays below (u * span, then + first)
            time_list = [x * span + first for x in self._uniform_list(n)]
            if me >= 0:
                time_list[me] = first
            stats.deliveries += n
            return time_list, ids
        # One draw for every active field, one row each: delay, reorder, loss, dup.
        rows = (span > 0.0) + (link.reorder > 0.0) + (link.loss > 0.0) + (link.dup > 0.0)
        u = self._uniforms(rows * n).reshape(rows, n)
        row = 0
        if span > 0.0:
            times = u[0] * span
            times += first
            row = 1
        else:
            times = np.full(n, first)
        if link.reorder > 0.0:
            r = u[row]
            row += 1
            # r / p is uniform on [0, 1) given r < p: one number per delivery.
            times += np.where(r < link.reorder, r * (link.reorder_ms / link.reorder), 0.0)
        if me >= 0:
            times[me] = first
        keep = None
        if link.loss > 0.0:
            keep = u[row] >= link.loss
            row += 1
            if me >= 0:
                keep[me] = True
        if arrays:
            out_t, out_d = (times, targets.array()) if keep is None else (times[keep], targets.array()[keep])
        elif keep is None:
            out_t, out_d = times.tolist(), ids
        else:
            kept = keep.tolist()
            out_t, out_d = list(compress(times.tolist(), kept)), list(compress(ids, kept))
        if keep is not None:
            stats.lost += n - len(out_t)
        if link.dup > 0.0:
            d = u[row]
            twice = d < link.dup
            if keep is not None:
                twice &= keep
            if me >= 0:
                twice[me] = False
            again = np.flatnonzero(twice)
            if len(again):
                later = times[again] + lo + span * (d[again] / link.dup)
                if arrays:
                    out_t = np.concatenate((out_t, later))
                    out_d = np.concatenate((out_d, targets.array()[again]))
                else:
                    out_t = list(out_t) + later.tolist()
                    out_d = list(out_d) + [ids[j] for j in again.tolist()]
                stats.duplicated += len(again)
        stats.deliveries += len(out_t)
        return out_t, out_d
