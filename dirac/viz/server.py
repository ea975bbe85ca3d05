"""``dirac viz``'s web server: one page (served from dirac/viz/static) and a
WebSocket (``/ws``) on 127.0.0.1 that streams the fleet model's pictures:
``meta`` once, then a ``full`` picture and ``delta``s (only the rows that
changed). A thin edge over the pure model: a replay plays the frames of a
log (play, pause, speed, seek, one player per page); live, a thread reads
the LCM bus and every STEP_S the model's picture goes to every page.

Library: ``websockets`` (the RFC 6455 handshake and framing, and plain HTTP
for the page on the same port)."""

from __future__ import annotations

import asyncio
import json
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from websockets.asyncio.server import ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

from .log import Event
from .model import STATUS, FleetModel, delta
from .scene import Scene, meta

STATIC = Path(__file__).with_name("static")
TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
         ".css": "text/css; charset=utf-8", ".png": "image/png"}
STEP_S = 0.1  # live: a picture every 100 ms
MAX_WAIT_S = 1.0  # replay: a quiet gap in the log is played in at most this
MAX_LAG_S = 0.25  # replay: a player this late (a slow machine) drops the lag rather than catch up
SPEEDS = (0.25, 0.5, 1, 2, 4, 8, 16, 64)
Say = Callable[[str], None]


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


@dataclass
class Replay:
    frames: list[dict]
    source: str
    problem: str | None = None  # shown on the page and printed
    error: str | None = None  # nothing to play: this instead


@dataclass
class Live:
    url: str
    model: FleetModel
    pending: list[Event] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    problem: str | None = None
    stop: threading.Event = field(default_factory=threading.Event)


def static_response(path: str) -> Response:
    name = "index.html" if path in ("/", "/index.html") else path.lstrip("/")
    f = STATIC / name
    if "/" in name or f.suffix not in TYPES or not f.is_file():
        return Response(404, "Not Found", Headers({"Content-Type": "text/plain"}), b"not found\n")
    body = f.read_bytes()
    return Response(200, "OK", Headers({"Content-Type": TYPES[f.suffix], "Content-Length": str(len(body)),
                                        "Cache-Control": "no-store"}), body)


