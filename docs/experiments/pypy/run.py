"""EXPERIMENT (docs/experiments/pypy): the scale bench's row built without bench/common.py
(which needs Python 3.10), for PyPy 3.9 and CPython alike. Usage: run.py ROBOTS TICKS."""
import sys, time, math
import gc
if not hasattr(gc, "freeze"): gc.freeze = gc.unfreeze = lambda: None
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
print(f"n={n} ticks={s['ticks']} setup={t1-t0:.2f}s startup={first-t1:.2f}s steady={steady:.2f}s "
      f"ticks/s={s['ticks']/steady:.3f} us/robot-tick={steady/(s['ticks']*n)*1e6:.0f} "
      f"collisions={s['collisions']} done={s['jobs_done']}/{s['jobs_published']} digest={s['digest'][:16]}")
