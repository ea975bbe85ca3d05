"""The port plan of zone_ports=1 (dirac/transport/ports.py)."""
from dirac.protocol.node import GLOBAL_SUBS, MEMBER_TOPICS, SUPER_SUBS
from dirac.protocol.wire import GLOBAL_TOPICS, ZONE_TOPICS, zone_channel
from dirac.transport.ports import offsets, port_offset, zone_offset


def test_each_channel_on_its_audiences_port():
    assert [port_offset(c) for c in ("DIRAC_Z7_LEADER", "DIRAC_SUPER_HEARTBEAT", "DIRAC_SUPER_VOTE_REQUEST")] == [0, 0, 0]
    assert [port_offset(c) for c in ("DIRAC_ZONE_SUMMARY", "DIRAC_ELECTION", "DIRAC_SUPER_VOTE")] == [1, 1, 1]
    assert [port_offset(c) for c in ("DIRAC_JOB_ACK", "DIRAC_JOB_DONE", "DIRAC_ASSIGNMENTS")] == [2, 2, 2]
    assert port_offset("DIRAC_HAL_CMD") == 3
    assert [port_offset(f"DIRAC_HAL_FB_{r}") for r in (0, 7, 8, 127, 128, 131)] == [4, 11, 12, 131, 4, 7]
    assert [port_offset(zone_channel(4, t)) for t in ("GLOBAL_TICK", "SNAPSHOT", "RESYNC")] == [144, 144, 144]
    assert [port_offset(zone_channel(4, t)) for t in ("DB_UPDATE", "STATE_ACK", "TICK_ACK", "JOBS")] == [145] * 4
    assert port_offset(zone_channel(4, "ROUND_DONE")) == 146 == zone_offset(4, 2)
    assert port_offset("SOMETHING_ELSE") == 0 and port_offset("DIRAC_Zx_TICK") == 0


def test_a_plain_member_hears_no_port_of_what_goes_to_a_leader_the_super_or_the_controller():
    member = {port_offset(c) for c in GLOBAL_SUBS} | {port_offset(zone_channel(2, t)) for t in MEMBER_TOPICS}
    assert member == {0, zone_offset(2, 0)}
    to_leader = {port_offset(zone_channel(2, t)) for t in ZONE_TOPICS
                 if t not in MEMBER_TOPICS + ("ROUND_DONE", "LEADER")}
    assert to_leader == {zone_offset(2, 1)}
    assert port_offset(zone_channel(2, "LEADER")) == 0  # its robots' and its neighbours': on every robot's port
    assert not member & ({port_offset(c) for c in SUPER_SUBS} | {port_offset("DIRAC_JOB_ACK")})
    assert {port_offset(c) for c in GLOBAL_TOPICS} == {0, 1, 2}


def test_offsets_list_every_port_once():
    assert offsets(2, robots=3) == [0, 1, 2, 3, 4, 5, 6, 132, 133, 134, 135, 136, 137]
    got = offsets(9, robots=30)
    assert len(got) == len(set(got)) == 4 + 30 + 27 and got == sorted(got)
    chans = [*GLOBAL_TOPICS, "DIRAC_HAL_CMD", *(f"DIRAC_HAL_FB_{r}" for r in range(30)),
             *(zone_channel(z, t) for z in range(9) for t in ZONE_TOPICS)]
    assert {port_offset(c) for c in chans} == set(got)