class Viewer:
    def __init__(self, scene: Scene, source: Replay | Live, say: Say = _say) -> None:
        self.scene, self.source, self.say = scene, source, say
        self.clients: set[ServerConnection] = set()
        self.picture: dict | None = None  # live: the latest picture sent

    def _meta(self) -> dict:
        d = {"type": "meta", **meta(self.scene), "status": list(STATUS), "speeds": list(SPEEDS)}
        src = self.source
        if isinstance(src, Replay):
            d.update(mode="replay", source=src.source, frames=len(src.frames), problem=src.problem,
                     error=src.error, duration=src.frames[-1]["t"] if src.frames else 0)
        else:
            d.update(mode="live", source=src.url, frames=0, problem=src.problem, error=None, duration=0)
        return d

    def process_request(self, connection: ServerConnection, request: Request) -> Response | None:
        if request.path.split("?")[0] == "/ws":
            return None  # the WebSocket handshake
        return static_response(request.path.split("?")[0])

    async def handler(self, ws: ServerConnection) -> None:
        try:
            await ws.send(json.dumps(self._meta()))
            if isinstance(self.source, Replay):
                await self._play(ws, self.source)
            else:
                await self._follow(ws)
        except ConnectionClosed:
            pass

    # -- replay: one player per page ------------------------------------------
    async def _play(self, ws: ServerConnection, rep: Replay) -> None:
        if rep.error or not rep.frames:
            await ws.send(json.dumps({"type": "error", "message": rep.error or f"{rep.source}: no frames"}))
            await ws.wait_closed()
            return
        commands: asyncio.Queue = asyncio.Queue()

        async def read() -> None:
            async for text in ws:
                try:
                    cmd = json.loads(text)
                except ValueError:
                    continue
                if isinstance(cmd, dict):
                    await commands.put(cmd)
            await commands.put(None)

        reader = asyncio.create_task(read())
        frames, i, playing, speed = rep.frames, 0, True, 1.0
        loop = asyncio.get_running_loop()
        sent, due = loop.time(), None  # when frame i was sent, when frame i + 1 is due
        try:
            playing = len(frames) > 1
            await self._send_state(ws, frames[0], "full", playing, speed)
            while True:
                timeout = None
                if playing and i + 1 < len(frames):
                    if due is None:  # frame i + 1 is due this long after frame i was sent
                        due = sent + min(MAX_WAIT_S, (frames[i + 1]["t"] - frames[i]["t"]) / 1000.0 / speed)
                    timeout = max(0.0, due - loop.time())
                try:
                    cmd = await asyncio.wait_for(commands.get(), timeout)
                except asyncio.TimeoutError:
                    i += 1
                    playing = playing and i + 1 < len(frames)
                    sent, due = max(due, loop.time() - MAX_LAG_S), None  # late: catch up, but not in a burst
                    await self._send_state(ws, delta(frames[i - 1], frames[i]), "delta", playing, speed)
                    continue
                sent, due = loop.time(), None  # a command: count from now
                if cmd is None:
                    return
                op = cmd.get("cmd")
                if op == "play":
                    playing = True
                    if i + 1 >= len(frames):  # from the end: start over, from a whole picture
                        i = 0
                        await self._send_state(ws, frames[0], "full", playing, speed)
                        continue
                elif op == "pause":
                    playing = False
                elif op == "speed":
                    speed = _number(cmd.get("value"), speed, float)
                elif op == "seek":
                    i = max(0, min(len(frames) - 1, _number(cmd.get("frame"), i, int)))
                    playing = playing and i + 1 < len(frames)
                    await self._send_state(ws, frames[i], "full", playing, speed)
                    continue
                await self._send_state(ws, None, "state", playing, speed, i)
        finally:
            reader.cancel()

    async def _send_state(self, ws, pic: dict | None, kind: str, playing: bool, speed: float,
                          i: int | None = None) -> None:
        msg = {"type": kind, "playing": playing, "speed": speed}
        if pic is not None:
            msg.update(pic)
        else:
            msg["i"] = i
        await ws.send(json.dumps(msg, separators=(",", ":")))

    # -- live ----------------------------------------------------------------
    async def _follow(self, ws: ServerConnection) -> None:
        self.clients.add(ws)
        try:
            if self.picture is not None:
                await ws.send(json.dumps({"type": "full", "playing": True, "speed": 1, **self.picture}))
            await ws.wait_closed()
        finally:
            self.clients.discard(ws)

    async def broadcast_live(self) -> None:
        live = self.source
        assert isinstance(live, Live)
        told = None
        while True:
            await asyncio.sleep(STEP_S)
            with live.lock:
                batch, live.pending = live.pending, []
            for ev in batch:
                live.model.apply(ev)
            if live.problem and live.problem != told:
                told = live.problem
                self.say(f"dirac viz: {live.problem}")
                for ws in list(self.clients):
                    await _send_quiet(ws, {"type": "error", "message": live.problem})
            if not batch and self.picture is not None:
                continue
            pic = live.model.picture()
            pic["i"] = (self.picture or {}).get("i", -1) + 1
            msg = {"type": "full", **pic} if self.picture is None else {"type": "delta", **delta(self.picture, pic)}
            msg.update(playing=True, speed=1)
            self.picture = pic
            text = json.dumps(msg, separators=(",", ":"))
            for ws in list(self.clients):
                await _send_quiet(ws, text)


def _number(value, default, kind):
    """A page's number (a speed > 0, a frame), or ``default`` for anything else."""
    try:
        x = kind(value)
    except (TypeError, ValueError, OverflowError):
        return default
    return x if x == x and (kind is int or 0 < x < 1e6) else default


async def _send_quiet(ws: ServerConnection, msg) -> None:
    try:
        await ws.send(msg if isinstance(msg, str) else json.dumps(msg))
    except ConnectionClosed:
        pass


def listen_lcm(live: Live) -> None:
    """The LCM thread: every message into ``live.pending`` (log-relative ms)."""
    import time

    import lcm

    try:
        bus = lcm.LCM(live.url)
    except Exception as e:  # lcm raises RuntimeError for a bad URL
        live.problem = f"cannot open LCM URL {live.url}: {e}"
        return
    t0 = time.monotonic()

    def got(channel: str, data: bytes) -> None:
        with live.lock:
            live.pending.append(Event((time.monotonic() - t0) * 1000.0, channel, bytes(data)))

    bus.subscribe(".*", got)
    while not live.stop.is_set():
        try:
            bus.handle_timeout(100)
        except OSError:  # file:// provider: the end of the log
            live.problem = f"{live.url}: end of the log (the picture stays at its last state)"
            return


async def serve_forever(viewer: Viewer, port: int, ready: Callable[[int], None] | None = None) -> None:
    async with serve(viewer.handler, "127.0.0.1", port, process_request=viewer.process_request,
                     max_size=1 << 20, ping_interval=None) as server:
        bound = next(iter(server.sockets)).getsockname()[1]
        if ready:
            ready(bound)
        if isinstance(viewer.source, Live):
            await viewer.broadcast_live()
        else:
            await asyncio.Future()
