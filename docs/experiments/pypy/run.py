"""EXPERIMENT (docs/experiments/pypy): the scale bench's row built without bench/common.py
(which needs Python 3.10), for PyPy 3.9 and CPython alike.
Usage: run.py ROBOTS TICKS [--numpy-off] [--floor [RUNS]]
--numpy-off: numpy_off.py's patches first; --floor: the row's robots as null nodes
(dirac/sim/null_round.py), RUNS times (the JIT warms up in the first)."""
import sys, time, math
import gc
if not hasattr(gc, "freeze"): gc.freeze = gc.unfreeze = lambda: None
if "--numpy-off" in sys.argv:
    sys.argv.remove("--numpy-off")
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
    import numpy_off  # noqa: F401
floor_runs = 0
if "--floor" in sys.argv:
    i = sys.argv.index("--floor")
    floor_runs = int(sys.argv[i + 1]) if len(sys.argv) > i + 1 else 1
    del sys.argv[i:]
from pathlib import Path
from dataclasses import replace
import numpy as np
from dirac.jobs_stream import random_jobs
from dirac.sim.fleet import FleetSim, Scenario, random_starts
from dirac.world.movingai import read_map
from dirac.world.zones import ZoneLayout
def zones_for(n, height, width, per_zone=75):
    z = max(1, round(n / per_zone))
    rows = max(1, min(height, round(math.sqrt(z * height / width))))
    cols = max(1, min(width, round(z / rows)))
    return rows, cols
n = int(sys.argv[1]); ticks = int(sys.argv[2])
grid = read_map(next(Path("/work/shared/data/mapf/lorr").rglob("warehouse_large.map")))
rows, cols = zones_for(n, grid.height, grid.width)
layout = ZoneLayout(grid.height, grid.width, rows, cols, 1)
rng = np.random.default_rng(0)
starts = random_starts(grid, n, rng)
j = max(1, math.ceil(n * ticks / 300))
sc0 = Scenario(grid, layout, starts, [], seed=0, balance=True, max_ticks=ticks)
jobs = random_jobs(grid, layout, j, rng, spread="uniform", window_ms=ticks * sc0.step_ms)
sc = replace(sc0, jobs=jobs)
if floor_runs:
    from dirac.sim.null_round import floor
    for _ in range(floor_runs):
        f = floor(sc)
        print(f"n={n} floor us/robot-tick={f.us_per_robot_tick:.1f} msg/robot/tick={f.msgs_per_robot_tick:.3f} "
              f"heard/robot/tick={f.heard_per_robot_tick:.3f} collisions={f.collisions}", flush=True)
    sys.exit(0)
stamps = []
class T(FleetSim):
    def _advance(self, tick):
        super()._advance(tick); stamps.append((tick, time.perf_counter()))
t0 = time.perf_counter()
sim = T(sc)
t1 = time.perf_counter()
res = sim.run()
t2 = time.perf_counter()
s = res.summary
first = stamps[0][1]
steady = t2 - first
h = len(stamps) // 2
late = (stamps[-1][1] - stamps[h][1]) / ((len(stamps) - 1 - h) * n) * 1e6
print(f"n={n} ticks={s['ticks']} setup={t1-t0:.2f}s startup={first-t1:.2f}s steady={steady:.2f}s "
      f"ticks/s={s['ticks']/steady:.3f} us/robot-tick={steady/(s['ticks']*n)*1e6:.0f} 2nd-half={late:.0f} "
      f"collisions={s['collisions']} done={s['jobs_done']}/{s['jobs_published']} digest={s['digest'][:16]}")
