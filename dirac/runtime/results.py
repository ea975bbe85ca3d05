"""A launch's result in the very form ``dirac sim`` prints: the processes'
reports (the World, the controller, each agent's held zone state and
counters, the world's observations) gathered into the attributes
``SimResult.of`` reads of a FleetSim, so the figures and the digest
(``run_digest(world.digest(upto_tick=settled), done)``) are computed by the
same code."""

from __future__ import annotations

import pickle
from pathlib import Path
from types import SimpleNamespace

from ..sim.results import SimResult


def _load(path: Path):
    try:
        with open(path, "rb") as f:
            return pickle.load(f)
    except (OSError, EOFError, pickle.UnpicklingError):
        return None


def _node(rep: dict) -> SimpleNamespace:
    leading = {z: SimpleNamespace(snapshot=d["snapshot"], jobs=SimpleNamespace(new_jobs=d["new_jobs"]),
                                  tick=d["tick"], term=d["term"], state=SimpleNamespace(pool=d["pool"], done=d["done"]))
               for z, d in rep["leading"].items()}
    timing = rep.get("timing", {})
    return SimpleNamespace(agent=SimpleNamespace(latest=rep["latest"]), leading=leading, timing=lambda: timing)


class ProcessRun:
    """What SimResult.of reads of a FleetSim, from a launch's reports."""

    def __init__(self, run_dir: Path, spec, faults, n: int, end_ms: float, fault_log: list[str]) -> None:
        w = _load(run_dir / "world.pkl")
        c = _load(run_dir / "controller.pkl")
        if w is None:
            raise RuntimeError(f"no world report in {run_dir} (see {run_dir}/logs/world.log)")
        if c is None:
            raise RuntimeError(f"no controller report in {run_dir} (see {run_dir}/logs/jobs.log)")
        self.world, self.controller = w["world"], c["controller"]
        self.sc = SimpleNamespace(layout=spec.layout, seed=spec.seed, faults=faults, balance=spec.balance,
                                  share=False)
        self.n, self.now, self.fault_log = n, end_ms, fault_log
        for k in ("max_tick", "rounds_run", "tick_times", "digest_splits", "leader_changes", "super_terms",
                  "supers_by_term"):
            setattr(self, k, w[k])
        self.agents = {r: a for r in range(n) if (a := _load(run_dir / f"agent-{r}.pkl")) is not None}
        self.nodes = {r: _node(a) for r, a in self.agents.items()}
        msgs = sum(a["stats"]["published"] for a in self.agents.values())
        nbytes = sum(a["stats"].get("bytes_published", 0) for a in self.agents.values())
        self.net = SimpleNamespace(stats=SimpleNamespace(messages=msgs, bytes=nbytes))
        self.world_report = w

    def result(self, wall_s: float) -> SimResult:
        return SimResult.of(self, wall_s)

    def transport_dropped(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for a in self.agents.values():
            for k, v in a["stats"]["dropped"].items():
                out[k] = out.get(k, 0) + v
        return out
