"""``dirac launch``'s engine: the world, N agents and the job controller as
processes (a ROS 2 launch file, in Python), optionally inside a private
network namespace; waits for the jobs or a limit, stops everything it
started, and gathers the reports into ``dirac sim``'s result.

Start-up: every process builds its state, reports ready (a file in the run
directory) and waits; the launcher then writes the epoch all clocks count
from, so the machines start together as in the simulator.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import lcm

from ..sim.faults import FaultPlan
from ..transport import DEFAULT_URL, dds_url
from ..transport.lcm import udpm_ports
from .clock import ready_count, write_go
from .faults import ProcessFaults, check_plan, makes_loss
from .hal_links import HalLinks
from .mesh import UDPM_TTL1, Mesh
from .netns import Namespace
from .procs import Proc, TermGuard, stop_all
from .recorder import Merged, logger_urls, merge_logs
from .results import ProcessRun
from .scenario import Spec, write_spec

# ttl=0: the host only (multicast only inside the run's namespace); zone
# ports: channels on ports by audience (transport/ports.py), so a robot's
# sockets take what it listens to only (100 robots: 0.40 -> 2.86 ticks/s)
UDPM = DEFAULT_URL + "&zone_ports=1"
LCM_SITE = Path(lcm.__file__).resolve().parent.parent  # site-packages: bin/, share/java/
READY_S = 120.0  # every process ready within this (30 cold Python starts on 2 cores take ~20 s)
SETTLE_S = 5.0  # after the last job, at most this long for every robot to make its move of that round


def lcm_binary(name: str) -> str:
    """The real lcm-* binary (the venv's bin/ wrappers do not pass signals on)."""
    p = LCM_SITE / "bin" / name
    if not p.exists():
        raise FileNotFoundError(f"{p} not found (the lcm wheel ships it)")
    return str(p)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def resolve_url(lcm_url: str | None, isolate: bool) -> tuple[str, int | None]:
    """The LCM URL of the run and the port of the TCP hub to start (None: no hub)."""
    if lcm_url is None:
        if isolate:
            return UDPM, None
        port = free_port()
        return f"tcpq://127.0.0.1:{port}", port
    scheme = lcm_url.partition("://")[0]
    if scheme == "udpm" and not isolate:
        raise ValueError("udpm:// multicast runs only inside a private namespace here: add --isolate "
                         "(or use tcpq://127.0.0.1:PORT)")
    if scheme in ("memq", "file"):
        raise ValueError(f"{scheme}:// cannot join separate processes: use udpm:// (with --isolate) or tcpq://")
    if scheme == "tcpq":
        host, _, port = lcm_url[len("tcpq://"):].partition(":")
        if host not in ("127.0.0.1", "localhost"):
            raise ValueError("tcpq:// only on 127.0.0.1 here")
        return lcm_url, int(port.split("?")[0] or 7700)
    if scheme != "udpm":
        raise ValueError(f"not an LCM URL: {lcm_url!r}")
    return lcm_url, None


@dataclass
class LaunchConfig:
    spec: Spec
    faults: FaultPlan = field(default_factory=FaultPlan)
    transport: str = "lcm"
    lcm_url: str | None = None
    isolate: bool = False
    record: str | None = None
    time_limit_s: float = 120.0
    run_dir: Path | None = None
    fsync: bool = True
    restart_pause_s: float = 0.0
    robot_faults: dict = field(default_factory=dict)  # robot -> emulator faults ["stall:2", ...]


class Launch:
    def __init__(self, cfg: LaunchConfig, progress: Callable[[str], None] | None = None) -> None:
        self.cfg = cfg
        self.progress = progress or (lambda s: None)
        self.mesh_mode = any(e.kind == "partition" for e in cfg.faults.events)
        check_plan(cfg.faults, cfg.isolate)
        self.url, self.hub_port = resolve_url(cfg.lcm_url or (UDPM_TTL1 if self.mesh_mode else None), cfg.isolate)
        self.run_dir = Path(cfg.run_dir or tempfile.mkdtemp(prefix="dirac-launch-"))
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.lcm_ports = self._loss_ports()
        urls = logger_urls(self.url, len(cfg.spec.layout), cfg.spec.roster) if cfg.record else []
        self.record_parts = [(u, self.run_dir / "logs" / f"record-{k}.lcm") for k, u in enumerate(urls)]
        self.n = cfg.spec.roster
        names = ["world", "jobs", "logger", *(f"agent-{r}" for r in range(self.n))]
        tag = f"dirac-{os.getpid()}"
        self.ns = (Mesh(tag, names) if self.mesh_mode else Namespace(tag)) if cfg.isolate else None
        self.procs: dict[str, Proc] = {}
        self.extra: list[Proc] = []  # hub, loggers
        self.recorded: Merged | None = None  # the --record log, once merged
        self.epoch = 0.0
        self.links = HalLinks(cfg.spec.hals or ["sim"] * self.n, self.run_dir, cfg.isolate, cfg.robot_faults)
        if self.links.robots() and self.mesh_mode:
            raise ValueError("CAN/MAVLink robots with partition faults: not supported (one namespace per process)")

    # ----------------------------------------------------------- processes
    def _prefix(self, name: str = "") -> list[str]:
        if self.ns is None:
            return []
        return self.ns.prefix(name) if isinstance(self.ns, Mesh) else self.ns.prefix()

    def _env(self) -> dict:
        return {**os.environ, "PYTHONUNBUFFERED": "1", "LCM_DEFAULT_URL": self.url, **self.links.env()}

    def _py(self, name: str, module: str, *args: str) -> Proc:
        cmd = self._prefix(name) + [sys.executable, "-m", module, *args]
        p = Proc(name, cmd, self.run_dir / "logs" / f"{name}.log", env=self._env())
        self.procs[name] = p
        return p

    def _spawn_all(self) -> None:
        rd, sc = str(self.run_dir), str(self.run_dir / "scenario.json")
        if self.hub_port is not None:
            hub = Proc("hub", self._prefix() + ["java", "-cp", str(LCM_SITE / "share" / "java" / "lcm.jar"),
                                                "lcm.lcm.TCPService", str(self.hub_port)],
                       self.run_dir / "logs" / "hub.log")
            hub.start()
            self.extra.append(hub)
            self._wait_port(self.hub_port)
        for k, (url, part) in enumerate(self.record_parts):  # a logger per port (recorder.py)
            rec = Proc("logger", self._prefix("logger") + [lcm_binary("lcm-logger"), "-f", f"--lcm-url={url}",
                                                   str(part)],
                       self.run_dir / "logs" / f"logger-{k}.log", env=self._env())
            rec.start()
            self.extra.append(rec)
        watch = ["--watch-url", dds_url()] if self.cfg.transport == "dds" else []
        self._py("world", "dirac.runtime.world", "--scenario", sc, "--run-dir", rd, "--lcm-url", self.url,
                 *watch).start()
        agent_args = ["--hal", "sim", "--transport", self.cfg.transport, "--lcm-url", self.url,
                      "--config", sc, "--run-dir", rd] + ([] if self.cfg.fsync else ["--no-fsync"])
        for r in self.links.robots():  # each CAN/MAVLink robot's emulator, the world's client for it
            self._py(f"emu-{r}", "sim_backend.emulator", *self.links.emulator_args(r), "--world", self.url,
                     "--config", sc, "--run-dir", rd).start()
        for r in range(self.n):
            self._py(f"agent-{r}", "dirac.runtime.agent", "--id", str(r), *agent_args, *self.links.agent_args(r)).start()
        self._py("jobs", "dirac.runtime.jobs", "--scenario", sc, "--run-dir", rd, "--lcm-url", self.url,
                 "--transport", self.cfg.transport).start()

    def _wait_port(self, port: int, timeout_s: float = 20.0) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    return
            time.sleep(0.1)
        raise RuntimeError(f"the LCM TCP hub did not listen on 127.0.0.1:{port}")

    def _wait_ready(self) -> None:
        want, end = self.n + 2, time.monotonic() + READY_S
        last = -1
        while (k := ready_count(self.run_dir)) < want:
            dead = [p.name for p in self.procs.values() if not p.alive()]
            if dead:
                raise RuntimeError(f"died while starting: {', '.join(dead[:5])} (logs in {self.run_dir}/logs)")
            if time.monotonic() > end:
                raise RuntimeError(f"only {k}/{want} processes ready in {READY_S:.0f} s")
            if k != last:
                self.progress(f"launch: {k}/{want} processes ready")
                last = k
            time.sleep(0.05)

    # ----------------------------------------------------------- faults
    def _crash(self, r: int, why: str) -> None:
        self.procs[f"agent-{r}"].kill9()

    def _restart(self, r: int) -> None:
        if self.cfg.restart_pause_s:
            time.sleep(self.cfg.restart_pause_s)
        self.procs[f"agent-{r}"].start()

    def _partition(self, robots: set[int]) -> None:
        side = {f"agent-{r}" for r in robots}
        others = {f"agent-{r}" for r in range(self.n)} - side | {"jobs"}
        self.ns.partition(side, others)

    def _loss_ports(self) -> tuple[int, int] | None:
        """The UDP ports the namespace's loss rule covers: every port of the
        run's plan (a mesh drops copies on its bridge, whatever their port)."""
        if self.mesh_mode or not makes_loss(self.cfg.faults):
            return None
        if not self.url.startswith("udpm://") or self.cfg.transport != "lcm":
            raise ValueError("--faults: loss is made on the LCM multicast ports: with --transport lcm and a "
                             f"udpm:// URL only (this run: --transport {self.cfg.transport}, {self.url})")
        return udpm_ports(self.url, len(self.cfg.spec.layout), self.cfg.spec.roster)

    def _set_loss(self, p: float) -> None:
        if self.ns is None:
            return
        if p > 0:
            if self.mesh_mode:  # (its bridge drops copies, whatever their port)
                self.ns.set_loss(100 * p)
            else:
                self.ns.set_loss(100 * p, self.lcm_ports)
        else:
            self.ns.clear_loss()

    # ----------------------------------------------------------- the run
    def run(self) -> dict:
        with TermGuard() as guard:
            try:
                if self.ns is not None:
                    self.ns.__enter__()
                out = self._run()
            finally:
                guard.cleaning = True
                stop_all(list(self.procs.values()) + self.extra[::-1])
                if self.ns is not None:
                    self.ns.delete()
                if self.cfg.record:  # (the loggers have stopped: their parts are whole)
                    self._merge_record()
        if self.recorded is not None:
            out["summary"]["recorded"] = {"path": str(Path(self.cfg.record).resolve()), "ports": len(self.record_parts),
                                          "events": self.recorded.events, "truncated": self.recorded.truncated}
        return out

    def _merge_record(self) -> None:
        """The loggers' parts into the --record log; a failure said, not raised
        (from a finally it would hide the run's own error, if any)."""
        try:
            self.recorded = merge_logs([p for _, p in self.record_parts], Path(self.cfg.record).resolve())
        except (OSError, ValueError) as exc:
            self.progress(f"launch: --record {self.cfg.record}: not written: {exc} (parts in {self.run_dir}/logs)")

    def _run(self) -> dict:
        spec = self.cfg.spec
        write_spec(self.run_dir / "scenario.json", spec)
        faults = ProcessFaults(self.cfg.faults, self._crash, self._restart, self._set_loss, spec.layout.owner,
                               partition=self._partition, heal=lambda: self.ns.heal() if isinstance(self.ns, Mesh) else 0)
        t0 = time.monotonic()
        self._spawn_all()
        self._wait_ready()
        self.progress(f"launch: {self.n + 2} processes ready in {time.monotonic() - t0:.1f} s; go")
        self.epoch = time.monotonic() + 0.2
        write_go(self.run_dir, self.epoch)
        faults.start()
        finished, reason = self._monitor(faults)
        end = time.monotonic()
        wall = end - self.epoch
        agents = [p for n, p in self.procs.items() if n.startswith("agent-")]
        stop_all(agents)
        stop_all([p for n, p in self.procs.items() if n.startswith("emu-")])
        stop_all([self.procs["jobs"]])
        stop_all([self.procs["world"]])
        run = ProcessRun(self.run_dir, spec, self.cfg.faults, self.n, (end - self.epoch) * 1000, faults.log)
        res = run.result(wall)
        s = res.summary
        s.update({"transport": self.cfg.transport, "lcm_url": self.url, "isolated": self.cfg.isolate,
                  "namespaces": "one per process, on a bridge" if self.mesh_mode else "one" if self.ns else "none",
                  "processes": self.n + 2, "agent_starts": sum(p.starts for p in agents),
                  "stopped_by": reason, "transport_dropped": run.transport_dropped(),
                  "hal_repeats": run.world_report.get("repeats", 0), "run_dir": str(self.run_dir),
                  **({"hal": self.links.summary()} if self.links.robots() else {})})
        return {"summary": s, "fault_log": res.fault_log, "violations": res.violations, "run": run,
                "hal": self.links.reports()}

    def _monitor(self, faults: ProcessFaults) -> tuple[bool, str]:
        limit = self.epoch + self.cfg.time_limit_s
        last_print, tick, rounds = 0.0, -1, 0
        settle: tuple[float, int] | None = None  # once the jobs are done: (until when, the tick to reach)
        while True:
            time.sleep(0.05)
            st = _read(self.run_dir / "world.status.json")
            jobs = _read(self.run_dir / "jobs.status.json")
            tick, rounds = st.get("max_tick", tick), st.get("rounds_run", rounds)
            faults.step(tick, st)
            now = time.monotonic()
            if now - last_print >= 1.0:
                alive = sum(p.alive() for n, p in self.procs.items() if n.startswith("agent-"))
                self.progress(f"launch: t={now - self.epoch:.1f}s tick {tick} jobs {jobs.get('jobs_done', 0)}/"
                              f"{len(self.cfg.spec.jobs)} agents {alive}/{self.n}")
                last_print = now
            if not self.procs["jobs"].alive():
                # every live robot through the rounds up to the last job's (the
                # digest's moves: one a round behind may be making its move)
                settle = settle or (now + SETTLE_S, tick)
                if now >= settle[0] or self._through(settle[1], st):
                    return True, "jobs done"
            if not self.procs["world"].alive():
                return False, "world died"
            if rounds > self.cfg.spec.max_ticks:  # (rounds 0..max_ticks, as FleetSim counts them)
                return False, "max ticks"
            if now > limit:
                return False, "time limit"

    def _through(self, tick: int, world_status: dict) -> bool:
        """Every live robot's move of ``tick`` is done in the world."""
        done = world_status.get("completed", {})
        return all(done.get(n.split("-")[1], -1) >= tick for n, p in self.procs.items()
                   if n.startswith("agent-") and p.alive())


def _read(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
