"""dirac/sim/arenas.py and native/hugearena.c: pymalloc's arenas from one
huge-page region, the same run with or without."""

from __future__ import annotations

import json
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
    assert on["digest"] == off["digest"]
    assert on["jobs_done"] == off["jobs_done"] == 20
