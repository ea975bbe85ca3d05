"""``dirac-robot-emulator``: one emulated robot on a real link.

    dirac-robot-emulator --id 3 --can virtual:bus0 --config run/scenario.json --world tcpq://127.0.0.1:7700
    dirac-robot-emulator --id 3 --mavlink udpin:127.0.0.1:14553 --key-file key.bin --cell 42

With ``--world`` the robot's body is the sim_backend world over LCM (the
emulator is the world's client on the robot's behalf: the world monitor
sees it like any robot); without, a kinematic robot of its own moving at
``--speed``. ``--fault KIND:N`` injects faults (``sim_backend.robot_faults``).
At exit (SIGTERM/SIGINT, ``--time-limit``) it writes
``RUN_DIR/emulator-N.json``: what it executed, repeats, drops, faults fired.
"""

from __future__ import annotations

import argparse
import json
import select
import signal
import sys
import time
from pathlib import Path

import numpy as np

from hal.frame import CellFrame
from hal.mavlink_link import check_url, load_key

from .body import FreeBody
from .robot_faults import FaultPlan

MAX_WAIT_S = 0.05  # a pass at least this often (signals, the time limit)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dirac-robot-emulator", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--id", type=int, required=True, help="robot id")
    link = p.add_mutually_exclusive_group(required=True)
    link.add_argument("--can", metavar="BUS", help="python-can bus string: can0, virtual:NAME, udp_multicast:GROUP")
    link.add_argument("--mavlink", metavar="URL", help="pymavlink URL, e.g. udpin:127.0.0.1:14553")
    p.add_argument("--config", help="scenario JSON (map, starts, frame); default: a 30x30 empty grid")
    p.add_argument("--world", metavar="LCM_URL", help="drive the dirac-world robot over LCM (default: a free body)")
    p.add_argument("--cell", type=int, help="start cell of a free body (default: the scenario's start)")
    p.add_argument("--speed", type=float, default=1.0, help="free body speed, m/s (default 1)")
    p.add_argument("--fault", action="append", default=[], metavar="KIND:N", help="inject a fault (repeatable)")
    p.add_argument("--key-file", help="MAVLink signing key (default $DIRAC_MAVLINK_KEY_FILE / $DIRAC_MAVLINK_KEY)")
    p.add_argument("--run-dir", default=".", help="where emulator-N.json goes")
    p.add_argument("--time-limit", type=float, default=3600.0, metavar="S", help="exit after S seconds")
    return p


def scene(args) -> tuple[CellFrame, list[bool] | None, int | None]:
    if not args.config:
        return CellFrame(30, 30), None, None
    from dirac.runtime.scenario import load_spec

    spec = load_spec(args.config)
    g = spec.grid
    free = [bool(v) for v in np.asarray(g.free).ravel()]
    start = spec.starts[args.id] if 0 <= args.id < spec.roster else None
    return CellFrame.from_config(g.width, g.height, spec.frame), free, start


def make_body(args, frame: CellFrame, free, start):
    if args.world:
        from hal.sim import SimHal

        if args.world.startswith("memq://"):  # (LCM's in-process bus: no world server can be on it)
            raise ValueError(f"--world {args.world}: memq:// is this process's own bus; the world server's is "
                             "another process's (tcpq://127.0.0.1:PORT, or udpm:// inside a private namespace)")

        body = SimHal(args.id, "sim", url=args.world)
        body.wait_pose(60.0)
        return body
    cell = args.cell if args.cell is not None else start
    if cell is None:
        raise ValueError("a free body needs --cell or a scenario start")
    return FreeBody(args.id, cell, frame, free, args.speed)


def make_robot(args, body, frame: CellFrame, faults: FaultPlan, key: bytes | None):
    """``key``: the MAVLink signing key, loaded before the body waits for its pose (None on CAN)."""
    if args.can:
        from hal.can_frames import open_bus

        from .can_robot import CanRobot

        return CanRobot(args.id, open_bus(args.can, args.id, "robot"), body, frame, faults)
    from .mavlink_rover import MavlinkRover

    return MavlinkRover(args.id, args.mavlink, body, frame, key=key, faults=faults)


def _fd(get) -> int | None:
    try:
        fd = get()
    except Exception:  # no such attribute, or a bus without one (python-can virtual)
        return None
    return fd if isinstance(fd, int) and fd >= 0 else None


def fds(robot, body) -> tuple[list[int], bool]:
    """Descriptors to wait on, and whether the link itself has one (else poll it)."""
    link = _fd(lambda: robot.bus.fileno()) if hasattr(robot, "bus") else _fd(lambda: robot.conn.port.fileno())
    out = [fd for fd in (link, _fd(body.fileno)) if fd is not None]
    return out, link is not None


def report(robot, faults: FaultPlan) -> dict:
    out = {"robot": robot.robot, "executed": [list(e) for e in robot.executed], "repeats": robot.repeats,
           "dropped": robot.dropped, "refused": robot.refused, "fired": faults.fired,
           "dead": robot.dead, "stalled": robot.stalled}
    if hasattr(robot, "signing"):
        out["signing"] = robot.signing()
    return out


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    try:  # everything a typo can break, before the wait for the world's pose
        faults = FaultPlan.parse(args.fault)
        frame, free, start = scene(args)
        key = load_key(key_file=args.key_file) if args.mavlink else None
        if args.mavlink:
            check_url(args.mavlink)
        body = make_body(args, frame, free, start)
        robot = make_robot(args, body, frame, faults, key)
    except (OSError, ValueError) as e:  # (SpecError, HalError, MavlinkError, a fault spec, no pose in time)
        p.error(str(e))
    stopping = []
    signal.signal(signal.SIGTERM, lambda *_: stopping.append(1))
    signal.signal(signal.SIGINT, lambda *_: stopping.append(1))
    end = time.monotonic() + args.time_limit
    wait_on, link_fd = fds(robot, body)
    poll_s = MAX_WAIT_S if link_fd else 0.002
    link = args.can or args.mavlink
    print(f"[emulator-{args.id}] up on {link}, body {'world' if args.world else 'free'} at {body.pose()}",
          file=sys.stderr, flush=True)
    while not stopping and time.monotonic() < end:
        wait = min(poll_s, max(0.0, robot.next_wakeup() / 1000.0 - time.monotonic()))
        try:
            select.select(wait_on, [], [], wait)
        except (OSError, ValueError):
            time.sleep(0.002)
        robot.step()
    out = report(robot, faults)
    Path(args.run_dir).mkdir(parents=True, exist_ok=True)
    (Path(args.run_dir) / f"emulator-{args.id}.json").write_text(json.dumps(out))
    print(f"[emulator-{args.id}] stopped: {len(out['executed'])} commands executed, {out['repeats']} repeats, "
          f"faults {out['fired']}", file=sys.stderr, flush=True)
    body.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
