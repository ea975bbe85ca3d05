"""The namespace's loss rule (dirac/runtime/netns.py): the nftables script
itself; tests/processes/test_faults.py runs it."""
import re

from dirac.runtime.netns import LCM_PORT, LCM_PORT_SPAN, loss_script
from dirac.transport.ports import offsets


def test_loss_covers_every_port_of_the_plan():
    script = loss_script(10)
    lo, hi = map(int, re.search(r"udp dport (\d+)-(\d+) numgen random mod 100 < 10 drop", script).groups())
    assert lo == LCM_PORT and hi == LCM_PORT + LCM_PORT_SPAN - 1
    for zones in (9, 132, 329):  # the paper's 3x3, the 10,000-robot layout, the most the span holds
        ports = [LCM_PORT + off for off in offsets(zones, robots=30)]
        assert lo <= min(ports) and max(ports) <= hi
    assert "hook input" in script and "delete table inet dirac" in script
