"""Build the mypyc experiment in place (docs/experiments/mypyc/README.md).

From the top of a checkout with compiled-core.patch applied:

    python docs/experiments/mypyc/build.py build_ext --inplace -j2

It writes a .so beside each compiled module and one shared library at the
top; `git clean -fX -- '*.so'` goes back to plain Python."""

import sys
from pathlib import Path

from mypyc.build import mypycify
from setuptools import setup

HERE = Path(__file__).resolve().parent
SIM = ("event_loop", "fault_driver", "fleet", "network", "stale", "results", "faults")
MODULES = sorted(
    # fastcodec puts its functions on lcm-gen's classes: a compiled function is no method
    [p for p in Path("dirac/protocol").glob("*.py") if p.name != "fastcodec.py"]
    + [Path("dirac/sim") / f"{m}.py" for m in SIM]
    + [Path(p) for p in ("sim_backend/world.py", "sim_backend/interlock.py", "dirac/world/grid.py",
                         "dirac/controller.py")]
)

if __name__ == "__main__":
    if not Path("dirac/protocol/node.py").is_file():
        sys.exit("run from the top of a DiRAC checkout")
    setup(name="dirac-mypyc-experiment", packages=[],
          ext_modules=mypycify(["--config-file", str(HERE / "mypy.ini"), *map(str, MODULES)], opt_level="3"))
