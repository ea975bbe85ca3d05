"""HAL latency: one command -> its outcome through each link, beside the
link's own round trip measured the same way (the same processes' side of
the link, a ping-pong of one small message):

* sim      -- hal.sim over LCM udpm to a dirac-world process; peer: an LCM ping-pong
* can-udp  -- hal.can over python-can udp_multicast to a dirac-robot-emulator
              process; peer: a CAN frame echoed by a process on the same bus
* can-virt -- hal.can over python-can virtual to the emulator in a thread of
              this process; peer: a frame echoed by a thread
* mavlink  -- hal.mavlink over signed MAVLink 2 on UDP 127.0.0.1 to a
              dirac-robot-emulator process; peer: a signed PING answered by a process

The command is a wait (the robot's own cell): the command path without travel
time (a move adds the robot's step time). Multicast rows run inside a private
network namespace (root); without root they are skipped.

Then (not with --quick; root) the paper's experiment with a mixed fleet,
``dirac launch --paper --agents 30 --jobs 50 --hal-mix sim:20,can:5,mavlink:5
--isolate``: jobs done, lost, collisions, ticks/s, beside the same launch
with 30 sim robots. Writes bench/out/hal.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "bench" / "out"
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))  # hal_peers, also when imported as bench.hal_bench

LCM_URL = "udpm://239.255.76.67:7667?ttl=0"
CAN_BUS = "udp_multicast:239.74.163.2"

from hal_peers import CAN_ECHO, LCM_ECHO, MAV_ECHO, can_rtt, mavlink_rtt  # noqa: E402

def pct(xs: list[float]) -> dict:
    a = np.asarray(xs) * 1000.0  # ms
    return {"n": len(xs), "p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
            "mean": float(a.mean())}


def spawn(prefix: list[str], args: list[str], log: Path) -> subprocess.Popen:
    p = subprocess.Popen([*prefix, sys.executable, *args], stdout=subprocess.PIPE, stderr=open(log, "ab"),
                         text=True, start_new_session=True, cwd=ROOT,
                         env={**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"})
    return p


def await_line(p: subprocess.Popen, timeout: float = 30.0) -> None:
    r, _, _ = select.select([p.stdout], [], [], timeout)
    if not r or not p.stdout.readline():
        raise RuntimeError("a bench peer did not start")


def stop(procs) -> None:
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, 15)
    for p in procs:
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, 9)


def wait_result(hal, fds: list[int], timeout_s: float = 2.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if fds:
            select.select(fds, [], [], 0.002)
        else:
            time.sleep(0.0001)
        now = time.monotonic() * 1000
        got = hal.poll(now)
        if got:
            return got
        hal.on_timer(now)
    return None


def command_latency(hal, n: int) -> list[float]:
    cell = hal.pose()
    fd = hal.fileno()
    fds = [fd] if fd is not None else []
    out = []
    for k in range(n):
        t0 = time.perf_counter()
        hal.command(k, cell, time.monotonic() * 1000)
        got = wait_result(hal, fds)
        if got:
            out.append(time.perf_counter() - t0)
    return out


# ----------------------------------------------------------------- rows
def world_run_dir(tmp: Path) -> Path:
    from dirac.runtime.scenario import Spec, write_spec

    spec = Spec(map=None, zones="1x1", overlap=1, starts=[31], jobs=[], step_ms=100.0).resolve()
    write_spec(tmp / "scenario.json", spec)
    return tmp


def rows_in_namespace(n: int, tmp: Path) -> list[dict]:
    from dirac.runtime.clock import ready_count, write_go
    from dirac.runtime.netns import Namespace

    rows = []
    with Namespace(f"dirac-halbench-{os.getpid()}") as ns:
        pre = ns.prefix()
        # multicast exists only inside the namespace, and this process is outside it:
        # the HAL side (and its ping-pong) runs as a child process in there
        code = textwrap.dedent(f"""
            import json, sys, time
            sys.path.insert(0, {str(ROOT)!r})
            from bench.hal_bench import command_latency, pct
            from bench.hal_peers import lcm_rtt, can_rtt
            from hal.frame import CellFrame
            kind, n = sys.argv[1], int(sys.argv[2])
            if kind == "sim":
                from hal.sim import SimHal
                hal = SimHal(0, "sim", url={LCM_URL!r}); hal.wait_pose(30)
                res = {{"cmd": command_latency(hal, n), "rtt": lcm_rtt(n)}}
            else:
                from hal.can import CanHal
                from hal.can_frames import open_bus
                hal = CanHal(0, {CAN_BUS!r}, frame=CellFrame(30, 30)); hal.wait_pose(30)
                res = {{"cmd": command_latency(hal, n)}}
                hal.close()
                res["rtt"] = can_rtt(open_bus({CAN_BUS!r}), n)
            print(json.dumps(res))
        """)
        # sim: a dirac-world process, started and given its epoch
        (tmp / "world").mkdir()
        rd = world_run_dir(tmp / "world")
        world = spawn(pre, ["-m", "dirac.runtime.world", "--scenario", str(rd / "scenario.json"), "--run-dir", str(rd),
                            "--lcm-url", LCM_URL], tmp / "world.log")
        echo = spawn(pre, ["-c", LCM_ECHO, LCM_URL], tmp / "lcm-echo.log")
        try:
            await_line(echo)
            end = time.monotonic() + 60
            while ready_count(rd) < 1 and time.monotonic() < end:
                time.sleep(0.05)
            write_go(rd, time.monotonic() + 0.1)
            rows.append(measure(pre, code, "sim", n, "LCM udpm, dirac-world process", "LCM ping-pong"))
        finally:
            stop([world, echo])
        emu = spawn(pre, ["-m", "sim_backend.emulator", "--id", "0", "--can", CAN_BUS, "--cell", "31",
                          "--run-dir", str(tmp)], tmp / "can-emu.log")
        echo = spawn(pre, ["-c", CAN_ECHO, CAN_BUS], tmp / "can-echo.log")
        try:
            await_line(echo)
            rows.append(measure(pre, code, "can", n, "python-can udp_multicast, emulator process",
                                "CAN frame echo"))
        finally:
            stop([emu, echo])
    return rows


def measure(pre, code, kind, n, link, peer) -> dict:
    r = subprocess.run([*pre, sys.executable, "-c", code, kind, str(n)], capture_output=True, text=True,
                       timeout=300, cwd=ROOT)
    if r.returncode != 0:
        raise RuntimeError(f"{kind}: {r.stderr[-500:]}")
    res = json.loads(r.stdout.splitlines()[-1])
    return {"link": {"sim": "sim", "can": "can-udp"}[kind], "path": link, "peer": peer,
            "cmd": pct(res["cmd"]), "rtt": pct(res["rtt"])}


def row_virtual(n: int) -> dict:
    import can

    from hal.can import CanHal
    from hal.can_frames import open_bus
    from hal.frame import CellFrame
    from sim_backend.body import FreeBody
    from sim_backend.can_robot import CanRobot

    frame, name = CellFrame(30, 30), f"virtual:halbench-{os.getpid()}"
    robot = CanRobot(0, open_bus(name, 0, "robot"), FreeBody(0, 31, frame), frame)
    echo_bus, stop_ev = open_bus(name), threading.Event()

    def firmware():  # the emulator and an echo, on the same thread, as fast as it goes
        while not stop_ev.is_set():
            robot.step()
            m = echo_bus.recv(0.0002)
            if m is not None and m.arbitration_id == 0x7F0001:
                echo_bus.send(can.Message(arbitration_id=0x7F0002, data=m.data, is_extended_id=True))

    th = threading.Thread(target=firmware, daemon=True)
    th.start()
    try:
        hal = CanHal(0, name, frame=frame)
        hal.wait_pose(10)
        cmd = command_latency(hal, n)
        hal.close()
        peer = open_bus(name)
        rtt = can_rtt(peer, n)
        peer.shutdown()
    finally:
        stop_ev.set()
        th.join(5)
        robot.bus.shutdown()
        echo_bus.shutdown()
    return {"link": "can-virt", "path": "python-can virtual, emulator thread", "peer": "CAN frame echo (thread)",
            "cmd": pct(cmd), "rtt": pct(rtt)}


def row_mavlink(n: int, tmp: Path) -> dict:
    from dirac.runtime.hal_links import free_udp_port
    from hal.frame import CellFrame
    from hal.mavlink import MavlinkHal

    key = tmp / "mavlink.key"
    key.write_bytes(os.urandom(32))
    p1, p2 = free_udp_port(), free_udp_port()
    emu = spawn([], ["-m", "sim_backend.emulator", "--id", "0", "--mavlink", f"udpin:127.0.0.1:{p1}", "--key-file",
                     str(key), "--cell", "31", "--run-dir", str(tmp)], tmp / "mav-emu.log")
    echo = spawn([], ["-c", MAV_ECHO, f"udpin:127.0.0.1:{p2}", str(key)], tmp / "mav-echo.log")
    try:
        await_line(echo)
        hal = MavlinkHal(0, f"mavlink:udpout:127.0.0.1:{p1}", frame=CellFrame(30, 30), key_file=str(key))
        hal.wait_pose(30)
        cmd = command_latency(hal, n)
        hal.close()
        rtt = mavlink_rtt(f"udpout:127.0.0.1:{p2}", str(key), n)
    finally:
        stop([emu, echo])
    return {"link": "mavlink", "path": "MAVLink 2 signed, UDP 127.0.0.1, emulator process",
            "peer": "signed PING answered", "cmd": pct(cmd), "rtt": pct(rtt)}


FLEET = ["launch", "--paper", "--agents", "30", "--jobs", "50", "--zones", "3x3", "--job-spread", "skewed",
         "--seed", "0", "--isolate", "--time-limit", "300"]
FLEET_KEYS = ("jobs_done", "jobs_published", "jobs_lost", "jobs_duplicated", "collisions", "ticks", "wall_s",
              "ticks_per_s", "digest")


def fleet_rows(tmp: Path) -> list[dict]:
    from dirac.cli import build_parser
    from dirac.cli.launch import launch

    rows = []
    for mix in ("sim:30", "sim:20,can:5,mavlink:5"):
        print(f"hal_bench: dirac launch of the paper's experiment, --hal-mix {mix} ...", file=sys.stderr, flush=True)
        args = build_parser().parse_args([*FLEET, "--hal-mix", mix, "--run-dir", str(tmp / mix.replace(",", "_"))])
        s = launch(args)["summary"]
        rows.append({"mix": mix, **{k: s[k] for k in FLEET_KEYS},
                     "timing": {k: v for k, v in sorted(s["timing"].items()) if v}})
    return rows


def fleet_table(rows: list[dict]) -> list[str]:
    out = ["| links | jobs done | lost | duplicated | collisions | ticks | wall s | ticks/s | digest | timing decided |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---|---|"]
    for r in rows:
        out.append(f"| {r['mix']} | {r['jobs_done']}/{r['jobs_published']} | {r['jobs_lost']} | {r['jobs_duplicated']} | "
                   f"{r['collisions']} | {r['ticks']} | {r['wall_s']:.1f} | {r['ticks_per_s']:.2f} | {r['digest'][:12]} | "
                   f"{', '.join(f'{k} {v}' for k, v in r['timing'].items()) or 'nothing'} |")
    return out


def table(rows: list[dict]) -> list[str]:
    out = ["| link | path | command -> done p50 / p99 (ms) | peer | link RTT p50 / p99 (ms) | p50 ratio |",
           "|---|---|---:|---|---:|---:|"]
    for r in rows:
        c, t = r["cmd"], r["rtt"]
        out.append(f"| {r['link']} | {r['path']} | {c['p50']:.2f} / {c['p99']:.2f} (n={c['n']}) | {r['peer']} | "
                   f"{t['p50']:.2f} / {t['p99']:.2f} (n={t['n']}) | {c['p50'] / t['p50']:.1f}x |")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="50 commands per link (default 300)")
    ap.add_argument("--n", type=int)
    args = ap.parse_args(argv)
    n = args.n or (50 if args.quick else 300)
    rows, notes, fleet = [], [], []
    with tempfile.TemporaryDirectory(prefix="dirac-halbench-") as d:
        tmp = Path(d)
        from dirac.runtime.netns import can_isolate

        why = can_isolate()
        if why is None:
            rows += rows_in_namespace(n, tmp)
        else:
            notes.append(f"sim and can-udp rows skipped: {why} (multicast only inside a private namespace)")
        rows.append(row_virtual(n))
        rows.append(row_mavlink(n, tmp))
        if not args.quick and why is None:
            fleet = fleet_rows(tmp)
    md = ["# HAL latency: one command -> done, per link", "",
          f"{n} wait commands per link (no travel time), one at a time; beside each, the link's own round trip "
          "between the same two sides. 2 shared cores; p50/p99 in ms.", "", *table(rows), "", *notes]
    if fleet:
        md += ["", "## The paper's experiment with a mixed fleet", "",
               "`dirac " + " ".join(FLEET) + " --hal-mix MIX` (30 robot processes + an emulator process per "
               "CAN/MAVLink robot, world, job controller; 2 shared cores). A different digest means timing "
               "decided something (see the launch's `timing`), not a different protocol.", "", *fleet_table(fleet)]
    print("\n".join(md))
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "hal.md").write_text("\n".join(md) + "\n")
    (OUT / "hal.json").write_text(json.dumps({"n": n, "rows": rows, "notes": notes, "fleet": fleet}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
