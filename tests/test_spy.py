"""lcm-spy's view of DiRAC: dirac_types.jar decodes real DiRAC traffic, and a
recorded run replays with lcm-logplayer.

Inside a private network namespace (created and deleted here: multicast never
leaves it): lcm-logger records what lcm Python publishes over udpm (ttl=0) —
a short fleet run's messages plus one of every other type — then a small Java
program, compiled now against lcm.jar and the jar, decodes every event of the
log by fingerprint and its fields are compared with what Python sent."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import lcm
import pytest

import dirac_msgs
from dirac.cli import main as dirac_main
from dirac.cli import spy

from dirac_traffic import every_type_traffic

URL = "udpm://239.255.76.67:7667?ttl=0"
JAVA_SRC = Path(__file__).parent / "java" / "DecodeLog.java"
BIN = spy.lcm_prefix() / "bin"  # the real binaries, not the venv's wrappers
BY_FINGERPRINT = {getattr(dirac_msgs, n)._get_packed_fingerprint(): getattr(dirac_msgs, n)
                  for n in dir(dirac_msgs) if n.endswith("_t")}

PROBE = "DIRAC_SPY_PROBE"
# Probes before the traffic (until the logger has one: it is listening) and after
# it (lcm-logger flushes when an event comes in: the probes push the last ones out).
PUBLISH = r"""
import select, sys, time, lcm
bus = lcm.LCM(sys.argv[1])

def probe_until_told():
    while not select.select([sys.stdin], [], [], 0.1)[0]:
        bus.publish("%s", b"probe")
    sys.stdin.readline()

probe_until_told()
for ev in lcm.EventLog(sys.argv[2], "r"):
    bus.publish(ev.channel, ev.data)
    time.sleep(0.002)
probe_until_told()
""" % PROBE
SUBSCRIBE = r"""
import sys, time, lcm
bus, got = lcm.LCM(sys.argv[1]), []
bus.subscribe(".*", lambda ch, data: got.append((ch, data)))
print("ready", flush=True)
end = time.monotonic() + 15
while len(got) < int(sys.argv[2]) and time.monotonic() < end:
    bus.handle_timeout(100)
for ch, data in got:
    print(ch, data.hex(), flush=True)
