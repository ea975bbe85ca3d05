"""Multi-process tests: each launch creates and deletes its own network
namespace and stops every process it started; fleets are small and every
launch has a wall-time limit."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

from dirac.cli import build_parser
from dirac.cli.launch import launch
from dirac.cli.sim import scenario
from dirac.sim.fleet import FleetSim

N = 8  # robots: with 2x2 zones every zone has some, so no outsider is named at a moment timing picks
BASE = ["--agents", str(N), "--jobs", "10", "--zones", "2x2", "--seed", "1", "--time-limit", "45"]


def need_netns() -> None:
    if os.geteuid() != 0:
        pytest.skip("dirac launch --isolate needs root (a private network namespace)")
    if shutil.which("ip") is None:
        pytest.skip("no 'ip' command (iproute2)")


def need_nft() -> None:
    need_netns()
    if shutil.which("nft") is None:
        pytest.skip("no 'nft' command (nftables): make deps")


def namespaces() -> set[str]:
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, timeout=10).stdout
    return {line.split()[0] for line in out.splitlines() if line.strip()}


def run_launch(tmp_path, *extra: str) -> dict:
    need_netns()
    args = build_parser().parse_args(["launch", *BASE, "--isolate", "--run-dir", str(tmp_path / "run"), *extra])
    out = launch(args)
    assert not ours(namespaces())  # its namespaces are gone (another run's may come and go)
    return out


def ours(names: set[str]) -> set[str]:
    """The namespaces a launch from this process makes: dirac-PID, dirac-PID-hub, dirac-PID-N."""
    tag = f"dirac-{os.getpid()}"
    return {n for n in names if n == tag or n.startswith(tag + "-")}


def sim_digest(*extra: str) -> str:
    args = build_parser().parse_args(["sim", *BASE[:8], *extra])
    return FleetSim(scenario(args, args.seed)).run().summary["digest"]


def assert_clean(out: dict) -> None:
    s = out["summary"]
    assert out["violations"] == {}, out["violations"]
    assert (s["collisions"], s["jobs_lost"], s["jobs_duplicated"]) == (0, 0, 0)
    assert s["finished"], (s["stopped_by"], s["jobs_done"], s["run_dir"])
