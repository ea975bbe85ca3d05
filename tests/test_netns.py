"""The namespace's loss rule (dirac/runtime/netns.py): the nftables script
itself, over the ports a launch computes for its URL; tests/processes/test_faults.py runs it."""
import re

import pytest

from dirac.runtime.netns import LCM_PORT, loss_script
from dirac.transport.base import TransportError
from dirac.transport.lcm import udpm_ports
from dirac.transport.ports import offsets

ZONED = "udpm://239.255.76.67:7667?ttl=0&zone_ports=1"


def rule_ports(script: str) -> tuple[int, int]:
    m = re.search(r"udp dport (\d+)-(\d+) numgen random mod 100 < 10 drop", script)
    assert m, script
    return int(m.group(1)), int(m.group(2))


@pytest.mark.parametrize("zones", [9, 132, 400])  # the paper's 3x3, the 10,000-robot layout, more
def test_loss_covers_every_port_of_the_plan_and_no_other(zones):
    script = loss_script(10, udpm_ports(ZONED, zones, 30))
    ports = [LCM_PORT + off for off in offsets(zones, robots=30)]
    assert rule_ports(script) == (min(ports), max(ports))
    assert "hook input" in script and "delete table inet dirac" in script


def test_loss_follows_the_urls_base_port():
    assert udpm_ports("udpm://239.255.76.67:9000?ttl=0&zone_ports=1", 9, 30) == (9000, 9000 + 132 + 3 * 9 - 1)
    assert udpm_ports("udpm://239.255.76.67:9000?ttl=0", 9, 30) == (9000, 9000)  # one port
    assert udpm_ports("udpm://239.255.76.67?ttl=0", 9, 30) == (LCM_PORT, LCM_PORT)


def test_bad_port_ranges_are_refused():
    with pytest.raises(TransportError, match="past 65535"):
        udpm_ports("udpm://239.255.76.67:65000?ttl=0&zone_ports=1", 400, 30)
    with pytest.raises(TransportError, match="udpm"):
        udpm_ports("tcpq://127.0.0.1:7700", 9, 30)
    with pytest.raises(ValueError, match="UDP port range"):
        loss_script(10, (7700, 7667))
