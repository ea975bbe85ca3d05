"""A live view of the fleet in the browser: a small web server on 127.0.0.1
that listens to the fleet's LCM traffic (``--lcm-url``) or replays a
recorded log (``--replay run.log``: lcm-logger's format, as ``dirac launch
--record`` and ``dirac sim --record`` write it) and serves one page that
draws it on a canvas, updated over a WebSocket. Everything the page uses is
served by the package (no external network). ``--lcm-url
file://run.log?speed=1`` plays a log through LCM's own file provider
instead (as live: no seeking)."""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
import threading

from ..transport import DEFAULT_URL

HELP = "a live browser view of the fleet (or a replay of a recorded log)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group()
    src.add_argument("--lcm-url", help=f"LCM URL to listen on (default $LCM_DEFAULT_URL or {DEFAULT_URL})")
    src.add_argument("--replay", metavar="LOG", help="an LCM log to replay (play, pause, speed, seek)")
    p.add_argument("--port", type=int, default=8765, help="port on 127.0.0.1 (default 8765; 0: any free one)")
    p.add_argument("--map", help="MovingAI .map of the run (default: the log's scenario, else the paper's map)")
    p.add_argument("--zones", metavar="RxC", help="zone layout (default: the log's, else 3x3)")
    p.add_argument("--overlap", type=int, metavar="K", help="overlap band (default: the log's, else 1)")
    p.add_argument("--step-ms", type=float, default=100.0, help="replay: log time per frame (default 100 ms)")


def run(args: argparse.Namespace) -> int:
    from ..viz.log import LogError, no_dirac, read_log
    from ..viz.model import FleetModel, frames
    from ..viz.scene import scene_of
    from ..viz.server import Live, Replay, Viewer, listen_lcm, serve_forever

    say = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port must be 0..65535 (0: any free one), got {args.port}")
    if not args.step_ms > 0:
        raise ValueError(f"--step-ms must be > 0, got {args.step_ms}")
    if args.replay:
        try:
            log = read_log(args.replay)
        except LogError as e:
            say(f"dirac viz: error: {e}")
            scene = scene_of(None, args.map, args.zones, args.overlap)
            source = Replay([], args.replay, error=str(e))
        else:
            if log.problem:
                say(f"dirac viz: warning: {log.problem}")
            scene = scene_of(log.scenario, args.map, args.zones, args.overlap)
            source = Replay(frames(log.events, scene.layout, args.step_ms), args.replay, problem=log.problem)
            empty = no_dirac(log)
            if empty:
                source.frames, source.error = [], empty
                say(f"dirac viz: error: {empty}")
            else:
                say(f"dirac viz: {args.replay}: {len(log.events)} events, {len(source.frames)} frames, "
                    f"{source.frames[-1]['t'] / 1000:.1f} s of log, {len(source.frames[-1]['robots'])} robots")
    else:
        url = args.lcm_url or os.environ.get("LCM_DEFAULT_URL", DEFAULT_URL)
        scene = scene_of(None, args.map, args.zones, args.overlap)
        source = Live(url, FleetModel(scene.layout))
        threading.Thread(target=listen_lcm, args=(source,), daemon=True, name="lcm").start()
        say(f"dirac viz: listening on {url}")
    viewer = Viewer(scene, source, say)

    serving = []

    def ready(port: int) -> None:
        serving.append(port)
        print(f"dirac viz: serving http://127.0.0.1:{port}/", flush=True)

    try:
        asyncio.run(serve_forever(viewer, args.port, ready))
    except OSError as e:
        if serving:
            raise
        raise ValueError(f"cannot serve on 127.0.0.1:{args.port}: {e.strerror or e} (--port 0: any free one)") from None
    finally:
        if isinstance(source, Live):
            source.stop.set()
    return 0
