"""``dirac viz``'s server without a browser: the page and its files over
HTTP on 127.0.0.1, the replay protocol over the WebSocket (meta, a full
picture, deltas, pause / seek / speed), and the live path over a real LCM
bus (a tcpq hub on 127.0.0.1, the messages of a recorded run published to
it)."""

from __future__ import annotations

import json
import shutil
import subprocess
import time
import urllib.error
import urllib.request

import lcm
import pytest
from websockets.sync.client import connect

from dirac.runtime.launcher import LCM_SITE, free_port
from dirac.viz.log import read_log

from viz_browser import VizServer
from viz_runs import recorded


@pytest.fixture(scope="module")
def server():
    with VizServer("--replay", str(recorded()[0])) as s:
        yield s


def ws_url(server) -> str:
    return server.url.replace("http://", "ws://") + "ws"


def get(url: str) -> tuple[int, str, bytes]:
    try:
        with urllib.request.urlopen(url, timeout=5) as r:
            return r.status, r.headers["Content-Type"], r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.headers["Content-Type"], b""


def test_serves_the_page_and_nothing_else(server):
    assert server.url.startswith("http://127.0.0.1:")
    status, kind, body = get(server.url)
    assert status == 200 and kind.startswith("text/html") and b'<canvas id="map"' in body
    assert b"http" not in body.replace(b"http-equiv", b"")  # no external script or style
    status, kind, body = get(server.url + "viz.js")
    assert status == 200 and "javascript" in kind and b"new WebSocket" in body
    assert get(server.url + "viz.css")[0] == 200
    for bad in ("nope.js", "..%2F..%2Fpyproject.toml", "static/viz.js", "log.py"):
        assert get(server.url + bad)[0] == 404, bad


def test_replay_protocol(server):
    frames_total = None
    with connect(ws_url(server)) as ws:
        meta = json.loads(ws.recv(timeout=30))
        assert meta["type"] == "meta" and meta["mode"] == "replay" and meta["error"] is None
        assert meta["width"] == 30 and len(meta["zones"]) == 9 and len(meta["cells"]) == 900
        frames_total = meta["frames"]
        first = json.loads(ws.recv(timeout=30))
        assert first["type"] == "full" and first["i"] == 0 and first["playing"] is True
        nxt = json.loads(ws.recv(timeout=30))
        assert nxt["type"] == "delta" and nxt["i"] == 1
        ws.send(json.dumps({"cmd": "pause"}))
        msg = json.loads(ws.recv(timeout=30))
        while msg["type"] != "state":  # a delta may have been on its way
            msg = json.loads(ws.recv(timeout=30))
        assert msg["playing"] is False
        with pytest.raises(TimeoutError):
            ws.recv(timeout=0.5)  # paused: nothing more comes
        ws.send(json.dumps({"cmd": "seek", "frame": 30}))
        full = json.loads(ws.recv(timeout=30))
        assert full["type"] == "full" and full["i"] == 30 and full["playing"] is False
        ws.send(json.dumps({"cmd": "seek", "frame": 10 ** 6}))
        assert json.loads(ws.recv(timeout=30))["i"] == frames_total - 1  # clamped
        ws.send(json.dumps({"cmd": "speed", "value": 8}))
        assert json.loads(ws.recv(timeout=30))["speed"] == 8
        for junk in ("not json", "[1]", json.dumps({"cmd": "speed", "value": "fast"}),
                     json.dumps({"cmd": "speed", "value": -1}), json.dumps({"cmd": "seek", "frame": None})):
            ws.send(junk)  # ignored, or the state unchanged
        states = [json.loads(ws.recv(timeout=30)) for _ in range(2)]
        assert [(m["type"], m["speed"]) for m in states] == [("state", 8), ("state", 8)]
        seek = json.loads(ws.recv(timeout=30))
        assert seek["type"] == "full" and seek["i"] == frames_total - 1
        ws.send(json.dumps({"cmd": "play"}))  # at the end: starts over
        got = [json.loads(ws.recv(timeout=30)) for _ in range(3)]
        assert [(g["type"], g["i"], g["playing"]) for g in got] == [("full", 0, True), ("delta", 1, True),
                                                                    ("delta", 2, True)]


def test_live_view_of_a_real_bus():
    """A tcpq hub on 127.0.0.1 (lcm's TCPService): the viewer and a publisher join it."""
    if shutil.which("java") is None:
        pytest.skip("java not found: the tcpq hub is lcm's Java TCPService")
    port = free_port()
    hub = subprocess.Popen(["java", "-cp", str(LCM_SITE / "share" / "java" / "lcm.jar"), "lcm.lcm.TCPService",
                            str(port)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        url = f"tcpq://127.0.0.1:{port}"
        end = time.monotonic() + 20
        bus = None
        while bus is None:
            try:
                bus = lcm.LCM(url)
            except RuntimeError:
                if time.monotonic() > end:
                    raise
                time.sleep(0.2)
        with VizServer("--lcm-url", url) as s, connect(ws_url(s)) as ws:
            assert json.loads(ws.recv(timeout=30))["mode"] == "live"
            time.sleep(0.5)  # the viewer's own LCM client joins the hub
            events = read_log(recorded()[0]).events
            for ev in events[: len(events) // 2]:
                bus.publish(ev.channel, ev.data)
            robots: dict[int, list] = {}
            tick, deadline = -1, time.monotonic() + 60
            while (len(robots) < 10 or tick < 5) and time.monotonic() < deadline:
                msg = json.loads(ws.recv(timeout=30))
                if msg["type"] in ("full", "delta"):
                    robots.update({r[0]: r for r in msg["robots"]})
                    tick = msg["tick"]
            assert sorted(robots) == list(range(10)) and tick >= 5
            assert "listening on tcpq://" in s.stderr()
    finally:
        hub.terminate()
        hub.wait(timeout=10)


def test_a_log_without_dirac_traffic_is_an_error(tmp_path):
    from dirac.viz.log import LogWriter

    other = tmp_path / "other.log"
    w = LogWriter(other)
    w.write(0.0, "ROBOT_POSE", b"\x01")
    w.close()
    with VizServer("--replay", str(other)) as s, connect(ws_url(s)) as ws:
        meta = json.loads(ws.recv(timeout=30))
        assert meta["frames"] == 0 and "no DiRAC messages" in meta["error"]
        err = json.loads(ws.recv(timeout=30))
        assert err["type"] == "error" and "ROBOT_POSE" in err["message"]
        assert "no DiRAC messages" in s.stderr()
