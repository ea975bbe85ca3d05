"""Render a recorded run (an LCM log: ``dirac launch --record``, ``dirac sim
--record``, lcm-logger) offline with matplotlib: ``--out run.png`` is the
final frame with every robot's path, the zones, leaders, jobs and mandates;
``run.gif`` (pillow) or ``run.mp4`` (needs ffmpeg) animates the run."""

from __future__ import annotations

import argparse
import sys

HELP = "render a recorded run (LCM log) as a PNG, GIF or MP4"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", help="an LCM log of a run")
    p.add_argument("--out", required=True, help="run.png, run.gif or run.mp4")
    p.add_argument("--map", help="MovingAI .map of the run (default: the log's scenario, else the paper's map)")
    p.add_argument("--zones", metavar="RxC", help="zone layout (default: the log's, else 3x3)")
    p.add_argument("--overlap", type=int, metavar="K", help="overlap band (default: the log's, else 1)")
    p.add_argument("--step-ms", type=float, default=100.0, help="log time per frame (default 100 ms)")
    p.add_argument("--fps", type=int, default=10, help="animation frames per second (default 10)")
    p.add_argument("--title", default="", help="title of the picture")


def run(args: argparse.Namespace) -> int:
    from ..viz.log import no_dirac, read_log
    from ..viz.model import frames
    from ..viz.render import render
    from ..viz.scene import scene_of

    log = read_log(args.log)  # LogError is a ValueError: "dirac render: error: ..."
    if log.problem:
        print(f"dirac render: warning: {log.problem}", file=sys.stderr)
    empty = no_dirac(log)
    if empty:
        raise ValueError(empty)
    scene = scene_of(log.scenario, args.map, args.zones, args.overlap)
    fr = frames(log.events, scene.layout, args.step_ms)
    title = args.title or (log.scenario or {}).get("source", "DiRAC run")
    path, n = render(fr, scene, args.out, title, args.fps)
    print(f"dirac render: {path} ({n} frame{'s' if n != 1 else ''} of {len(fr)}, "
          f"{len(fr[-1]['robots'])} robots, tick {fr[-1]['tick']})")
    return 0
