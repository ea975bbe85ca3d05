"""LcmTransport: memq round trip, exact-channel subscriptions, file:// write
and replay, drops counted (never raised), and udpm between two processes
inside a private network namespace this test creates and deletes."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
import uuid

import dirac_msgs as m
import pytest

from dirac.transport import TransportError, open_transport
from dirac.transport.lcm import LcmTransport, exact


def tick(k: int) -> bytes:
    t = m.tick_t()
    t.zone, t.tick = 4, k
    return t.encode()


def test_memq_round_trip_exact_channels():
    bus = open_transport("memq://")
    assert isinstance(bus, LcmTransport)
    bus.subscribe("DIRAC_Z4_GLOBAL_TICK")
    bus.subscribe("DIRAC_Z4_GLOBAL_TICK")  # idempotent
    bus.publish("DIRAC_Z4_GLOBAL_TICK", tick(1))
    bus.publish("DIRAC_Z4_GLOBAL_TICKX", tick(2))  # a regex prefix match must not arrive
    bus.publish("DIRAC_Z40_GLOBAL_TICK", tick(3))
    got = bus.receive(0.5)
    assert [(r.channel, r.data) for r in got] == [("DIRAC_Z4_GLOBAL_TICK", tick(1))]
    bus.unsubscribe("DIRAC_Z4_GLOBAL_TICK")
    bus.publish("DIRAC_Z4_GLOBAL_TICK", tick(4))
    assert bus.receive(0.05) == []
    assert bus.stats.published == 4 and bus.stats.received == 1
    assert bus.stats.sent == {"DIRAC_Z4_GLOBAL_TICK": 2, "DIRAC_Z4_GLOBAL_TICKX": 1, "DIRAC_Z40_GLOBAL_TICK": 1}
    assert bus.stats.heard == {"DIRAC_Z4_GLOBAL_TICK": 1}
    assert bus.stats.as_dict()["heard"] == {"DIRAC_Z4_GLOBAL_TICK": 1}
    bus.close()
    bus.close()


def test_exact_escapes_regex():
    assert exact("A.B") == r"^A\.B$"


def test_bad_payloads_counted_not_raised():
    bus = open_transport("memq://")
    bus.subscribe("C")
    bus.publish("C", b"abc")  # shorter than a fingerprint
    bus.publish("C", b"\x01" * 40)  # nobody's fingerprint
    bus.publish("C", tick(5)[:12])  # truncated body: the node's strict decoder rejects it
    got = bus.receive(0.2)
    assert [r.data for r in got] == [tick(5)[:12]]
    assert bus.stats.dropped == {"truncated": 1, "fingerprint": 1}


def test_file_write_then_replay(tmp_path):
    path = tmp_path / "run.log"
    w = open_transport(f"file://{path}?mode=w")
    for k in range(5):
        w.publish(f"CH{k % 2}", tick(k))
    w.close()
    del w
    r = open_transport(f"file://{path}?mode=r&speed=0")
    r.subscribe("CH0")
    r.subscribe("CH1")
    got = []
    for _ in range(50):  # bounded
        got += r.receive(0.05)
        if r.eof:
            break
    assert r.eof
    assert [(x.channel, x.data) for x in got] == [(f"CH{k % 2}", tick(k)) for k in range(5)]


def test_unknown_url():
    with pytest.raises(TransportError):
        open_transport("bogus://x")


def _need_netns():
    if os.geteuid() != 0:
        pytest.skip("a private network namespace needs root")
    if shutil.which("ip") is None:
        pytest.skip("no 'ip' command (iproute2)")


RECEIVER = textwrap.dedent("""
    import sys
    from dirac.transport import open_transport
    bus = open_transport(sys.argv[1])
    bus.subscribe("PING")
    print("ready", flush=True)
    got = []
    for _ in range(100):
        got += bus.receive(0.05)
        if len(got) >= 3:
            break
    print(len(got), got[0].data.hex() if got else "", flush=True)
