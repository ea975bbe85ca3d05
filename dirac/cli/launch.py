"""Run a scenario as real processes: the world (``dirac-world``), one
``dirac-agent`` per robot and the job controller (``dirac-jobs``), over
LCM (or DDS). Same scenario options as ``dirac sim``, so the two runs'
digests can be compared; prints the same figures (``--json``: the same
JSON), and stops every process it started.

LCM: ``--isolate`` runs everything in a private network namespace it
creates and deletes, over udpm:// multicast; without it, over tcpq:// to
a hub on 127.0.0.1 that it starts (multicast never leaves a namespace
here)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..runtime.hal_links import parse_hal_mix, parse_robot_faults
from ..runtime.launcher import Launch, LaunchConfig
from ..runtime.scenario import Spec
from ..sim.faults import parse_faults
from . import sim
from ..sim.fleet import FleetSim
from .common import emit

HELP = "run a scenario as real processes (world, agents, job controller)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    sim.add_arguments(p, arenas_flag=False)
    p.add_argument("--isolate", action="store_true", help="a private network namespace for the run (root)")
    p.add_argument("--transport", default="lcm", choices=("lcm", "dds"), help="the robots' bus (default lcm)")
    p.add_argument("--lcm-url", help="udpm://... (needs --isolate) or tcpq://127.0.0.1:PORT")
    p.add_argument("--time-limit", type=float, default=120.0, metavar="S", help="wall seconds after the start (default 120)")
    p.add_argument("--run-dir", help="reports, logs and state dirs (default: a new temp dir)")
    p.add_argument("--png", metavar="FILE", help="a picture of the run (map, zones, leaders, paths)")
    p.add_argument("--hal-mix", metavar="MIX", help="robots' links in id order, e.g. sim:20,can:5,mavlink:5, or "
                   "by robot, e.g. 3=can,7=mavlink (CAN needs --isolate); each CAN/MAVLink robot gets an emulator")
    p.add_argument("--robot-fault", action="append", default=[], metavar="R:KIND:N",
                   help="inject a fault into robot R's emulator (sim_backend.robot_faults), e.g. 3:stall:2")
    p.add_argument("--compare-sim", action="store_true",
                   help="also run the scenario in dirac sim and compare the digests")


# Round timeouts for a fleet of processes sharing a few cores: a process may
# wait its turn for hundreds of ms, and a timeout that fires makes a decision
# depend on timing. Only their firing changes a decision, so with these the
# run is still comparable with `dirac sim` (which uses the defaults).
# Re-sends are rarer and back off: every one a leader
# multicasts costs every process a receive and its members an answer, and at
# 30 robots on 2 cores the defaults made 28 messages per robot per tick
# instead of 12 (bench/process_bench.py). (Summaries every 200 ms instead
# of 100 changed the digest: a timing dependence not yet found.)
# Failure detection waits longer too: at 100 processes on 2 cores a heartbeat
# can wait its turn for a second, and with the simulator's 800 ms the fleet
# changed super-leader 18 times in 120 s (0/200 jobs done; with these, and
# re-sends backing off up to 4x, none, and 117/200).
# Heartbeats (and with them the re-announcements of every zone's leader, each
# fifth beat, to every robot) every 250 ms: at 30 robots they were 5.9 of the
# 22 messages a robot heard per tick, now 2.7; the same digest as dirac sim.
PROCESS_TIMEOUTS = {"state_timeout_ms": 1000.0, "exec_timeout_ms": 4000.0,
                    "retransmit_ms": 60.0, "resend_backoff": 16,
                    "confidence_ms": 2000.0, "election_ms": 3000.0, "leader_timeout_ms": 3000.0,
                    "heartbeat_ms": 250.0}
# The controller polls every job a leader holds (a lost confirmation is
# answered, a new leader verifies what it inherited: zone_jobs.VERIFY_ROUNDS
# rounds) every 1.5 s rather than 0.5 s: like heartbeats, polls come by the
# clock, so the slower the rounds the more of them per round (at 30 robots
# 0.88 of what a robot hears per tick; more at 100, with 200 jobs).
PROCESS_CONTROLLER = {"poll_ms": 1500.0}


def spec_of(args: argparse.Namespace) -> Spec:
    sc = sim.scenario(args, args.seed)
    return Spec(map=args.map, zones=args.zones, overlap=args.overlap, starts=list(sc.starts), jobs=list(sc.jobs),
                seed=args.seed, step_ms=sc.step_ms, balance=sc.balance, max_ticks=sc.max_ticks,
                protocol=dict(PROCESS_TIMEOUTS), controller=dict(PROCESS_CONTROLLER)).resolve()


def launch(args: argparse.Namespace, progress=None) -> dict:
    if args.sweep:
        raise ValueError("--sweep is dirac sim's")
    spec = spec_of(args)
    if getattr(args, "hal_mix", None):
        spec.hals = parse_hal_mix(args.hal_mix, spec.roster)
    cfg = LaunchConfig(spec, parse_faults(args.faults), transport=args.transport, lcm_url=args.lcm_url,
                       isolate=args.isolate, record=args.record, time_limit_s=args.time_limit,
                       run_dir=Path(args.run_dir) if args.run_dir else None,
                       robot_faults=parse_robot_faults(getattr(args, "robot_fault", [])))
    return Launch(cfg, progress).run()


def timing_line(timing: dict[str, int]) -> str:
    fired = {k: v for k, v in sorted(timing.items()) if v}
    if not fired:
        return "what timing decided: nothing (no timeout fired, no message came after its round)"
    return "what timing decided: " + ", ".join(f"{k} {v}" for k, v in fired.items())


def run(args: argparse.Namespace) -> int:
    out = launch(args, lambda s: print(s, file=sys.stderr, flush=True))
    s = out["summary"]
    emit(s, args.json, f"dirac launch: {args.agents} robots, {args.jobs} jobs, seed {args.seed}, "
                       f"{'isolated ' if args.isolate else ''}{s['lcm_url']}")
    if not args.json:
        for line in out["fault_log"]:
            print(f"  fault: {line}")
    out_file = sys.stderr if args.json else sys.stdout
    print(timing_line(s.get("timing", {})), file=out_file)
    rec = s.get("recorded")
    if rec:
        cut = f"; cut off mid-event: {', '.join(rec['truncated'])}" if rec["truncated"] else ""
        print(f"recorded: {rec['path']} ({rec['events']} events from {rec['ports']} port"
              f"{'s' if rec['ports'] > 1 else ''}){cut}", file=out_file)
    if args.compare_sim:
        d = FleetSim(sim.scenario(args, args.seed)).run().summary["digest"]
        same = "the same run" if d == s["digest"] else "a different run (see what timing decided above)"
        print(f"dirac sim of this scenario: digest {d}: {same}", file=out_file)
    if args.png:
        from ..viz.run import render_run
        print(f"picture: {render_run(out['run'], args.png)}", file=sys.stderr if args.json else sys.stdout)
    if out["violations"]:
        print(f"dirac launch: invariants violated: {out['violations']}", file=sys.stderr)
        return 1
    if not s["finished"]:
        print(f"dirac launch: not finished: {s['jobs_done']}/{s['jobs_published']} jobs done in {s['ticks']} ticks "
              f"({s['stopped_by']})", file=sys.stderr)
        return sim.UNFINISHED
    return 0
