"""Recording a launch whole: one ``lcm-logger`` per port, merged into one log.

With ``zone_ports=1`` (the default of an isolated launch) channels travel
on ports by audience (``transport/ports.py``), and ``lcm-logger`` hears one
port. So a launch runs a logger on each port the fleet uses, each
into its own part, and merges the parts by receive time into the one log
asked for: lcm-logger's format, so ``lcm-logplayer``, ``lcm-spy`` and
``dirac viz`` read it as they read any recording (played back, it all goes
out on the one port it is played to).
"""

from __future__ import annotations

import heapq
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import NamedTuple

import lcm

from ..transport.lcm import zone_port_urls
from ..transport.ports import HAL_FB_PORTS, offsets

EVENT_HEADER = 28  # an lcm log event: sync word, number, time, channel and data lengths


def logger_urls(url: str, zones: int, robots: int = HAL_FB_PORTS) -> list[str]:
    """The URLs whose traffic makes up the run: ``url`` itself, or with
    zone ports every port of the plan for ``zones`` zones and ``robots`` robots."""
    at = zone_port_urls(url)
    if at is None:
        return [url]
    return [at(off) for off in offsets(zones, robots)]


class Merged(NamedTuple):
    events: int  # written to the log
    truncated: list[str]  # parts whose last event was cut off (a logger killed mid-write): "path at byte N of M"


def _events(path: Path, part: int, truncated: list[str]) -> Iterator[tuple[int, int, int, str, bytes]]:
    """A part's events as (utime, part, its own order, channel, data): the
    merge's sort key first. A part cut off mid-event yields what is whole
    and is named in ``truncated``."""
    if not path.exists() or path.stat().st_size == 0:
        return  # a port nothing was said on (or its logger never started)
    log = lcm.EventLog(str(path), "r")
    whole = 0  # bytes of the events read (lcm's reader skips a cut-off one silently)
    try:
        for k, ev in enumerate(log):
            whole += EVENT_HEADER + len(ev.channel) + len(ev.data)
            yield ev.timestamp, part, k, ev.channel, ev.data
        if whole < log.size():
            truncated.append(f"{path} at byte {whole} of {log.size()}")
    finally:
        log.close()


def merge_logs(parts: Sequence[Path], out: Path) -> Merged:
    """Write the events of ``parts`` to ``out`` in receive-time order (ties:
    the part listed first, then each part's own order)."""
    truncated: list[str] = []
    streams = [_events(p, i, truncated) for i, p in enumerate(parts)]
    out.parent.mkdir(parents=True, exist_ok=True)  # (as lcm-logger does)
    log = lcm.EventLog(str(out), "w", overwrite=True)
    n = 0
    try:
        for t, _, _, ch, data in heapq.merge(*streams):
            log.write_event(t, ch, data)
            n += 1
    finally:
        log.close()
    return Merged(n, truncated)


__all__ = ["Merged", "logger_urls", "merge_logs"]
