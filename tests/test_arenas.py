"""dirac/sim/arenas.py and native/hugearena.c: pymalloc's arenas from one
huge-page region, glibc's malloc on huge pages through a restart, the same
run with or without."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from dirac.sim import arenas

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="huge-page arenas: Linux only")


def test_the_allocator_is_built_and_installs_once():
    assert arenas.library_path() is not None, "pip install -e . builds dirac_native/libdirac_hugearena.so"
    first = arenas.install()
    assert first.startswith("on"), first
    region = arenas.stats()
    assert arenas.install() == first  # a second install changes nothing
    again = arenas.stats()
    assert (again["start"], again["end"]) == (region["start"], region["end"])
    assert region["end"] - region["start"] == arenas.RESERVE


CHURN = """
import json
from pathlib import Path
from dirac.sim import arenas

def region_huge_kb(start, end):  # AnonHugePages of the mappings inside the region (/proc/self/smaps)
    total, inside = 0, False
    for line in Path("/proc/self/smaps").read_text().splitlines():
        head = line.split()[0]
        if "-" in head and ":" not in head:  # a mapping's first line: 'lo-hi perms ...'
            lo, hi = (int(x, 16) for x in head.split("-"))
            inside = start <= lo and hi <= end
        elif inside and head == "AnonHugePages:":
            total += int(line.split()[1])
    return total

out = {"install": arenas.install(), "before": arenas.stats()}
objs = [[i] for i in range(1_000_000)]  # ~100 MB of small objects
s = out["mid"] = arenas.stats()
out["inside"] = sum(s["start"] <= id(o) < s["end"] for o in objs[::1000]) / len(objs[::1000])
out["huge_kb"] = region_huge_kb(s["start"], s["end"])
del objs
out["freed"] = arenas.stats()
objs = [(i,) for i in range(500_000)]
out["after"] = arenas.stats()
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def churn() -> dict:
    """A fresh process that installs the allocator, then makes, frees and makes ~100 MB of small objects."""
    p = subprocess.run([sys.executable, "-c", CHURN], capture_output=True, text=True, timeout=120, check=True)
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_new_objects_live_in_the_region_and_freed_arenas_are_reused(churn):
    before, mid, freed, after = churn["before"], churn["mid"], churn["freed"], churn["after"]
    assert churn["install"].startswith("on")
    assert mid["made"] - before["made"] >= 80  # ~100 new arenas, all from the region
    assert churn["inside"] >= 0.99  # the objects sit in them
    assert freed["freed"] - mid["freed"] >= 80  # pymalloc gave the emptied arenas back
    assert after["reused"] - freed["reused"] >= 30  # and took them again from the free list
    assert after["made"] == freed["made"]  # (none made while freed ones were there)
    assert after["passed"] == before["passed"]  # every arena request was the region's


def test_the_region_is_on_huge_pages_where_the_kernel_allows(churn):
    if arenas.thp_setting() not in ("always", "madvise"):
        pytest.skip(f"transparent huge pages: {arenas.thp_setting()} (no huge page for any advice)")
    assert churn["huge_kb"] >= 32 * 1024  # most of the ~100 MB touched is on 2 MiB pages


def test_a_run_is_the_same_with_or_without_the_allocator():
    """``dirac sim`` installs it (``huge_arenas`` in its JSON) unless told not to; the digest is the same."""
    out = {}
    for flags in ((), ("--no-huge-arenas",)):
        p = subprocess.run([sys.executable, "-m", "dirac.cli", "sim", "--agents", "12", "--jobs", "20", "--seed", "3",
                            "--json", *flags], capture_output=True, text=True, timeout=300, check=True)
        out[flags] = json.loads(p.stdout.strip().splitlines()[-1])
    on, off = out[()], out[("--no-huge-arenas",)]
    assert on["huge_arenas"].startswith("on") and off["huge_arenas"] == "off: --no-huge-arenas"
    blocker = arenas._restart_blocker()
    assert on["huge_malloc"] == (f"on ({arenas.MALLOC_TUNABLE})" if blocker is None else f"off: {blocker}")
    assert off["huge_malloc"] == "off: --no-huge-arenas"
    assert on["digest"] == off["digest"]
    assert on["jobs_done"] == off["jobs_done"] == 20


