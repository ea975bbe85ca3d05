"""Python's object arenas on transparent huge pages, for large simulated fleets.

pymalloc carves small objects out of 1 MiB arenas, each its own ``mmap`` on
4 KiB pages. A 10,000-robot fleet keeps about a gigabyte of them and touches
them in an order no cache follows, so a read that misses the data caches
mostly misses the TLB too: the per-robot cost of a tick grew with the fleet
(bench/out/scale.md) while its instructions did not. ``install()`` hands
pymalloc arenas from one region advised ``MADV_HUGEPAGE`` instead (2 MiB
pages), through the C allocator in ``native/hugearena.c`` (built by CMake
into the wheel as ``dirac_native``, loaded here with ctypes) and CPython's
``PyObject_SetArenaAllocator``.

It changes where objects live, never what a run does: the same digest with
or without. It is process-wide and for good, so only programs call it (``dirac
sim``, the benchmarks), never the simulator itself. Where the kernel's THP
setting is ``never`` the region is on small pages and nothing is gained.

The rest of the heap (objects over 512 bytes: dict tables, lists, payloads)
comes from glibc's malloc, on 4 KiB pages unless the process started with
``GLIBC_TUNABLES=glibc.malloc.hugetlb=1`` (glibc >= 2.35 then advises what
it takes from the kernel ``MADV_HUGEPAGE``). glibc reads that once, as the
process starts, so ``restart_with_huge_malloc()`` starts the program again
with it, once, before it does anything: 8-24 % off a 10,000-robot tick,
nothing at 100 robots (three and five alternating pairs, the same digest).
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
import sys
from pathlib import Path

LIBRARY = "libdirac_hugearena.so"
ARENA_SIZE = 1 << 20  # pymalloc's arena on 64-bit CPython 3.10-3.13 (Objects/obmalloc.c: ARENA_BITS 20)
RESERVE = 64 << 30  # address space only (MAP_NORESERVE): memory is taken as arenas are
THP_SETTING = Path("/sys/kernel/mm/transparent_hugepage/enabled")
MALLOC_TUNABLE = "glibc.malloc.hugetlb=1"  # glibc >= 2.35: madvise(MADV_HUGEPAGE) what malloc maps
RESTARTED = "DIRAC_HUGE_MALLOC_RESTART"  # set in the restarted process: never a second restart


class _Allocator(ctypes.Structure):
    """CPython's ``PyObjectArenaAllocator``."""

    _fields_ = [("ctx", ctypes.c_void_p), ("alloc", ctypes.c_void_p), ("free", ctypes.c_void_p)]


_state: dict[str, object] = {}  # "lib", "mine", "previous" once installed: kept alive for good


def library_path() -> Path | None:
    """The built allocator: ``dirac_native/`` beside the generated ``dirac_msgs``."""
    spec = importlib.util.find_spec("dirac_native")
    for d in (spec.submodule_search_locations or []) if spec is not None else []:
        p = Path(d) / LIBRARY
        if p.is_file():
            return p
    return None


def thp_setting() -> str:
    """The kernel's transparent huge page mode ('always', 'madvise', 'never'), or 'unknown'."""
    try:
        text = THP_SETTING.read_text()
    except OSError:
        return "unknown"
    return text[text.index("[") + 1:text.index("]")] if "[" in text else "unknown"


