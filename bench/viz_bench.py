"""Frame time of the live page (``dirac viz``) with 1,000 robots, measured in
headless Chromium by the page itself: the interval between
requestAnimationFrame callbacks (what a viewer sees; 16.7 ms is 60 fps), the
time one draw takes, and the time one WebSocket update takes to apply.

The fleet is a synthetic recorded run (real DiRAC messages, real LCM log):
N robots random-walking on an open 64x64 map with 4x4 zones, every robot's
agent_state_t each 100 ms round (so every update moves the whole fleet),
zone ticks, leaders, a super-leader, jobs and mandates; replayed by
``dirac viz --replay`` at 1x (10 updates/s) and 4x (40 updates/s). The
30-robot row is the paper's fleet size, for comparison. Writes
bench/out/viz.md and viz.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "bench" / "out"
sys.path.insert(0, str(ROOT / "tests"))  # the browser helpers the tests use

BUDGET_MS = 1000.0 / 60
SIDE = 64
ROUNDS = 200  # 20 s of log


def write_map(path: Path, rng: np.random.Generator) -> np.ndarray:
    free = np.ones((SIDE, SIDE), dtype=bool)
    for _ in range(40):  # shelves: short bars
        r, c = rng.integers(2, SIDE - 3, size=2)
        if rng.random() < 0.5:
            free[r, c:c + 4] = False
        else:
            free[r:r + 4, c] = False
    rows = ["".join("." if f else "@" for f in row) for row in free]
    path.write_text(f"type octile\nheight {SIDE}\nwidth {SIDE}\nmap\n" + "\n".join(rows) + "\n")
    return free


def synthetic_log(path: Path, n: int, seed: int = 0) -> None:
    """A recorded-looking run of ``n`` robots: see the module docstring."""
    import dirac_msgs as m
    from dirac.protocol.wire import zone_channel
    from dirac.viz.log import LogWriter
    from dirac.world.zones import ZoneLayout

    rng = np.random.default_rng(seed)
    map_path = path.with_suffix(".map")
    free = write_map(map_path, rng)
    layout = ZoneLayout(SIDE, SIDE, 4, 4, 1)
    cells = np.flatnonzero(free.ravel())
    pos = rng.choice(cells, size=n, replace=False)
    flat = free.ravel()
    log = LogWriter(path, {"map": str(map_path), "zones": "4x4", "overlap": 1, "agents": n, "source": "synthetic"})
    nz = len(layout)
    leaders = [int(rng.integers(n)) for _ in range(nz)]
    for z in range(nz):
        a = m.leader_assignment_t()
        a.super_term, a.super_leader_id, a.zone, a.leader_id, a.leader_term = 1, 0, z, leaders[z], 1
        a.previous_leader_id, a.handover_tick = -1, -1
        log.write(0.0, zone_channel(z, "LEADER"), a.encode())
    jobs: dict[int, list] = {}
    next_job = 0
    for k in range(ROUNDS):
        t = 100.0 * k + 1.0
        for z in range(nz):
            tk = m.tick_t()
            tk.zone, tk.leader_id, tk.term, tk.tick = z, leaders[z], 1, k
            log.write(t, zone_channel(z, "GLOBAL_TICK"), tk.encode())
        steps = rng.choice(np.array([1, -1, SIDE, -SIDE, 0]), size=n)
        for r in range(n):
            nxt = int(pos[r] + steps[r])
            if not (0 <= nxt < SIDE * SIDE and flat[nxt] and abs(nxt % SIDE - pos[r] % SIDE) <= 1):
                nxt = int(pos[r])
            s = m.agent_state_t()
            s.robot_id, s.cell, s.intent, s.tick, s.term = r, int(pos[r]), nxt, k, 1
            s.zone = layout.owner(int(pos[r]))
            s.status = int(r % 7 == 0) + 2 * int(r % 31 == 0)
            s.goal, s.job_id, s.evict_cell, s.reached_job = -1, -1, -1, -1
            s.zones = list(layout.memberships(int(pos[r])))
            s.n_zones = len(s.zones)
            log.write(t + 2.0 + r * 0.01, zone_channel(s.zone, "DB_UPDATE"), s.encode())
            pos[r] = nxt
        for _ in range(3):  # jobs: published, assigned two rounds later, done ten after
            j = m.job_t()
            j.job_id, j.cell, j.priority = next_job, int(rng.choice(cells)), 1
            log.write(t + 50.0, "DIRAC_JOBS", j.encode())
            jobs[next_job] = [k, j.cell]
            next_job += 1
        for job, (k0, cell) in sorted(jobs.items()):
            if k == k0 + 2:
                a = m.job_assignment_t()
                a.job_id, a.robot_id, a.zone, a.cell, a.tick = job, job % n, layout.owner(cell), cell, k
                log.write(t + 60.0, "DIRAC_ASSIGNMENTS", a.encode())
            elif k == k0 + 12:
                d = m.job_done_t()
                d.job_id, d.robot_id, d.zone, d.term, d.tick, d.cell = job, job % n, layout.owner(cell), 1, k, cell
                log.write(t + 61.0, "DIRAC_JOB_DONE", d.encode())
        if k % 20 == 0:
            md = m.migration_mandate_t()
            md.super_term, md.mandate_id, md.from_zone, md.to_zone, md.count, md.tick = 1, k, 5, 6, 3, k
            log.write(t + 70.0, zone_channel(5, "MANDATE"), md.encode())
        h = m.heartbeat_t()
        h.robot_id, h.role, h.term, h.tick, h.waiting_on_zone = 0, m.heartbeat_t.SUPER_LEADER, 1, k, -1
        log.write(t + 80.0, "DIRAC_SUPER_HEARTBEAT", h.encode())
    log.close()


# One full redraw and its rasterisation: getImageData waits for the canvas's
# pixels (paused, so nothing else runs), 50 times.
FLUSHED = """
const xs = [];
for (let i = 0; i < 50; i++) {
  const a = performance.now();
  draw(a + 1000);
  ctx.getImageData(0, 0, 1, 1);
  xs.push(performance.now() - a);
}
return xs;
"""


def pct(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs), q)) if xs else float("nan")


def measure(driver, log: Path, speed: float, seconds: float) -> dict:
    from viz_browser import VizServer, wait_for

    with VizServer("--replay", str(log)) as s:
        driver.get(s.url)
        wait_for(driver, "window.dirac && dirac.updates > 0", timeout=60, what="the first picture")
        driver.execute_script(f"dirac.send({{cmd: 'speed', value: {speed}}});")
        time.sleep(1.0)  # warm up
        driver.execute_script("dirac.frameTimes = []; dirac.drawTimes = []; dirac.msgTimes = [];"
                              "dirac._u0 = dirac.updates; dirac._t0 = performance.now();")
        time.sleep(seconds)
        got = driver.execute_script(
            "return {frames: dirac.frameTimes, draws: dirac.drawTimes, msgs: dirac.msgTimes,"
            " updates: dirac.updates - dirac._u0, ms: performance.now() - dirac._t0, robots: dirac.drawn.robots,"
            " playing: dirac.playing};")
        driver.execute_script("dirac.send({cmd: 'pause'});")
        time.sleep(0.3)
        flushed = driver.execute_script(FLUSHED)
    return {"speed": speed, "robots": got["robots"], "updates_per_s": got["updates"] * 1000 / got["ms"],
            "frames": got["frames"], "draws": got["draws"], "msgs": got["msgs"], "flushed": flushed,
            "still_playing": got["playing"], "load": os.getloadavg()[0]}


def aggregate(reps: list[dict]) -> dict:
    """One row from its repetitions: percentiles of the pooled samples, and
    the rAF p95 of each repetition (the median and the worst of them)."""
    pool = lambda k: [x for r in reps for x in r[k]]  # noqa: E731
    p95s = sorted(pct(r["frames"], 95) for r in reps)
    return {"speed": reps[0]["speed"], "robots": reps[0]["robots"], "reps": len(reps),
            "updates_per_s": float(np.mean([r["updates_per_s"] for r in reps])),
            "frames": len(pool("frames")), "frame_p50": pct(pool("frames"), 50),
            "frame_p95": float(np.median(p95s)), "frame_p95_worst": p95s[-1],
            "draw_p50": pct(pool("draws"), 50), "draw_p95": pct(pool("draws"), 95),
            "flushed_p50": pct(pool("flushed"), 50), "flushed_p95": pct(pool("flushed"), 95),
            "msg_p50": pct(pool("msgs"), 50), "msg_p95": pct(pool("msgs"), 95),
            "loads": [round(r["load"], 1) for r in reps]}


def table(rows: list[dict]) -> str:
    head = ("| robots | replay speed | updates/s | frames | rAF interval p50 / p95 ms (worst run's p95) | "
            "budget (60 fps) | draw p50 / p95 ms | draw + raster p50 / p95 ms | update applied p50 / p95 ms | "
            "load average per run |")
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        ok = "within" if r["frame_p95"] <= BUDGET_MS * 1.05 else "OVER"
        lines.append(f"| {r['robots']:,} | {r['speed']:g}x | {r['updates_per_s']:.1f} | {r['frames']} | "
                     f"{r['frame_p50']:.1f} / {r['frame_p95']:.1f} ({r['frame_p95_worst']:.1f}) | {BUDGET_MS:.1f} ({ok}) | "
                     f"{r['draw_p50']:.2f} / {r['draw_p95']:.2f} | {r['flushed_p50']:.2f} / {r['flushed_p95']:.2f} | "
                     f"{r['msg_p50']:.2f} / {r['msg_p95']:.2f} | {', '.join(map(str, r['loads']))} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="one run of 3 s per row instead of 3 runs of 6 s")
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    from viz_browser import chromium, missing

    why = missing()
    if why:
        print(f"viz_bench: skipped: {why}", file=sys.stderr)
        return 0
    seconds, reps = (3.0, 1) if args.quick else (6.0, 3)
    load0 = os.getloadavg()[0]
    tmp = Path(tempfile.mkdtemp(prefix="dirac-viz-bench-"))
    plan = ((30, 1.0), (1000, 1.0), (1000, 4.0))
    logs = {}
    for n in sorted({n for n, _ in plan}):
        t0 = time.perf_counter()
        logs[n] = tmp / f"synthetic-{n}.log"
        synthetic_log(logs[n], n)
        print(f"viz_bench: synthetic log of {n} robots ({logs[n].stat().st_size / 1e6:.1f} MB) "
              f"in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    runs: dict[tuple[int, float], list[dict]] = {row: [] for row in plan}
    with chromium() as driver:
        for k in range(reps):  # the rows interleaved, so a busy spell of the machine hits one run of each
            for n, speed in plan:
                r = measure(driver, logs[n], speed, seconds)
                runs[(n, speed)].append(r)
                print(f"viz_bench: run {k + 1}/{reps}: {n} robots at {speed:g}x: rAF p50 {pct(r['frames'], 50):.1f} ms "
                      f"p95 {pct(r['frames'], 95):.1f} ms (load {r['load']:.1f})", file=sys.stderr, flush=True)
    rows = [aggregate(runs[row]) for row in plan]
    import platform

    import selenium

    text = (f"# dirac viz: frame time of the live page\n\n"
            f"Headless Chromium (Debian chromium, selenium {selenium.__version__}), {platform.machine()}, "
            f"no GPU (--disable-gpu: software canvas), {os.cpu_count()} cores shared with other work (load average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end: the frame times move with it); {reps} run(s) of {seconds:g} s per row, the rows interleaved, each after "
            f"1 s of warm-up (p95: the median of the runs' p95s, the worst in brackets). Synthetic run: open {SIDE}x{SIDE} map, 4x4 zones, every robot moving every "
            f"100 ms round (each update carries every robot). rAF interval: time between the page's "
            f"requestAnimationFrame callbacks (what the viewer sees); draw: the script of one full canvas "
            f"redraw; draw + raster: the same with its pixels waited for (getImageData, paused, 50 times); "
            f"update applied: one WebSocket message parsed and applied. What a frame costs beyond these is "
            f"the browser's own compositing, here in software (no GPU) on contended cores.\n\n{table(rows)}\n")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "viz.md").write_text(text)
    (out / "viz.json").write_text(json.dumps(rows, indent=1, sort_keys=True))
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
