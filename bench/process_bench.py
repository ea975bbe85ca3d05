"""Robot processes in real time: ticks/s and tick latency p50/p99 for 5 ... 100
``dirac-agent`` processes (``dirac launch --isolate``, LCM udpm, the paper's
map, 3x3 zones), beside the floor measured in the same run:

    floor = 4 one-way LCM hops (tick -> states -> snapshot -> acks)
          + the CPU time one round costs the whole fleet / the cores

(one-way hop: half the median round trip of a ping-pong between two
processes in a private namespace; CPU: the agents' own user+system time
over the run / ticks). Targets: >= 10 ticks/s at 30 robots, >= 2 at 100,
p99 <= 3x the floor at 30, each judged on the median of 3 runs (a shared
machine's speed varies from run to run). The floor leaves out the move, which a round
waits for: with the paper's 100 ms step, 10 ticks/s is the ceiling itself.
So two more rows give the robots a 20 ms step (and pace idle rounds as
fast): what the protocol costs when the robots are not the limit. Writes
bench/out/process.{json,md,png}, and a profile of robot 0 at 30 robots in
CPU time, from a run of its own (bench/out/process-robot0.prof, its top in
process.md).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pstats
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "bench" / "out"
ROWS = (5, 10, 20, 30, 60, 100)
# The paper's robots take 100 ms a step, and a round includes the move: 10
# ticks/s is then the ceiling, not a target the protocol can reach. The fast
# rows give the robots a 20 ms step (idle rounds paced as fast) to measure
# what the protocol itself costs.
STEP_MS, FAST_STEP_MS, FAST_ROWS = 100.0, 20.0, (30, 100)
TARGETS = {30: 10.0, 100: 2.0}
# a row with a target runs this many times and is judged on its median run:
# one run on this shared machine ranged 1.86 to 2.72 ticks/s at 100 robots
REPEAT = 3

PING = textwrap.dedent("""
    import sys, time
    import dirac_msgs as m
    from dirac.transport import open_transport

    def msg(k):  # a real type: the transport drops unknown fingerprints
        t = m.tick_t()
        t.tick = k
        return t.encode()
    role, n = sys.argv[1], int(sys.argv[2])
    bus = open_transport("udpm://239.255.76.67:7667?ttl=0")
    bus.subscribe("PONG" if role == "a" else "PING")
    if role == "b":
        print("ready", flush=True)
        end = time.monotonic() + 30
        while time.monotonic() < end:
            for r in bus.receive(0.5):
                if r.data == msg(-1):
                    sys.exit(0)
                bus.publish("PONG", r.data)
    rtts = []
    for i in range(n):
        t0 = time.perf_counter()
        bus.publish("PING", msg(i))
        got = bus.receive(0.5)
        if got:
            rtts.append(time.perf_counter() - t0)
    bus.publish("PING", msg(-1))
    print(sorted(rtts)[len(rtts) // 2] if rtts else "nan")
""")


def one_way_hop_ms(ns: str) -> float:
    exe = ["ip", "netns", "exec", ns, sys.executable, "-c", PING]
    b = subprocess.Popen(exe + ["b", "0"], stdout=subprocess.PIPE, text=True)
    try:
        b.stdout.readline()
        a = subprocess.run(exe + ["a", "300"], check=False, capture_output=True, text=True, timeout=60)
        return float(a.stdout.strip()) * 1000 / 2
    finally:
        b.wait(timeout=10) if b.poll() is None else None


def hop_in_fresh_namespace() -> float:
    from dirac.runtime.netns import Namespace

    with Namespace(f"dirac-bench-{os.getpid()}") as ns:
        return one_way_hop_ms(ns.name)


ONE_PORT_URL = "udpm://239.255.76.67:7667?ttl=0"  # every channel on one port (the launch default: each on its audience's port)


def row(n: int, time_limit: float, cores: int, profile: bool, step_ms: float = STEP_MS,
        lcm_url: str | None = None) -> dict:
    from dataclasses import replace

    from dirac.cli import build_parser
    from dirac.cli.launch import spec_of
    from dirac.runtime.launcher import Launch, LaunchConfig

    hop = hop_in_fresh_namespace()
    run_dir = Path(f"/tmp/dirac-process-bench-{n}")
    subprocess.run(["rm", "-rf", str(run_dir)], check=False)
    env_keep = dict(os.environ)
    if profile:
        os.environ["DIRAC_PROFILE_ROBOT"] = "0"
        os.environ["DIRAC_PROFILE_OUT"] = str(OUT / "process-robot0.prof")
    try:
        args = build_parser().parse_args(["launch", "--paper", "--agents", str(n), "--jobs", str(2 * n),
                                          "--seed", "0"])
        spec = spec_of(args)
        if step_ms != spec.step_ms:  # faster robots: idle rounds paced as fast, hand-overs as many ms ahead
            spec = replace(spec, step_ms=step_ms, protocol={**spec.protocol, **fast_protocol(step_ms)})
        out = Launch(LaunchConfig(spec, isolate=True, time_limit_s=time_limit, run_dir=run_dir,
                                  lcm_url=lcm_url)).run()
    finally:
        os.environ.clear()
        os.environ.update(env_keep)
    s, run = out["summary"], out["run"]
    times = np.asarray(run.tick_times, dtype=float)
    lat = np.diff(times)
    ticks = len(times) - 1
    span = (times[-1] - times[0]) / 1000 if ticks > 0 else float("nan")
    cpu = sum(a["status"].get("cpu_run_s", a["status"].get("cpu_s", 0.0)) for a in run.agents.values())
    cpu_round_ms = 1000 * cpu / max(1, s["ticks"])
    floor = 4 * hop + cpu_round_ms / cores
    return {"robots": n, "step_ms": step_ms, "ceiling_per_s": 1000 / step_ms, "ticks": ticks,
            "ticks_per_s": ticks / span if span > 0 else None,
            "p50_ms": float(np.percentile(lat, 50)) if len(lat) else None,
            "p99_ms": float(np.percentile(lat, 99)) if len(lat) else None,
            "hop_ms": hop, "cpu_per_round_ms": cpu_round_ms, "floor_ms": floor,
            "jobs_done": s["jobs_done"], "jobs": s["jobs_published"], "collisions": s["collisions"],
            "leader_changes": s["leader_changes"], "super_leader_changes": s["super_leader_changes"],
            "msg_per_robot_tick": s["messages_per_robot_per_tick"],
            "stopped_by": s["stopped_by"], "digest": s["digest"],
            "by_topic": by_topic(run.agents.values(), n * max(1, s["ticks"]))}


def median_run(runs: list[dict]) -> dict:
    """The run of median ticks/s, with every run's ticks/s and p99 beside it."""
    ok = sorted((r for r in runs if r["ticks_per_s"] is not None), key=lambda r: r["ticks_per_s"])
    mid = dict(ok[(len(ok) - 1) // 2] if ok else runs[0])
    mid["runs"] = [{"ticks_per_s": r["ticks_per_s"], "p99_ms": r["p99_ms"], "digest": r["digest"]} for r in runs]
    return mid


def machine_reference() -> dict:
    """The speed of this machine on a fixed workload, so that runs on other
    days (a shared machine's CPU varies: 2.2x between two sessions here)
    compare: ``dirac sim`` of the 30-robot row in this process (the same
    scenario and digest every time), in CPU us per robot-tick."""
    from dirac.cli import build_parser
    from dirac.cli.sim import scenario
    from dirac.sim.fleet import FleetSim

    argv = ["sim", "--paper", "--agents", "30", "--jobs", "60", "--seed", "0"]
    args = build_parser().parse_args(argv)
    cpu0 = time.process_time()
    res = FleetSim(scenario(args, 0, None)).run()
    cpu = time.process_time() - cpu0
    ticks = int(res.summary["ticks"])
    return {"scenario": " ".join(["dirac", *argv]), "cpu_s": cpu, "ticks": ticks,
            "us_per_robot_tick": 1e6 * cpu / (30 * max(1, ticks)), "digest": res.summary["digest"]}


def by_topic(agents, robot_ticks: int) -> dict[str, list[float]]:
    """Topic (zone channels as ``Z*_TOPIC``) -> [sent, heard] per robot per
    tick, from the agents' bus counters: where a robot's traffic goes."""
    out: dict[str, list[float]] = {}
    for a in agents:
        for i, key in enumerate(("sent", "heard")):
            for ch, k in a["stats"].get(key, {}).items():
                out.setdefault(re.sub(r"^DIRAC_Z\d+_", "Z*_", ch), [0.0, 0.0])[i] += k / robot_ticks
    return dict(sorted(out.items(), key=lambda kv: -sum(kv[1])))


def topic_table(rows: list[dict]) -> list[str]:
    """Per robot per tick, by topic, for the rows at the paper's step."""
    rs = [r for r in rows if r["step_ms"] == STEP_MS and r.get("by_topic")]
    if not rs:
        return []
    def weight(t: str) -> float:
        return -max(sum(r["by_topic"].get(t, [0, 0])) for r in rs)
    topics = sorted({t for r in rs for t in r["by_topic"]}, key=weight)
    head = "| topic | " + " | ".join(f"{r['robots']}: sent | heard" for r in rs) + " |"
    lines = [head, "|---|" + "---:|---:|" * len(rs)]
    for t in topics:
        cells = " | ".join(f"{r['by_topic'].get(t, [0, 0])[0]:.2f} | {r['by_topic'].get(t, [0, 0])[1]:.2f}" for r in rs)
        lines.append(f"| {t} | {cells} |")
    return lines


def fast_protocol(step_ms: float) -> dict:
    """Round pacing at the robots' step; the hand-over lead in rounds kept
    longer than a lease (ProtocolConfig's check), as many ms ahead as before."""
    from dirac.protocol.config import ProtocolConfig

    base = ProtocolConfig()
    return {"round_ms": step_ms, "handover_lead": math.ceil(base.handover_lead * base.round_ms / step_ms)}


def verdict(r: dict) -> str:
    """The targets of the row's fleet size. A ticks/s target at or above the
    row's ceiling (1000/step: a round includes the move) cannot be reached by
    any protocol; it is judged on the rows with a faster step."""
    tgt, out = TARGETS.get(r["robots"]), []
    if tgt is None or r["ticks_per_s"] is None:
        return ""
    if tgt >= r["ceiling_per_s"]:
        out.append(f">= {tgt:g}/s: beyond a {r['step_ms']:g} ms step's ceiling ({r['ceiling_per_s']:g}/s)")
    else:
        out.append(f">= {tgt:g}/s: {'met' if r['ticks_per_s'] >= tgt else 'NOT met'}")
    if r["robots"] == 30 and r["p99_ms"] is not None:
        out.append(f"p99 <= 3x floor: {'met' if r['p99_ms'] <= 3 * r['floor_ms'] else 'NOT met'}")
    return "; ".join(out)


def table(rows: list[dict]) -> list[str]:
    head = ("| robots | step ms | ceiling ticks/s | ticks | ticks/s | p50 ms | p99 ms | floor ms | p99/floor | hop ms "
            "| CPU/round ms | msg/robot/tick | jobs | collisions | target |")
    lines = [head, "|---" * 15 + "|"]
    for r in rows:
        ok = verdict(r)
        f = lambda v, d=1: "-" if v is None else f"{v:.{d}f}"
        tps = f(r["ticks_per_s"], 2)
        if len(r.get("runs", ())) > 1:  # the median run, and the spread of all
            got = sorted(x["ticks_per_s"] or 0.0 for x in r["runs"])
            tps += f" ({got[0]:.2f}-{got[-1]:.2f}, {len(got)} runs)"
        lines.append(f"| {r['robots']} | {r['step_ms']:g} | {r['ceiling_per_s']:g} | {r['ticks']} | {tps} | "
                     f"{f(r['p50_ms'])} | {f(r['p99_ms'])} | "
                     f"{f(r['floor_ms'])} | {f(r['p99_ms'] / r['floor_ms'] if r['p99_ms'] else None, 2)} | "
                     f"{f(r['hop_ms'], 3)} | {f(r['cpu_per_round_ms'])} | {f(r['msg_per_robot_tick'])} | "
                     f"{r['jobs_done']}/{r['jobs']} | "
                     f"{r['collisions']} | {ok} |")
    return lines


def profile_text(top: int = 25) -> str:
    path = OUT / "process-robot0.prof"
    if not path.exists():
        return "(no profile)"
    import io

    buf = io.StringIO()
    st = pstats.Stats(str(path), stream=buf)
    st.sort_stats("tottime").print_stats(top)
    return buf.getvalue()


def plot(rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for step, mark in ((STEP_MS, "o-"), (FAST_STEP_MS, "^--")):
        rs = [r for r in rows if r["step_ms"] == step]
        n = [r["robots"] for r in rs]
        a.plot(n, [r["ticks_per_s"] or 0 for r in rs], mark, label=f"ticks/s, {step:g} ms step")
        b.plot(n, [r["p50_ms"] or 0 for r in rs], mark, label=f"p50, {step:g} ms step")
        b.plot(n, [r["p99_ms"] or 0 for r in rs], mark, alpha=0.5, label=f"p99, {step:g} ms step")
        b.plot(n, [r["floor_ms"] for r in rs], "k:", label=f"floor, {step:g} ms step")
    a.axhline(1000 / STEP_MS, color="grey", lw=0.8, label=f"ceiling of a {STEP_MS:g} ms step")
    a.plot(list(TARGETS), list(TARGETS.values()), "r*", ms=10, label="target")
    a.set_xlabel("robot processes")
    a.set_ylabel("ticks/s")
    a.legend(fontsize=7)
    b.set_xlabel("robot processes")
    b.set_ylabel("tick latency, ms")
    b.set_yscale("log")
    b.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(OUT / "process.png", dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="5, 10 and 30 robots only")
    ap.add_argument("--rows", help="comma-separated robot counts")
    ap.add_argument("--time-limit", type=float, default=40.0, help="per row, at least 1.2 s per robot")
    ap.add_argument("--no-fast", action="store_true", help=f"without the {FAST_STEP_MS:g} ms step rows")
    ap.add_argument("--repeat", type=int, default=REPEAT,
                    help=f"runs of each row with a target, judged on the median (default {REPEAT})")
    ap.add_argument("--one-port", action="store_true",
                    help="every channel on one multicast port, not each on the port of its audience (the launch "
                         "default, zone_ports=1: dirac/transport/ports.py); writes process-one-port.*")
    args = ap.parse_args(argv)
    if os.geteuid() != 0:
        print("process_bench: needs root (a private network namespace); skipped", file=sys.stderr)
        return 0
    counts = [int(x) for x in args.rows.split(",")] if args.rows else ([5, 10, 30] if args.quick else list(ROWS))
    cores = os.cpu_count() or 1
    OUT.mkdir(parents=True, exist_ok=True)
    rows = []
    plan = [(n, STEP_MS) for n in counts] + [(n, FAST_STEP_MS) for n in FAST_ROWS if not args.no_fast]
    for n, step in plan:
        t0 = time.perf_counter()
        limit = max(args.time_limit, 1.2 * n)  # 100 processes take ~40 s of the 2 cores to start
        runs = [row(n, limit, cores, profile=False, step_ms=step, lcm_url=ONE_PORT_URL if args.one_port else None)
                for _ in range(max(1, args.repeat) if n in TARGETS else 1)]
        rows.append(median_run(runs))
        print(f"process_bench: {n} robots, {step:g} ms step, done in {time.perf_counter() - t0:.0f} s: {rows[-1]}",
              file=sys.stderr)
    # the profile in a run of its own: the table is not measured with a
    # super-leader under cProfile (its figures are printed beside the profile)
    profiled = None if args.one_port or 30 not in counts else row(30, max(args.time_limit, 36.0), cores, profile=True)
    ref = machine_reference()
    lines = table(rows)
    ref_line = (f"Machine reference (the same fixed workload every run): `{ref['scenario']}` in-process, "
                f"{ref['cpu_s']:.2f} s CPU for {ref['ticks']} ticks, {ref['us_per_robot_tick']:.0f} us per robot-tick "
                f"(digest {ref['digest'][:16]}).")
    print("\n".join(lines) + "\n" + ref_line)
    load = Path("/proc/loadavg").read_text().split()[:3]
    if args.one_port:  # beside process.md, not over it
        md = ["# Robot processes, every channel on one multicast port (bench/process_bench.py --one-port)", "",
              f"`--lcm-url '{ONE_PORT_URL}'`; {cores} cores; load average at the end {' '.join(load)}.", "",
              *lines]
        (OUT / "process-one-port.md").write_text("\n".join(md) + "\n")
        (OUT / "process-one-port.json").write_text(json.dumps(rows, indent=1))
        return 0
    md = ["# Robot processes in real time (bench/process_bench.py)", "",
          ("Each channel on the multicast port of its audience (zone_ports=1, the launch default: "
           "dirac/transport/ports.py; `--one-port` for the fleet on one port: process-one-port.md). "
           "A tick needs the world's step (its ceiling, 1000/step ticks/s) and the round's protocol."), "",
          f"{cores} cores; load average at the end {' '.join(load)} (the machine is shared).", "",
          ref_line, "", *lines, "", "## Traffic per robot per tick, by topic (the agents' bus counters; start-up included)", "",
          *topic_table(rows), "", "## Profile: robot 0 at 30 robots (tottime)", "",
          "A run of its own, not in the table"
          + (f": {profiled['ticks_per_s']:.2f} ticks/s, p50 {profiled['p50_ms']:.0f} ms, p99 {profiled['p99_ms']:.0f} ms"
             " with the super-leader under cProfile." if profiled and profiled["ticks_per_s"] else "."),
          "", "```", profile_text(), "```"]
    (OUT / "process.md").write_text("\n".join(md) + "\n")
    (OUT / "process.json").write_text(json.dumps({"rows": rows, "machine_reference": ref}, indent=1))
    plot(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
