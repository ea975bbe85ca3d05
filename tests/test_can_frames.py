"""hal.can_frames: the DBC's frames, ids, sequence order and bus strings."""

import can
import pytest

from hal import can_frames as cf


def test_every_message_round_trips_at_its_extremes():
    for m in cf.DB.messages:
        for pick in (0, 1):
            sig = {s.name: (s.minimum if pick == 0 else s.maximum) for s in m.signals}
            msg = cf.encode(m.name, 7, **sig)
            name, robot, got = cf.decode(msg)
            assert (name, robot) == (m.name, 7)
            for k, v in sig.items():
                assert got[k] == pytest.approx(v, abs=1e-9), (m.name, k)


def test_ids_carry_the_robot():
    msg = cf.encode("MoveCmd", 0x1234, Seq=1, Tick=2, Cell=3)
    assert msg.is_extended_id and msg.arbitration_id == 0x11234
    with pytest.raises(ValueError):
        cf.frame_id("MoveCmd", 1 << 16)


def test_not_ours():
    assert cf.decode(can.Message(arbitration_id=0x123, data=bytes(8), is_extended_id=False)) is None
    assert cf.decode(can.Message(arbitration_id=0x7F0001, data=bytes(8), is_extended_id=True)) is None
    assert cf.decode(can.Message(arbitration_id=0x10001, data=bytes(3), is_extended_id=True)) is None  # short


def test_serial_order_wraps():
    assert cf.newer(1, None) and cf.newer(1, 0) and cf.newer(0, 65535)
    assert not cf.newer(5, 5) and not cf.newer(4, 5) and not cf.newer(65535, 0)
    assert not cf.newer(32768 + 5, 5)  # half the circle away: not newer


def test_tick_unwrap():
    assert cf.unwrap_tick(5, -1) == 5
    assert cf.unwrap_tick(5, 4) == 5
    assert cf.unwrap_tick(5, 5) == cf.TICK_MOD + 5
    assert cf.unwrap_tick(2, cf.TICK_MOD - 1) == cf.TICK_MOD + 2


def test_bus_strings():
    assert cf.bus_config("can0") == {"interface": "socketcan", "channel": "can0"}
    assert cf.bus_config("vcan1") == {"interface": "socketcan", "channel": "vcan1"}
    assert cf.bus_config("socketcan:can2")["channel"] == "can2"
    assert cf.bus_config("virtual:bus0")["interface"] == "virtual"
    u = cf.bus_config("udp_multicast:239.74.163.2:43113")
    assert (u["channel"], u["port"], u["hop_limit"]) == ("239.74.163.2", 43113, 0)
    for bad in ("canX", "virtual:", "udp_multicast:10.0.0.1", "udp_multicast:ff02::1", "pcan:1"):
        with pytest.raises(cf.CanSpecError):
            cf.bus_config(bad)


def test_a_socketcan_interface_that_is_not_there_says_what_to_check():
    # (no CAN in the kernel: EAFNOSUPPORT; no such interface: ENODEV; either way the same advice)
    with pytest.raises(OSError) as err:
        cf.open_bus("socketcan:dirac-none0")
    assert "CAN bus 'socketcan:dirac-none0'" in str(err.value) and "ip link show dirac-none0" in str(err.value)
