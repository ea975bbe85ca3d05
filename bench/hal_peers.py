"""The link round trips beside bench/hal_bench.py's command latencies: an
echo on the far side of each link (a script run as a process, or a thread)
and the ping-pong that times it."""

from __future__ import annotations

import textwrap
import time

LCM_URL = "udpm://239.255.76.67:7667?ttl=0"

LCM_ECHO = textwrap.dedent("""
    import sys, time
    from dirac.transport import open_transport
    bus = open_transport(sys.argv[1]); bus.subscribe("HALB_PING")
    print("ready", flush=True)
    end = time.monotonic() + 60
    while time.monotonic() < end:
        for r in bus.receive(0.5):
            bus.publish("HALB_PONG", r.data)
""")
CAN_ECHO = textwrap.dedent("""
    import sys, time, can
    from hal.can_frames import open_bus
    bus = open_bus(sys.argv[1]); print("ready", flush=True)
    end = time.monotonic() + 60
    while time.monotonic() < end:
        m = bus.recv(0.5)
        if m is not None and m.arbitration_id == 0x7F0001:
            bus.send(can.Message(arbitration_id=0x7F0002, data=m.data, is_extended_id=True))
""")
MAV_ECHO = textwrap.dedent("""
    import sys, time
    from hal.mavlink_link import connect, drain, load_key
    conn = connect(sys.argv[1], 9, load_key(key_file=sys.argv[2])); print("ready", flush=True)
    end = time.monotonic() + 60
    while time.monotonic() < end:
        conn.select(0.5)
        for m in drain(conn):
            if m.get_type() == "PING" and m.target_system == 0:
                conn.mav.ping_send(m.time_usec, m.seq, m.get_srcSystem(), m.get_srcComponent())
""")


def lcm_rtt(n: int) -> list[float]:
    """Run only inside the bench's private namespace (hal_bench.rows_in_namespace): LCM_URL is multicast."""
    import dirac_msgs as m
    from dirac.transport import open_transport

    bus = open_transport(LCM_URL)
    bus.subscribe("HALB_PONG")
    t = m.tick_t()
    out = []
    for k in range(n):
        t.tick = k
        t0 = time.perf_counter()
        bus.publish("HALB_PING", t.encode())
        end = time.monotonic() + 1
        while time.monotonic() < end:
            if bus.receive(0.05):
                out.append(time.perf_counter() - t0)
                break
    bus.close()
    return out


def can_rtt(bus, n: int) -> list[float]:
    import can

    out = []
    for k in range(n):
        t0 = time.perf_counter()
        bus.send(can.Message(arbitration_id=0x7F0001, data=k.to_bytes(4, "little"), is_extended_id=True))
        end = time.monotonic() + 1
        while time.monotonic() < end:
            m = bus.recv(0.05)
            if m is not None and m.arbitration_id == 0x7F0002:
                out.append(time.perf_counter() - t0)
                break
    return out


def mavlink_rtt(url: str, key_file: str, n: int) -> list[float]:
    from hal.mavlink_link import connect, drain, load_key

    conn = connect(url, 255, load_key(key_file=key_file))
    out = []
    for k in range(n):
        t0 = time.perf_counter()
        conn.mav.ping_send(k, k, 0, 0)
        end = time.monotonic() + 1
        done = False
        while time.monotonic() < end and not done:
            conn.select(0.05)
            done = any(m.get_type() == "PING" and m.seq == k for m in drain(conn))
        if done:
            out.append(time.perf_counter() - t0)
    conn.close()
    return out


