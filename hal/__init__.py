"""HAL backends in the python-can manner: a base class, one module per
backend, a name -> class table, and a spec string to pick one.

    open_hal(7, "sim")                              # the sim_backend world over LCM
    open_hal(7, "sim:udpm://239.255.76.67:7667?ttl=0")
    (later: "mavlink:udpout:127.0.0.1:14550", "can0", "virtual:bus0")

Backends are imported only when asked for.
"""

from __future__ import annotations

import importlib

from .base import Hal, HalError, Health, MoveResult

# name -> (module, class): looked up lazily
BACKENDS: dict[str, tuple[str, str]] = {
    "sim": ("hal.sim", "SimHal"),
}


def backend(spec: str) -> type[Hal]:
    name = spec.partition(":")[0]
    if name not in BACKENDS:
        raise HalError(f"unknown HAL {spec!r} (known: {', '.join(sorted(BACKENDS))})")
    mod, cls = BACKENDS[name]
    return getattr(importlib.import_module(mod), cls)


def open_hal(robot: int, spec: str, **kwargs) -> Hal:
    return backend(spec)(robot, spec, **kwargs)


__all__ = ["BACKENDS", "Hal", "HalError", "Health", "MoveResult", "backend", "open_hal"]
