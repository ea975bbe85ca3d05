"""Transports, plugins in the python-can manner: a base class, one module per
backend, a scheme -> class table, and a URL to pick one.

    open_transport("udpm://239.255.76.67:7667?ttl=0")   # LCM multicast (the default)
    open_transport("memq://")                            # LCM, in-process
    open_transport("file:///tmp/run.log?mode=r")         # LCM, replay a log
    open_transport("dds://?domain=0")                    # Cyclone DDS, ROS 2 naming

Backends are imported only when asked for, so a machine without one of
them can still use the others.
"""

from __future__ import annotations

import importlib
import os

from .base import Received, Transport, TransportError, TransportStats

DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0"

# scheme -> (module, class): looked up lazily
BACKENDS: dict[str, tuple[str, str]] = {
    "udpm": ("dirac.transport.lcm", "LcmTransport"),
    "memq": ("dirac.transport.lcm", "LcmTransport"),
    "file": ("dirac.transport.lcm", "LcmTransport"),
    "tcpq": ("dirac.transport.lcm", "LcmTransport"),
    "dds": ("dirac.transport.dds", "DdsTransport"),
}


def backend(url: str) -> type[Transport]:
    scheme, sep, _ = url.partition("://")
    if not sep or scheme not in BACKENDS:
        known = ", ".join(f"{s}://" for s in BACKENDS)
        raise TransportError(f"unknown transport URL {url!r} (known: {known})")
    mod, cls = BACKENDS[scheme]
    return getattr(importlib.import_module(mod), cls)


def lcm_url(url: str | None = None) -> str:
    """``url``, else ``$LCM_DEFAULT_URL`` (as LCM itself reads it), else DEFAULT_URL."""
    return url or os.environ.get("LCM_DEFAULT_URL") or DEFAULT_URL


def dds_url() -> str:
    """The fleet's Cyclone DDS URL: ``$DIRAC_DDS_URL``, else domain 0."""
    return os.environ.get("DIRAC_DDS_URL", "dds://?domain=0")


def open_transport(url: str = DEFAULT_URL) -> Transport:
    return backend(url)(url)


__all__ = ["BACKENDS", "DEFAULT_URL", "Received", "Transport", "TransportError", "TransportStats",
           "backend", "dds_url", "lcm_url", "open_transport"]
