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

PUBLISH = r"""
import sys, time, lcm
bus = lcm.LCM(sys.argv[1])
for ev in lcm.EventLog(sys.argv[2], "r"):
    bus.publish(ev.channel, ev.data)
    time.sleep(0.002)
"""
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
    try:
        end = time.monotonic() + 10
        while not log.exists():
            assert time.monotonic() < end and logger.poll() is None, "lcm-logger did not start"
            time.sleep(0.05)
        time.sleep(0.3)  # its subscription is made before the file is opened; margin for the first flush
        subprocess.run(ns_exec(netns, sys.executable, "-c", PUBLISH, URL, str(d / "sent.log")), check=True, timeout=30)
        time.sleep(0.3)  # received and flushed (every 100 ms)
    finally:
        stop(logger)
    return traffic, log


@pytest.mark.processes
def test_logger_records_every_message(recorded):
    traffic, log = recorded
    assert [(ev.channel, ev.data) for ev in lcm.EventLog(str(log), "r")] == list(traffic)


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
    assert len(decoded) == len(traffic)
    for (ch, data), ev in zip(traffic, decoded):
        cls = BY_FINGERPRINT[data[:8]]
        assert (ev["channel"], ev["type"]) == (ch, cls.__name__)
        assert ev["fields"] == python_fields(cls.decode(data)), ch
    assert {ev["type"] for ev in decoded} == set(cls.__name__ for cls in BY_FINGERPRINT.values())


@pytest.mark.processes
def test_logplayer_replays_the_recorded_run(recorded, netns):
    traffic, log = recorded
    events = [(ev.channel, ev.data) for ev in lcm.EventLog(str(log), "r")]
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
