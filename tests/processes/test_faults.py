"""Faults across processes: kill -9 of a plain robot, of a zone leader and
of the super-leader, each restarted; 10% loss by nftables in the namespace.
The fleet finishes with no collision, no job lost or duplicated."""

from __future__ import annotations

import pytest

from dirac.cli import build_parser
from dirac.cli.launch import launch

from .conftest import N, assert_clean, need_nft, run_launch

pytestmark = pytest.mark.processes


def test_kill_plain_robot_and_leader_then_restart(tmp_path):
    out = run_launch(tmp_path, "--faults", "crash=robot0@6,restart=robot0@12,crash-leader@18,restart@26")
    assert_clean(out)
    log = "\n".join(out["fault_log"])
    assert "kill -9 robot 0" in log and "restart robot 0" in log
    assert log.count("kill -9") == 2 and log.count("restart robot") == 2, log
    assert out["summary"]["agent_starts"] == N + 2


def test_kill_super_leader_then_restart(tmp_path):
    out = run_launch(tmp_path, "--faults", "crash-super@8,restart@20")
    assert_clean(out)
    assert "kill -9" in "\n".join(out["fault_log"]), out["fault_log"]
    assert out["summary"]["super_leader_changes"] >= 1


def test_ten_percent_loss(tmp_path):
    need_nft()
    out = run_launch(tmp_path, "--faults", "loss=0.1")
    assert_clean(out)
    assert out["summary"]["hal_repeats"] > 0  # lost HAL datagrams were re-sent


def test_loss_needs_isolation(tmp_path):
    args = build_parser().parse_args(["launch", "--agents", "2", "--jobs", "1", "--faults", "loss=0.1"])
    with pytest.raises(ValueError, match="--isolate"):
        launch(args)


@pytest.mark.parametrize("extra", [["--lcm-url", "tcpq://127.0.0.1:7700"], ["--transport", "dds"]])
def test_loss_is_refused_where_the_rule_would_not_reach(extra):
    """The namespace drops datagrams on the run's LCM multicast ports: over
    a TCP hub or over DDS the rule would drop nothing, so the run is refused
    before a process starts."""
    args = build_parser().parse_args(["launch", "--agents", "2", "--jobs", "1", "--faults", "loss=0.1",
                                      "--isolate", *extra])
    with pytest.raises(ValueError, match="loss is made on the LCM multicast ports"):
        launch(args)


@pytest.mark.parametrize("target, cut", [("robot0+robot1", "robots [0, 1] cut off"), ("zone0", "cut off")])
def test_partition_cuts_traffic_and_heals(tmp_path, target, cut):
    """A few robots, or a whole zone (the robots standing in it at the cut), cut off and healed."""
    need_nft()
    out = run_launch(tmp_path, "--faults", f"partition={target}@8-22")
    assert_clean(out)
    assert out["summary"]["namespaces"] == "one per process, on a bridge"
    log = "\n".join(out["fault_log"])
    assert cut in log, log
    dropped = int(log.split("(")[-1].split()[0])
    assert dropped > 0, log  # the cut really dropped datagrams