RESTART = """
import json, os
from pathlib import Path
from dirac.sim import arenas
print("started", flush=True)
arenas.restart_with_huge_malloc()
blobs = [bytes(4000) + i.to_bytes(4, "little") for i in range(16000)]  # 64 MB: malloc's, not pymalloc's (> 512 B)
kb, inside = 0, False
for line in Path("/proc/self/smaps").read_text().splitlines():  # AnonHugePages of malloc's [heap]
    f = line.split()
    if "-" in f[0] and ":" not in f[0]:
        inside = f[-1] == "[heap]"
    elif inside and f[0] == "AnonHugePages:":
        kb += int(f[1])
print(json.dumps({"tunables": os.environ.get("GLIBC_TUNABLES"), "restarted": os.environ.get(arenas.RESTARTED),
                  "status": arenas.huge_malloc(), "heap_huge_kb": kb}))
"""


def restarted(tunables: str | None, once_already: bool = False) -> tuple[int, dict]:
    """RESTART in a fresh process (GLIBC_TUNABLES as given; ``once_already``: as if
    restarted before): how often it started, and what it found."""
    env = {k: v for k, v in os.environ.items() if k not in ("GLIBC_TUNABLES", arenas.RESTARTED)}
    if tunables is not None:
        env["GLIBC_TUNABLES"] = tunables
    if once_already:
        env[arenas.RESTARTED] = "1"
    p = subprocess.run([sys.executable, "-c", RESTART], capture_output=True, text=True, timeout=120, check=True,
                       env=env)
    lines = p.stdout.strip().splitlines()
    return lines.count("started"), json.loads(lines[-1])


def test_the_glibc_version_is_the_one_loaded():
    """(The restart tests skip where glibc is too old: that must not be a misread.)"""
    loaded = os.confstr("CS_GNU_LIBC_VERSION") if "CS_GNU_LIBC_VERSION" in os.confstr_names else ""
    if not loaded.startswith("glibc "):
        assert arenas.glibc_version() is None
        return
    major, minor = (int(x) for x in loaded.split()[1].split(".")[:2])
    assert arenas.glibc_version() == (major, minor) and (major, minor) >= (2, 17)


@pytest.fixture(scope="module")
def restartable() -> None:
    env_free = arenas._restart_blocker()
    if env_free is not None and env_free != "already on":
        pytest.skip(f"glibc's malloc cannot go on huge pages here: {env_free}")


def test_a_program_restarts_once_with_mallocs_huge_pages_and_its_heap_is_on_them(restartable):
    starts, out = restarted(None)
    assert starts == 2  # the program, then the program again: never a third time
    assert out["tunables"] == arenas.MALLOC_TUNABLE and out["restarted"] == "1"
    assert out["status"] == f"on ({arenas.MALLOC_TUNABLE})"
    assert out["heap_huge_kb"] >= 32 * 1024  # most of the 64 MB malloc took is on 2 MiB pages


def test_other_tunables_are_kept_and_a_process_started_so_is_not_restarted(restartable):
    starts, out = restarted("glibc.malloc.tcache_count=5")
    assert starts == 2 and out["tunables"] == f"glibc.malloc.tcache_count=5:{arenas.MALLOC_TUNABLE}"
    starts, out = restarted(f"glibc.malloc.tcache_count=5:{arenas.MALLOC_TUNABLE}")
    assert starts == 1 and out["restarted"] is None and out["status"].startswith("on")


def test_without_the_restart_mallocs_heap_is_on_small_pages(restartable):
    """What the restart is for: glibc reads GLIBC_TUNABLES only as a process
    starts, and without it nothing advises malloc's heap (THP 'madvise')."""
    if arenas.thp_setting() != "madvise":
        pytest.skip(f"transparent huge pages: {arenas.thp_setting()} (the kernel decides without advice)")
    starts, out = restarted(None, once_already=True)  # with the tunable lost: it must not restart again
    assert starts == 1 and out["heap_huge_kb"] < 8 * 1024
    assert out["status"].startswith("off: restarted once")
