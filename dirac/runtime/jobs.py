"""``dirac-jobs``: the independent job controller as a process.

Jobs from the run's scenario (``--scenario``), a jobs file (``--jobs-file``,
``x y priority [release_ms]`` per line) or a seeded stream (``--jobs J
--seed S``, drawn as ``dirac sim`` draws them). It exits by itself once
every job is done (or refused), writing ``controller.pkl`` (the
controller with its records) first; SIGTERM writes it too.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..controller import JobController
from ..jobs_stream import random_jobs, read_jobs
from ..sim.fleet import random_starts
from ..transport import open_transport
from .clock import Clock, mark_ready, wait_go
from .loop import Runtime
from .scenario import Spec, SpecError, load_spec
from .store import dump
from .agent import bus_url

SUBSCRIBED = ("DIRAC_JOB_ACK", "DIRAC_JOB_DONE", "DIRAC_ASSIGNMENTS")


class ControllerMachine:
    """JobController behind the Machine interface (its deadline may be None)."""

    def __init__(self, ctl: JobController) -> None:
        self.ctl = ctl

    def handle(self, channel: str, data: bytes, now: float) -> list:
        return self.ctl.handle(channel, data, now)

    def on_timer(self, now: float) -> list:
        return self.ctl.on_timer(now)

    def next_deadline(self) -> float:
        d = self.ctl.deadline()
        return float("inf") if d is None else d


def seeded_spec(args) -> Spec:
    """The jobs ``dirac sim`` would draw for this seed (its rng draws the starts first)."""
    spec = Spec(map=args.map, zones=args.zones, overlap=args.overlap, starts=[], jobs=[], seed=args.seed).resolve()
    rng = np.random.default_rng(args.seed)
    random_starts(spec.grid, args.agents, rng)
    spec.jobs = read_jobs(args.jobs_file, spec.grid) if args.jobs_file else \
        random_jobs(spec.grid, spec.layout, args.jobs, rng)
    return spec


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="dirac-jobs", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", help="the run's scenario JSON")
    p.add_argument("--map")
    p.add_argument("--zones", default="3x3")
    p.add_argument("--overlap", type=int, default=1)
    p.add_argument("--agents", type=int, default=10, help="(seeded stream: the robots drawn before the jobs)")
    p.add_argument("--jobs", type=int, default=20)
    p.add_argument("--jobs-file")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--lcm-url")
    p.add_argument("--transport", default="lcm", choices=("lcm", "dds"), help="the robots' bus (default lcm)")
    p.add_argument("--run-dir", default=".")
    p.add_argument("--go-timeout", type=float, default=300.0)
    p.add_argument("--linger-s", type=float, default=0.0, help="keep answering this long after the last job")
    args = p.parse_args(argv)
    try:
        spec = load_spec(args.scenario) if args.scenario else seeded_spec(args)
    except SpecError as e:
        p.error(f"--scenario {e}")
    except (OSError, ValueError) as e:  # (the seeded stream's map, zones or jobs file)
        p.error(str(e))
    run_dir = Path(args.run_dir)
    ctl = JobController(spec.grid, spec.jobs, step_ms=spec.step_ms, layout=spec.layout, **spec.controller)
    bus = open_transport(bus_url(args.transport, args.lcm_url))
    for ch in SUBSCRIBED:
        bus.subscribe(ch)
    rt = Runtime("jobs", ControllerMachine(ctl), bus, Clock(), status_path=run_dir / "jobs.status.json",
                 status_every_s=0.2, describe=ctl.summary)
    rt.install_signals()
    mark_ready(run_dir, "jobs")
    rt.clock = Clock(wait_go(run_dir, args.go_timeout, lambda: rt.stopping))
    rt.apply(ctl.on_timer(rt.clock.now()))
    rt.run(until=ctl.done)
    if ctl.done() and args.linger_s > 0:
        rt.run(max_s=args.linger_s)
    dump(run_dir / "controller.pkl", {"controller": ctl, "wire": ctl.wire})
    bus.close()
    print(f"[jobs] stopped: {ctl.summary()}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
