"""Two buses as one (dirac/transport/split.py): the world's HAL channels on
one, the fleet's watched channels on the other."""
import select

import dirac_msgs as m

from dirac.transport import open_transport
from dirac.transport.split import Split


def tick(k: int) -> bytes:
    t = m.tick_t()
    t.tick = k
    return t.encode()


def test_channels_go_to_their_bus_and_publishing_to_the_primary():
    primary, other = open_transport("memq://"), open_transport("memq://")
    bus = Split(primary, other, ["DIRAC_Z3_LEADER"])
    bus.subscribe("DIRAC_HAL_CMD")
    bus.subscribe("DIRAC_Z3_LEADER")
    assert set(primary.subs) == {"DIRAC_HAL_CMD"} and set(other.subs) == {"DIRAC_Z3_LEADER"}
    other.publish("DIRAC_Z3_LEADER", tick(1))  # the fleet's bus
    primary.publish("DIRAC_HAL_CMD", tick(2))
    primary.publish("DIRAC_Z3_LEADER", tick(3))  # not watched on the primary: never seen
    assert select.select([bus.fileno()], [], [], 1.0)[0]
    got = sorted((r.channel, r.data) for r in bus.receive(0.5))
    assert got == [("DIRAC_HAL_CMD", tick(2)), ("DIRAC_Z3_LEADER", tick(1))]
    bus.publish("DIRAC_HAL_FB_3", tick(4))
    assert bus.stats.published == primary.stats.published == 3 and other.stats.published == 1
    bus.unsubscribe("DIRAC_Z3_LEADER")
    assert not other.subs
    bus.close()
    assert bus.receive(0.0) == []