"""


def test_spy_check_finds_java_and_the_jar(capsys):
    if shutil.which("java") is None:
        pytest.skip("no java")
    assert dirac_main(["spy", "--check", "--lcm-url", "memq://"]) == 0
    out = capsys.readouterr().out
    assert f"CLASSPATH={spy.types_jar()}" in out and "--lcm-url=memq://" in out
    assert spy.missing_types(spy.types_jar()) == []


def test_spy_says_what_is_missing(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("DIRAC_TYPES_JAR", str(tmp_path / "none.jar"))
    assert dirac_main(["spy", "--check"]) == 2
    assert "none.jar not found" in capsys.readouterr().err


# -- in a namespace

def ns_exec(ns: str, *cmd: str) -> list[str]:
    return ["ip", "netns", "exec", ns, *cmd]


@pytest.fixture(scope="module")
def netns():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("needs root and iproute2 for a private network namespace")
    ns = f"dirac-spy-{os.getpid()}"
    subprocess.run(["ip", "netns", "add", ns], check=True)
    try:
        for cmd in (["ip", "link", "set", "lo", "up"], ["ip", "link", "set", "lo", "multicast", "on"],
                    ["ip", "route", "add", "224.0.0.0/4", "dev", "lo"]):
            subprocess.run(ns_exec(ns, *cmd), check=True)
        yield ns
    finally:
        subprocess.run(["ip", "netns", "del", ns], check=False)


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT) -> None:
    """Stop a process this test started (its own group), by pid."""
    if proc.poll() is None:
        os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def logged(log: Path) -> list[tuple[str, bytes]]:
    try:
        return [(ev.channel, ev.data) for ev in lcm.EventLog(str(log), "r")]
    except Exception:  # not created yet, or an event half flushed
        return []


def wait_logged(log: Path, done, logger: subprocess.Popen, timeout_s: float = 10.0) -> None:
    end = time.monotonic() + timeout_s
    while not done(logged(log)):
        assert time.monotonic() < end and logger.poll() is None, "lcm-logger did not record in time"
        time.sleep(0.05)


def real_events(log: Path) -> list[tuple[str, bytes]]:
    return [e for e in logged(log) if e[0] != PROBE]


@pytest.fixture(scope="module")
def recorded(netns, tmp_path_factory):
    """(traffic sent, the lcm-logger log of it)."""
    d = tmp_path_factory.mktemp("spy")
    traffic = every_type_traffic()
    sent = lcm.EventLog(str(d / "sent.log"), "w", overwrite=True)
    for k, (ch, data) in enumerate(traffic):
        sent.write_event(k, ch, data)
    sent.close()
    log = d / "run.log"
    logger = subprocess.Popen(ns_exec(netns, str(BIN / "lcm-logger"), "-q", "-f", f"--lcm-url={URL}", str(log)),
                              start_new_session=True)
    pub = subprocess.Popen(ns_exec(netns, sys.executable, "-c", PUBLISH, URL, str(d / "sent.log")),
                           stdin=subprocess.PIPE, text=True, start_new_session=True)
    try:
        wait_logged(log, lambda evs: evs, logger)  # a probe in the log: the logger is listening
        pub.stdin.write("go\n")
        pub.stdin.flush()
        wait_logged(log, lambda evs: len([e for e in evs if e[0] != PROBE]) >= len(traffic), logger)
        pub.communicate("stop\n", timeout=10)
    finally:
        stop(pub, signal.SIGKILL)
        stop(logger)
    return traffic, log


@pytest.mark.processes
def test_logger_records_every_message(recorded):
    traffic, log = recorded
    assert real_events(log) == list(traffic)


def python_fields(msg):
    """Fields as the Java classes see them: LCM byte is a signed Java byte."""
    out = {}
    for name, ty in zip(msg.__slots__, msg.__typenames__):
        v = getattr(msg, name)
        if ty == "byte":
            v = [(b ^ 0x80) - 0x80 for b in v] if isinstance(v, (bytes, bytearray)) else (v ^ 0x80) - 0x80
        elif ty.startswith("dirac_msgs."):
            v = [python_fields(x) for x in v] if isinstance(v, (list, tuple)) else python_fields(v)
        elif isinstance(v, tuple):
            v = list(v)
        out[name] = v
    return out


@pytest.mark.processes
def test_java_classes_decode_every_logged_event(recorded, tmp_path):
    if shutil.which("javac") is None or shutil.which("java") is None:
        pytest.skip("javac/java missing (make deps installs default-jdk-headless)")
    jar = spy.types_jar()
    if not jar.is_file():
        pytest.skip(f"{jar} not built (no JDK when the package was installed)")
    traffic, log = recorded
    cp = os.pathsep.join([str(spy.lcm_jar()), str(jar)])
    subprocess.run(["javac", "--release", "11", "-cp", cp, "-d", str(tmp_path), str(JAVA_SRC)], check=True, timeout=60)
    out = subprocess.run(["java", "-cp", os.pathsep.join([str(tmp_path), cp]), "DecodeLog", str(log), str(jar)],
                         check=True, timeout=60, capture_output=True, text=True).stdout
    decoded = [json.loads(line) for line in out.splitlines()]
    probes = [ev for ev in decoded if ev["channel"] == PROBE]
    assert probes and all(ev["type"] is None for ev in probes)  # not a DiRAC message: recognised as none
    decoded = [ev for ev in decoded if ev["channel"] != PROBE]
    assert len(decoded) == len(traffic)
    for (ch, data), ev in zip(traffic, decoded):
        cls = BY_FINGERPRINT[data[:8]]
        assert (ev["channel"], ev["type"]) == (ch, cls.__name__)
        assert ev["fields"] == python_fields(cls.decode(data)), ch
    assert {ev["type"] for ev in decoded} == set(cls.__name__ for cls in BY_FINGERPRINT.values())


@pytest.mark.processes
def test_logplayer_replays_the_recorded_run(recorded, netns):
    traffic, log = recorded
    events = logged(log)  # probes included: the player replays everything
    sub = subprocess.Popen(ns_exec(netns, sys.executable, "-c", SUBSCRIBE, URL, str(len(events))),
                           stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert sub.stdout.readline().strip() == "ready"
        subprocess.run(ns_exec(netns, str(BIN / "lcm-logplayer"), "-s", "4", f"--lcm-url={URL}", str(log)),
                       check=True, timeout=30)
        out, _ = sub.communicate(timeout=20)
    finally:
        stop(sub, signal.SIGKILL)
    got = [(line.split()[0], bytes.fromhex(line.split()[1])) for line in out.splitlines()]
    assert got == events
