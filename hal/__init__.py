"""HAL backends in the python-can manner: a base class, one module per
backend, a name -> class table, and a spec string to pick one.

    open_hal(7, "sim")                              # the sim_backend world over LCM
    open_hal(7, "sim:udpm://239.255.76.67:7667?ttl=0")
    open_hal(7, "mavlink:udpout:127.0.0.1:14550")     # a MAVLink 2 ground rover
    open_hal(7, "can0")                             # CAN: python-can's bus strings
    open_hal(7, "socketcan:can0"), open_hal(7, "virtual:bus0"), open_hal(7, "udp_multicast:239.74.163.2")

Backends are imported only when asked for.
"""

from __future__ import annotations

import importlib
import re

from .base import Hal, HalError, Health, MoveResult

# name -> (module, class): looked up lazily
BACKENDS: dict[str, tuple[str, str]] = {
    "sim": ("hal.sim", "SimHal"),
    "mavlink": ("hal.mavlink", "MavlinkHal"),
    "socketcan": ("hal.can", "CanHal"),
    "virtual": ("hal.can", "CanHal"),
    "udp_multicast": ("hal.can", "CanHal"),
}
CAN_DEVICE = re.compile(r"v?can\d+")  # "can0", "vcan0": SocketCAN devices


def backend(spec: str) -> type[Hal]:
    name = spec.partition(":")[0]
    if CAN_DEVICE.fullmatch(name):
        name = "socketcan"
    if name not in BACKENDS:
        raise HalError(f"unknown HAL {spec!r} (known: {', '.join(sorted(BACKENDS))})")
    mod, cls = BACKENDS[name]
    return getattr(importlib.import_module(mod), cls)


def open_hal(robot: int, spec: str, **kwargs) -> Hal:
    return backend(spec)(robot, spec, **kwargs)


def hal_options(spec: str, scenario) -> dict:
    """Keyword arguments for ``open_hal`` from a scenario (``dirac.runtime.scenario.Spec``):
    the metric frame for a backend that needs one (all but ``sim``)."""
    if spec.partition(":")[0] == "sim":
        return {}
    from .frame import CellFrame

    g = scenario.grid
    return {"frame": CellFrame.from_config(g.width, g.height, scenario.frame)}


__all__ = ["BACKENDS", "Hal", "HalError", "Health", "MoveResult", "backend", "hal_options", "open_hal"]
