"""Recorded runs for the viewer's tests: ``dirac sim --record`` of a small
fleet (in-process, so the test can compare the log's picture with the
simulator's own ground truth), cached per session."""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

from dirac.cli import build_parser
from dirac.cli import sim as sim_cli
from dirac.sim.fleet import FleetSim

RUN = ["--agents", "10", "--jobs", "10", "--seed", "1", "--faults", "crash=robot3@5"]


@functools.lru_cache(maxsize=None)
def recorded(extra: tuple[str, ...] = ()) -> tuple[Path, FleetSim, dict]:
    """(log path, the finished FleetSim, its summary) of ``dirac sim RUN --record``."""
    path = Path(tempfile.mkdtemp(prefix="dirac-viz-")) / "run.log"
    args = build_parser().parse_args(["sim", *RUN, *extra, "--record", str(path)])
    fleet = FleetSim(sim_cli.scenario(args, args.seed))
    log = sim_cli._recorder(args, fleet)
    try:
        res = fleet.run()
    finally:
        log.close()
    return path, fleet, res.summary
