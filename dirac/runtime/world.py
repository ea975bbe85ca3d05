"""``dirac-world``: the sim_backend World in real time, serving the ``sim``
HAL of every robot over LCM, and the run's independent monitor.

It executes each command seq at most once (a repeat is answered with that
command's latest status), reports every outcome on the robot's feedback
channel, and watches the protocol's traffic as the simulator does
(tick acks' digests per round, leader assignments, super-leader terms).
On SIGTERM it writes ``world.pkl``: the World itself (its move log,
collisions, ``digest(upto_tick)``) and what it observed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import dirac_msgs as m

from hal.sim import CMD_CHANNEL, feedback_channel
from sim_backend.world import Feedback, World

from ..protocol.io import Publish
from ..sim.fleet import follow_timeout_ms
from ..protocol.wire import DecodeError, decode, zone_channel
from ..transport import lcm_url, open_transport
from ..transport.split import Split
from .clock import Clock, mark_ready, wait_go
from .loop import Runtime
from .scenario import SpecError, load_spec
from .store import dump

FB = m.hal_feedback_t
STATUS = {"blocked": FB.BLOCKED, "timeout": FB.TIMEOUT}
WATCHED = ("DIRAC_SUPER_HEARTBEAT",)  # and each zone's TICK_ACK and LEADER


def status_of(f: Feedback) -> int:
    if f.ok:
        return FB.DONE
    if f.reason.startswith("refused"):
        return FB.REFUSED
    return STATUS.get(f.reason, FB.FAULT)  # occupant stayed / swap / ring: a violation


class WorldServer:
    """The World behind the HAL's command/feedback channels (a Machine)."""

    def __init__(self, world: World, zones: int) -> None:
        self.world = world
        self.last_seq: dict[int, int] = {}
        self.last_fb: dict[int, m.hal_feedback_t] = {}  # robot -> latest status of its last seq
        self.seq_of: dict[tuple[int, int], int] = {}  # (robot, tick) -> seq
        self.max_tick, self.tick_times = -1, []
        self.rounds_run = 0  # new highest rounds reached (a skip of round numbers counts one): the tick budget
        self.digests: dict[tuple[int, int], set[bytes]] = {}
        self.digest_splits = self.leader_changes = 0
        self.leader_of: dict[int, int] = {}
        self.super_terms: set[int] = set()
        self.supers_by_term: dict[int, set[int]] = {}
        self.super_now: tuple[int, int] | None = None  # (term, robot) of the latest heartbeat
        self.repeats = self.bad = 0
        self.channels = [CMD_CHANNEL, *WATCHED, *(zone_channel(z, "TICK_ACK") for z in range(zones)),
                         *(zone_channel(z, "LEADER") for z in range(zones))]

    def _fb(self, robot: int, seq: int, tick: int, status: int, cell: int) -> Publish:
        f = FB()
        f.robot_id, f.seq, f.tick, f.status, f.cell, f.battery, f.fault_code = robot, seq, tick, status, cell, 1.0, 0
        if seq == self.last_seq.get(robot):
            self.last_fb[robot] = f
        return Publish(feedback_channel(robot), f.encode())

    def handle(self, channel: str, data: bytes, now: float) -> list[Publish]:
        if channel != CMD_CHANNEL:
            self._observe(channel, data)
            return []
        try:
            c = m.hal_command_t.decode(data)
        except Exception:
            self.bad += 1
            return []
        r = c.robot_id
        if r not in self.world._robots:
            self.bad += 1
            return []
        if c.kind == m.hal_command_t.STOP:
            return [self._fb(r, c.seq, -1, FB.POSE, self.world.cell_of(r))]
        last = self.last_seq.get(r, -1)
        if c.seq <= last:  # a retransmit: executed once already
            self.repeats += 1
            f = self.last_fb.get(r)
            return [Publish(feedback_channel(r), f.encode())] if c.seq == last and f is not None else []
        self.last_seq[r] = c.seq
        self.seq_of[(r, c.tick)] = c.seq
        self.world.command(now, r, c.tick, c.to_cell)
        out = self.on_timer(now)
        if r not in {f.robot for f in self._last_poll}:
            out.append(self._fb(r, c.seq, c.tick, FB.ACCEPTED, self.world.cell_of(r)))
        return out

    def on_timer(self, now: float) -> list[Publish]:
        self._last_poll = self.world.poll(now)
        out = []
        for f in self._last_poll:
            seq = self.seq_of.pop((f.robot, f.tick), self.last_seq.get(f.robot, -1))
            out.append(self._fb(f.robot, seq, f.tick, status_of(f), f.cell))
            if f.ok and f.tick > self.max_tick:
                self.rounds_run += 1
                while self.max_tick < f.tick:
                    self.max_tick += 1
                    self.tick_times.append(now)
        return out

    def next_deadline(self) -> float:
        t = self.world.next_event_time()
        return float("inf") if t is None else t

    def _observe(self, channel: str, data: bytes) -> None:
        try:
            a = decode(channel, data)
        except (DecodeError, KeyError):
            self.bad += 1
            return
        if channel.endswith("_TICK_ACK"):
            s = self.digests.setdefault((a.zone, a.tick), set())
            s.add(bytes(a.digest))
            if len(s) == 2:
                self.digest_splits += 1
        elif channel.endswith("_LEADER"):
            prev = self.leader_of.get(a.zone)
            if prev != a.leader_id:
                self.leader_changes += prev is not None
                self.leader_of[a.zone] = a.leader_id
        else:
            self.super_terms.add(a.term)
            self.supers_by_term.setdefault(a.term, set()).add(a.robot_id)
            if self.super_now is None or a.term >= self.super_now[0]:
                self.super_now = (a.term, a.robot_id)

    def describe(self) -> dict:
        return {"max_tick": self.max_tick, "rounds_run": self.rounds_run, "collisions": self.world.violations,
                "repeats": self.repeats,
                "leader_of": {str(z): r for z, r in sorted(self.leader_of.items())},
                "super": None if self.super_now is None else self.super_now[1],
                "positions": list(self.world.positions.values()),
                "completed": {str(r): self.world.last_tick(r) - self.world.busy(r) for r in self.world.robots}}

    def report(self) -> dict:
        keep = ("max_tick", "rounds_run", "tick_times", "digest_splits", "leader_changes", "leader_of",
                "super_terms", "supers_by_term", "repeats", "bad")
        return {"world": self.world, **{k: getattr(self, k) for k in keep}}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="dirac-world", description=__doc__)
    p.add_argument("--scenario", required=True, help="the run's scenario JSON (map, starts, step)")
    p.add_argument("--map", help="MovingAI .map (overrides the scenario's)")
    p.add_argument("--lcm-url", help="LCM URL (default: $LCM_DEFAULT_URL or udpm)")
    p.add_argument("--run-dir", required=True, help="start barrier, status and report")
    p.add_argument("--watch-url", help="the fleet's bus when it is not the world's (e.g. dds://?domain=0)")
    p.add_argument("--go-timeout", type=float, default=300.0)
    args = p.parse_args(argv)
    try:
        spec = load_spec(args.scenario, map_override=args.map)
    except SpecError as e:
        p.error(f"--scenario {e}")
    run_dir = Path(args.run_dir)
    world = World(spec.grid, dict(enumerate(spec.starts)), step_ms=spec.step_ms,
                  follow_timeout_ms=follow_timeout_ms(spec.protocol_config(), spec.step_ms))
    server = WorldServer(world, len(spec.layout))
    server._last_poll = []
    bus = open_transport(lcm_url(args.lcm_url))
    if args.watch_url:  # the fleet on another bus (DDS): its traffic watched there
        bus = Split(bus, open_transport(args.watch_url), [c for c in server.channels if c != CMD_CHANNEL])
    for ch in server.channels:
        bus.subscribe(ch)
    rt = Runtime("world", server, bus, Clock(), status_path=run_dir / "world.status.json",
                 status_every_s=0.2, describe=server.describe)
    rt.install_signals()
    mark_ready(run_dir, "world")
    pre = _PreGo(server)  # answers pose queries until the epoch is known
    rt.machine = pre
    rt.clock = Clock(wait_go_serving(run_dir, args.go_timeout, rt))
    rt.machine = server
    rt.run()
    dump(run_dir / "world.pkl", server.report())
    bus.close()
    print(f"[world] stopped: max tick {server.max_tick}, collisions {world.collisions()}", file=sys.stderr)
    return 0


class _PreGo:
    """Before the epoch: only pose queries (STOP) are served."""

    def __init__(self, server: WorldServer) -> None:
        self.server = server

    def handle(self, channel: str, data: bytes, now: float) -> list[Publish]:
        try:
            c = m.hal_command_t.decode(data) if channel == CMD_CHANNEL else None
        except Exception:
            return []
        if c is None or c.kind != m.hal_command_t.STOP or c.robot_id not in self.server.world._robots:
            return []
        return [self.server._fb(c.robot_id, c.seq, -1, FB.POSE, self.server.world.cell_of(c.robot_id))]

    def on_timer(self, now: float) -> list:
        return []

    def next_deadline(self) -> float:
        return float("inf")


def wait_go_serving(run_dir: Path, timeout_s: float, rt: Runtime) -> float:
    """Serve pose queries while waiting for the go file (bounded)."""
    path = run_dir / "go"
    rt.run(until=path.exists, max_s=timeout_s)
    if not path.exists():
        raise SystemExit("dirac-world: no start signal")
    return wait_go(run_dir, 1.0)


if __name__ == "__main__":
    sys.exit(main())