def install() -> str:
    """Install the allocator (once per process); what was done, for a run's
    header: 'on (THP madvise)', or 'off: <why>'. Never raises."""
    if "lib" in _state:
        return f"on (THP {thp_setting()})"
    if sys.implementation.name != "cpython" or not hasattr(ctypes.pythonapi, "PyObject_SetArenaAllocator"):
        return "off: not CPython"
    path = library_path()
    if path is None:
        return f"off: {LIBRARY} not built (pip install -e . builds it)"
    lib = ctypes.CDLL(str(path))
    lib.hugearena_install.restype = ctypes.c_int
    lib.hugearena_install.argtypes = [ctypes.POINTER(_Allocator), ctypes.POINTER(_Allocator),
                                      ctypes.c_size_t, ctypes.c_size_t]
    previous, mine = _Allocator(), _Allocator()
    ctypes.pythonapi.PyObject_GetArenaAllocator(ctypes.byref(previous))
    rc = lib.hugearena_install(ctypes.byref(previous), ctypes.byref(mine), RESERVE, ARENA_SIZE)
    if rc not in (0, 1):
        return f"off: hugearena_install failed ({'mmap' if rc == -1 else 'madvise'})"
    ctypes.pythonapi.PyObject_SetArenaAllocator(ctypes.byref(mine))
    _state.update(lib=lib, mine=mine, previous=previous)
    return f"on (THP {thp_setting()})"


def stats() -> dict[str, int] | None:
    """Counters of the installed allocator (None before ``install()``): arenas
    made from the region, reused from its free list, freed to it, requests
    passed to the previous allocator, and the region's bounds."""
    lib = _state.get("lib")
    if lib is None:
        return None
    out = (ctypes.c_size_t * 6)()
    lib.hugearena_stats(out)
    return dict(zip(("made", "reused", "freed", "passed", "start", "end"), out))


def huge_kb() -> int:
    """This process's anonymous memory on huge pages, in kB (/proc/self/smaps_rollup; 0 where unreadable)."""
    try:
        for line in Path("/proc/self/smaps_rollup").read_text().splitlines():
            if line.startswith("AnonHugePages:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def _tunables() -> list[str]:
    return [t for t in os.environ.get("GLIBC_TUNABLES", "").split(":") if t]


def huge_malloc() -> str:
    """Whether glibc's malloc advises huge pages in this process, for a run's
    header: 'on (glibc.malloc.hugetlb=1)', or 'off: <why>'."""
    if MALLOC_TUNABLE in _tunables():
        return f"on ({MALLOC_TUNABLE})"
    return f"off: {_restart_blocker() or 'not restarted with ' + MALLOC_TUNABLE}"


def glibc_version() -> tuple[int, int] | None:
    """The C library this process runs on, if glibc (what is loaded, not what
    the interpreter was linked against: ``platform.libc_ver`` reads the latter)."""
    try:
        name, _, version = os.confstr("CS_GNU_LIBC_VERSION").partition(" ")
        major, minor = version.split(".")[:2]
        return (int(major), int(minor)) if name == "glibc" else None
    except (AttributeError, OSError, TypeError, ValueError):  # (no confstr, or not glibc)
        return None


def _restart_blocker() -> str | None:
    """Why ``restart_with_huge_malloc`` would not restart (None: it would)."""
    if not sys.platform.startswith("linux"):
        return "not Linux"
    libc = glibc_version()
    if libc is None or libc < (2, 35):
        return f"{'glibc %d.%d' % libc if libc else 'not glibc'}: no {MALLOC_TUNABLE} (glibc >= 2.35)"
    if thp_setting() not in ("always", "madvise"):
        return f"transparent huge pages: {thp_setting()}"
    if MALLOC_TUNABLE in _tunables():
        return "already on"
    if os.environ.get(RESTARTED):
        return f"restarted once, and {MALLOC_TUNABLE} is still not in GLIBC_TUNABLES"
    if not sys.executable or not getattr(sys, "orig_argv", None):
        return "no interpreter path to restart with"
    return None


def restart_with_huge_malloc() -> None:
    """Start this program again, the same interpreter with the same arguments,
    with ``MALLOC_TUNABLE`` added to GLIBC_TUNABLES (once: ``RESTARTED``).
    For a program's entry point, before it has done anything; returns where
    it does not apply (``huge_malloc()`` says why) or the exec fails."""
    if _restart_blocker() is not None:
        return
    env = dict(os.environ)
    env["GLIBC_TUNABLES"] = ":".join([*_tunables(), MALLOC_TUNABLE])
    env[RESTARTED] = "1"
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], env)
    except OSError:
        return
