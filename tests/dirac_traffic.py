"""Real DiRAC traffic for the transport and log tests: what a short simulated
fleet run publishes (a few payloads of every type it sends), completed with
one message of every other LCM type (the HAL's, and any type the short run
did not send) with plausible fields, on a channel that carries it."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

import dirac_msgs
from dirac.protocol import wire

HAL_CHANNELS = {"hal_command_t": "DIRAC_HAL_CMD", "hal_feedback_t": "DIRAC_HAL_FB_3"}


def all_types() -> list[str]:
    return sorted(n for n in dir(dirac_msgs) if n.endswith("_t") and isinstance(getattr(dirac_msgs, n), type))


def channel_for(type_name: str) -> str:
    """A channel that carries ``type_name`` (the first zone or global topic of that type)."""
    if type_name in HAL_CHANNELS:
        return HAL_CHANNELS[type_name]
    for topic, cls in wire.ZONE_TOPICS.items():
        if cls.__name__ == type_name:
            return wire.zone_channel(4, topic)
    for channel, cls in wire.GLOBAL_TOPICS.items():
        if cls.__name__ == type_name:
            return channel
    raise KeyError(type_name)


@functools.lru_cache(maxsize=None)
def fleet_traffic(per_type: int = 3) -> tuple[tuple[str, bytes], ...]:
    """Up to ``per_type`` distinct payloads of each type a 12-robot, 25-tick run sends."""
    from dirac.jobs_stream import random_jobs
    from dirac.sim.fleet import FleetSim, Scenario, random_starts
    from dirac.world.maps import load_paper_map
    from dirac.world.zones import ZoneLayout

    grid = load_paper_map()
    layout = ZoneLayout(grid.height, grid.width, 3, 3, 1)
    rng = np.random.default_rng(3)
    sc = Scenario(grid, layout, random_starts(grid, 12, rng), [], seed=3, max_ticks=25)
    sim = FleetSim(dataclasses.replace(sc, jobs=random_jobs(grid, layout, 8, rng)))
    seen: dict[str, list[tuple[str, bytes]]] = {}
    send = sim.net.send_arrays

    def keep(now, src, channel, data):
        got = seen.setdefault(wire.type_of(channel).__name__, [])
        if len(got) < per_type and (channel, data) not in got:
            got.append((channel, data))
        return send(now, src, channel, data)

    sim.net.send_arrays = keep  # a recorder in front of the real network
    sim.run()
    return tuple(p for name in sorted(seen) for p in seen[name])


def synthetic(type_name: str, k: int = 0):
    """A ``type_name`` with every field set to a plausible, distinct value."""
    cls = getattr(dirac_msgs, type_name)
    msg = cls()
    counts = {d[0] for d in cls.__dimensions__ if d and isinstance(d[0], str)}
    for pos, (name, ty, dims) in enumerate(zip(cls.__slots__, cls.__typenames__, cls.__dimensions__)):
        if name in counts:
            continue
        if dims is None:
            setattr(msg, name, _value(ty, name, k + pos))
            continue
        n = dims[0] if isinstance(dims[0], int) else 3
        if isinstance(dims[0], str):
            setattr(msg, dims[0], n)
        if ty == "byte":
            setattr(msg, name, bytes((37 * i + k) & 0xFF for i in range(n)))
        else:
            setattr(msg, name, [_value(ty, name, k + pos + 16 * i) for i in range(n)])
    return msg


def _value(ty: str, name: str, k: int):
    if ty == "int8_t":
        return k % 5
    if ty in ("int16_t", "int32_t"):
        return 17 * k + 3 if "zone" not in name else k % 9
    if ty == "int64_t":
        return 1000 + k
    if ty == "boolean":
        return k % 2 == 0
    if ty in ("float", "double"):
        return 0.75
    if ty == "string":
        return f"reason {k}: off map ✓"
    return synthetic(ty.split(".", 1)[1], k)


@functools.lru_cache(maxsize=None)
def every_type_traffic() -> tuple[tuple[str, bytes], ...]:
    """fleet_traffic() plus one synthetic message of each type it lacks (HAL types too)."""
    real = fleet_traffic()
    have = {wire.type_of(ch).__name__ for ch, _ in real}
    extra = tuple((channel_for(n), synthetic(n).encode()) for n in all_types() if n not in have)
    return real + extra


def type_name_of(channel: str) -> str:
    for name, ch in HAL_CHANNELS.items():
        if ch == channel:
            return name
    return wire.type_of(channel).__name__
