"""``dirac-agent``: one robot as an OS process.

    dirac-agent --id 7 --hal sim --config run/scenario.json --run-dir run/

Builds the robot's Node from the scenario (map, zones, roster, protocol
knobs) and its stable storage (a restarted robot reloads what it
persisted), asks the HAL where it stands, waits for the run's start signal,
then runs the real-time loop until SIGINT/SIGTERM. At exit it writes
``agent-N.pkl``: the zone state it holds (the launcher's lost-job check)
and its counters.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from hal import hal_options, open_hal

from ..protocol.jobs import path_cost
from ..protocol.node import Node
from ..protocol.planner import ZonePlanner
from ..transport import dds_url, lcm_url as default_lcm_url, open_transport
from ..world.distance import Distances
from .clock import Clock, mark_ready, wait_go
from .loop import Runtime
from .scenario import SpecError, load_spec
from .store import StateDir, dump


def bus_url(transport: str, lcm_url: str | None) -> str:
    if transport == "dds":
        return dds_url()
    return default_lcm_url(lcm_url)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dirac-agent", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--id", type=int, required=True, help="robot id")
    p.add_argument("--hal", default="sim", help="HAL spec (default sim)")
    p.add_argument("--transport", default="lcm", choices=("lcm", "dds"))
    p.add_argument("--lcm-url", help="LCM URL (default: $LCM_DEFAULT_URL or udpm)")
    p.add_argument("--map", help="MovingAI .map (default: the config's, or the paper's)")
    p.add_argument("--zones", metavar="RxC")
    p.add_argument("--overlap", type=int, metavar="K")
    p.add_argument("--config", required=True, help="scenario JSON/TOML (roster, zones, protocol knobs)")
    p.add_argument("--run-dir", default=".", help="start barrier and reports (default .)")
    p.add_argument("--state-dir", help="stable storage (default RUN_DIR/state/robot-N)")
    p.add_argument("--no-fsync", action="store_true", help="persist without fdatasync (a kill -9 loses nothing; a power cut may)")
    p.add_argument("--go-timeout", type=float, default=300.0)
    return p


def build_node(args, spec, cell: int, stable: dict, incarnation: int, now: float) -> Node:
    grid, layout = spec.grid, spec.layout
    dist = Distances(grid)
    planner = ZonePlanner(grid, layout, spec.planner_config(), dist)
    return Node(args.id, cell, grid, layout, spec.protocol_config(), planner, path_cost(dist), spec.roster,
                incarnation=incarnation, now=now, balance=spec.balance, stable=stable or None)


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    try:
        spec = load_spec(args.config, map_override=args.map, zones=args.zones, overlap=args.overlap)
    except SpecError as e:
        p.error(f"--config {e}")
    if not 0 <= args.id < spec.roster:
        p.error(f"--id {args.id} is not in the roster 0..{spec.roster - 1}")
    run_dir = Path(args.run_dir)
    url = bus_url(args.transport, args.lcm_url)
    hal_spec = args.hal if ":" in args.hal or args.hal != "sim" else f"sim:{bus_url('lcm', args.lcm_url)}"
    try:
        hal = open_hal(args.id, hal_spec, **hal_options(hal_spec, spec))
    except OSError as e:  # (HalError, MavlinkError, a CAN interface that is not there)
        p.error(f"--hal {args.hal}: {e}")
    bus = open_transport(url)
    # the restart count goes up only once the robot can start: a start refused
    # for a bad HAL is no restart (the next start is still the first)
    store = StateDir(args.state_dir or run_dir / "state" / f"robot-{args.id}", fsync=not args.no_fsync)
    stable, incarnation = store.load(), store.bump()
    hal.wait_pose(60.0)
    # a first start is built before the epoch, as of time 0 (as the simulator does);
    # a restart joins a running fleet, built at its real time
    node = None if incarnation else build_node(args, spec, hal.pose(), stable, incarnation, 0.0)
    name = f"agent-{args.id}"
    rt = Runtime(name, node, bus, Clock(), hal=hal, store=store, status_path=run_dir / f"{name}.status.json",
                 describe=lambda: _describe(rt.machine, hal), status_in_place=True)
    rt.install_signals()
    mark_ready(run_dir, name)
    rt.clock = Clock(wait_go(run_dir, args.go_timeout, lambda: rt.stopping))
    if node is None:
        hal.wait_pose(10.0)
        node = build_node(args, spec, hal.pose(), stable, incarnation, rt.clock.now())
    rt.machine = node
    rt.apply(node.start(rt.clock.now()))
    profiled(rt, args.id)
    dump(run_dir / f"{name}.pkl", report(node, rt))
    store.close()
    hal.close()
    bus.close()
    return 0


def profiled(rt: Runtime, robot: int) -> None:
    """rt.run(), under cProfile when DIRAC_PROFILE_ROBOT names this robot
    (stats to $DIRAC_PROFILE_OUT: the process bench's profile), in CPU time."""
    if os.environ.get("DIRAC_PROFILE_ROBOT") != str(robot):
        rt.run()
        return
    import cProfile

    prof = cProfile.Profile(time.process_time)  # CPU, not the wall clock select() waits on
    prof.runcall(rt.run)
    prof.dump_stats(os.environ.get("DIRAC_PROFILE_OUT", f"agent-{robot}.prof"))


def _describe(node: Node, hal) -> dict:
    s = node.status()
    return {"tick": s["tick"], "cell": s["cell"], "job": s["job"], "leads": s["leads"], "super": s["super"],
            "wire_dropped": s["dropped"], "hal_resent": getattr(hal, "resent", 0),
            "hal_fault": hal.health().fault_code, "hal_faulted": getattr(hal, "faulted", "")}


def held(node: Node) -> dict:
    """The zone states a node holds, as ``runtime.results`` reads them back
    for ``lost_jobs``: its agreed snapshots, and each zone it leads with the
    leader's working state (what it holds beyond its last snapshot)."""
    leading = {z: {"snapshot": ldr.snapshot, "new_jobs": dict(ldr.jobs.new_jobs), "tick": ldr.tick,
                   "term": ldr.term, "pool": sorted(ldr.state.pool), "done": sorted(ldr.state.done)}
               for z, ldr in node.leading.items()}
    return {"latest": dict(node.agent.latest), "leading": leading}


def report(node: Node, rt: Runtime) -> dict:
    return {"robot": node.robot, **held(node), "timing": node.timing(),
            "stats": rt.bus.stats.as_dict(), "status": rt.status()}


if __name__ == "__main__":
    sys.exit(main())