""")


def test_udpm_between_processes_in_private_netns():
    _need_netns()
    ns = f"dirac-test-{uuid.uuid4().hex[:8]}"
    url = "udpm://239.255.76.67:7667?ttl=0"
    subprocess.run(["ip", "netns", "add", ns], check=True, timeout=10)
    try:
        for cmd in (["link", "set", "lo", "up"], ["link", "set", "lo", "multicast", "on"],
                    ["route", "add", "224.0.0.0/4", "dev", "lo"]):
            subprocess.run(["ip", "-n", ns, *cmd], check=True, timeout=10)
        exe = ["ip", "netns", "exec", ns, sys.executable]
        rx = subprocess.Popen(exe + ["-c", RECEIVER, url], stdout=subprocess.PIPE, text=True)
        try:
            assert rx.stdout.readline().strip() == "ready"
            send = "from dirac.transport import open_transport\nimport sys, time\n" \
                   "b = open_transport(sys.argv[1])\n" \
                   "for _ in range(3):\n    b.publish('PING', bytes.fromhex(sys.argv[2])); time.sleep(0.05)\n"
            subprocess.run(exe + ["-c", send, url, tick(9).hex()], check=True, timeout=30)
            out, _ = rx.communicate(timeout=30)
        finally:
            if rx.poll() is None:
                rx.kill()
        count, first = out.split()
        assert int(count) >= 3 and bytes.fromhex(first) == tick(9)
    finally:
        subprocess.run(["ip", "netns", "delete", ns], timeout=10)
    assert ns not in subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout


def test_zone_port_urls():
    from dirac.transport.lcm import zone_port_urls
    at = zone_port_urls("udpm://239.255.76.67:7667?ttl=0&zone_ports=1")
    assert at(0) == "udpm://239.255.76.67:7667?ttl=0" and at(5) == "udpm://239.255.76.67:7672?ttl=0"
    assert zone_port_urls("udpm://239.255.76.67:7667?ttl=0") is None
    assert zone_port_urls("udpm://239.255.76.67:7667?zone_ports=0") is None
    with pytest.raises(TransportError, match="udpm"):
        zone_port_urls("memq://?zone_ports=1")


ZONED = textwrap.dedent("""
    import gc, os, subprocess, sys, time
    import dirac_msgs as m
    from dirac.transport import open_transport
    def group_ports():  # the ports this process has a receiving socket on
        out = subprocess.run(["ss", "-uanp"], capture_output=True, text=True).stdout
        return sorted({int(l.split()[3].rsplit(":", 1)[1]) for l in out.splitlines()
                       if f"pid={os.getpid()}," in l and "239.255.76.67:" in l})
    url = sys.argv[1]
    t = m.tick_t(); data = t.encode()
    a, b, pub = open_transport(url), open_transport(url), open_transport(url)
    plain = open_transport(url.replace("&zone_ports=1", ""))
    a.subscribe("DIRAC_Z3_TICK_ACK"); a.subscribe("DIRAC_Z3_LEADER")
    b.subscribe("DIRAC_Z4_SNAPSHOT")
    plain.subscribe("DIRAC_Z3_TICK_ACK")
    time.sleep(0.2)
    for ch in ("DIRAC_Z3_TICK_ACK", "DIRAC_Z4_SNAPSHOT", "DIRAC_Z3_LEADER", "DIRAC_Z4_DB_UPDATE"):
        pub.publish(ch, data)
    got = {}
    for name, bus in (("a", a), ("b", b), ("plain", plain)):
        rx = []
        for _ in range(20):
            rx += bus.receive(0.05)
        got[name] = sorted({r.channel for r in rx})
    before = group_ports()
    b.unsubscribe("DIRAC_Z4_SNAPSHOT")
    gc.collect(); time.sleep(0.2)
    print(got["a"], got["b"], got["plain"], sorted(a.listeners), sorted(b.listeners), sorted(pub.listeners),
          before, group_ports(), sep="|")
""")


def test_zone_ports_put_channels_on_their_audiences_ports():
    """With zone_ports a bus has a receiving socket only on the ports of what
    it subscribed to (a zone's traffic to its leader is not on its members'
    port), a publisher opens none, and the last unsubscription on a port
    closes its socket; a plain listener on the URL's port hears no zone."""
    _need_netns()
    ns = f"dirac-test-{uuid.uuid4().hex[:8]}"
    subprocess.run(["ip", "netns", "add", ns], check=True, timeout=10)
    try:
        for cmd in (["link", "set", "lo", "up"], ["link", "set", "lo", "multicast", "on"],
                    ["route", "add", "224.0.0.0/4", "dev", "lo"]):
            subprocess.run(["ip", "-n", ns, *cmd], check=True, timeout=10)
        run = subprocess.run(["ip", "netns", "exec", ns, sys.executable, "-c", ZONED,
                              "udpm://239.255.76.67:7667?ttl=0&zone_ports=1"],
                             capture_output=True, text=True, timeout=60)
    finally:
        subprocess.run(["ip", "netns", "delete", ns], timeout=10)
    assert run.returncode == 0, run.stderr
    a, b, plain, a_ports, b_ports, pub_ports, before, after = run.stdout.strip().split("|")
    assert a == "['DIRAC_Z3_LEADER', 'DIRAC_Z3_TICK_ACK']" and b == "['DIRAC_Z4_SNAPSHOT']" and plain == "[]"
    z3_leader, z4_members = 132 + 3 * 3 + 1, 132 + 3 * 4  # transport/ports.py
    assert a_ports == f"[0, {z3_leader}]" and b_ports == "[]" and pub_ports == "[]"
    assert before == str([7667, 7667 + z3_leader, 7667 + z4_members])  # (plain's socket is on 7667 too)
    assert after == str([7667, 7667 + z3_leader])
