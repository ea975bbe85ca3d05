"""LCM logs in and out: reading a recorded run (``lcm-logger``, ``dirac launch
--record``, ``dirac sim --record``) with a clear account of what is wrong
with a bad or truncated file, and writing one from the simulator.

A log may carry the run's scenario (map, zones, overlap) as JSON on
``SCENARIO_CHANNEL``: ``dirac sim --record`` writes it first, so the viewer
needs no options; a log without it is drawn with the options given (the
paper's map and 3x3 zones by default)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import lcm

SCENARIO_CHANNEL = "DIRAC_VIZ_SCENARIO"
RECORD_HEADER = 28  # magic, event number, timestamp, channel and data lengths


class Event(NamedTuple):
    t_ms: float  # since the log's first event
    channel: str
    data: bytes


@dataclass
class LogRead:
    events: list[Event]
    problem: str | None  # None: every byte of the file is a complete event
    scenario: dict | None  # the SCENARIO_CHANNEL event's JSON, if any
    path: str


class LogError(ValueError):
    """Not an LCM log at all (or unreadable)."""


def read_log(path: str | Path) -> LogRead:
    """Every complete event of the log; ``problem`` says how much is missing
    or unreadable when the events do not account for the whole file."""
    path = str(path)
    try:
        size = os.path.getsize(path)
        log = lcm.EventLog(path, "r")
    except OSError as e:
        raise LogError(f"cannot open log {path}: {e}") from None
    events: list[Event] = []
    scenario, used, t0 = None, 0, None
    for ev in log:
        used += RECORD_HEADER + len(ev.channel.encode()) + len(ev.data)
        if t0 is None:
            t0 = ev.timestamp
        t = (ev.timestamp - t0) / 1000.0
        if ev.channel == SCENARIO_CHANNEL:
            scenario = _scenario(ev.data)
            continue
        events.append(Event(t, ev.channel, bytes(ev.data)))
    log.close()
    if size == 0:
        raise LogError(f"{path}: empty file, not an LCM log")
    if used == 0:
        raise LogError(f"{path}: not an LCM log (no complete event in its {size} bytes)")
    problem = None
    if used != size:
        problem = (f"{path}: truncated or corrupt: {size - used} of its {size} bytes are not complete events "
                   f"(showing the {len(events)} events read)")
    return LogRead(events, problem, scenario, path)


def no_dirac(log: LogRead) -> str | None:
    """Why there is nothing to draw in the log (None: it has DiRAC traffic)."""
    from ..protocol.wire import parse_channel

    channels: set[str] = set()
    for ev in log.events:
        if ev.channel.startswith("DIRAC_HAL_"):
            return None
        try:
            parse_channel(ev.channel)
            return None
        except KeyError:
            channels.add(ev.channel)
    if not log.events:
        return f"{log.path}: no events besides the scenario"
    names = ", ".join(sorted(channels)[:5]) + (" ..." if len(channels) > 5 else "")
    return f"{log.path}: no DiRAC messages ({len(log.events)} events on other channels: {names})"


def _scenario(data: bytes) -> dict | None:
    try:
        d = json.loads(data.decode())
    except (UnicodeDecodeError, ValueError):
        return None
    return d if isinstance(d, dict) else None


class LogWriter:
    """An LCM log written event by event (``lcm.EventLog`` in write mode):
    the format lcm-logger writes, timestamps in microseconds."""

    def __init__(self, path: str | Path, scenario: dict | None = None) -> None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        self._log = lcm.EventLog(str(path), "w", overwrite=True)
        self.count = 0
        if scenario is not None:
            self.write(0.0, SCENARIO_CHANNEL, json.dumps(scenario, sort_keys=True).encode())

    def write(self, t_ms: float, channel: str, data: bytes) -> None:
        self._log.write_event(int(round(t_ms * 1000)), channel, data)
        self.count += 1

    def close(self) -> None:
        self._log.close()
