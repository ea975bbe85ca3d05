"""What a fleet simulation reports: its figures, its invariants, its digest."""

from __future__ import annotations

import bisect
import hashlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Iterable

import numpy as np

if TYPE_CHECKING:
    from .fleet import FleetSim


@dataclass
class SimResult:
    summary: dict
    fault_log: list[str]

    @classmethod
    def of(cls, sim: "FleetSim", wall: float) -> "SimResult":
        sc, ctl = sim.sc, sim.controller
        recs = ctl.records()
        s = ctl.summary()
        ticks = max(sim.max_tick, 0)
        done = [(j, r.done) for j, r in recs.items() if r.done is not None]
        lat = [tick_at(sim, d.ms) - tick_at(sim, recs[j].published_ms) for j, d in done]
        lost = lost_jobs(sim)
        makespan = max((d.tick for _, d in done), default=0)
        settled = makespan if ctl.done() else ticks
        digest = run_digest(sim.world.digest(upto_tick=settled), [(j, d.robot, d.tick) for j, d in done])
        stats = sim.net.stats
        robot_ticks = max(1, sim.n * max(ticks, 1))
        summary = {
            "agents": sim.n, "zones": len(sc.layout), "seed": sc.seed, "faults": str(sc.faults),
            "balance": sc.balance,
            "jobs_published": s["jobs_published"], "jobs_done": s["jobs_done"], "jobs_lost": len(lost),
            "jobs_duplicated": s["jobs_duplicated"], "jobs_open": s["jobs_open"],
            "finished": ctl.done(),
            "collisions": sim.world.collisions(), "ticks": ticks, "rounds_run": sim.rounds_run,
            "makespan": makespan,
            "mean_job_latency": float(np.mean(lat)) if lat else None,
            "p95_job_latency": float(np.percentile(lat, 95)) if lat else None,
            "leader_changes": sim.leader_changes,
            "super_leader_changes": max(0, len(sim.super_terms) - 1),
            "two_supers_in_a_term": sum(1 for v in sim.supers_by_term.values() if len(v) > 1),
            "digest_splits": sim.digest_splits,
            "messages_per_robot_per_tick": stats.messages / robot_ticks,
            "bytes_per_robot_per_tick": stats.bytes / robot_ticks,
            "sim_ms": sim.now, "wall_s": wall, "ticks_per_s": ticks / wall if wall > 0 else None,
            "shortcuts": ("decode once per publication (and once for byte-identical re-sends), one shared planner, "
                          "re-announced leader assignments a robot already holds not queued") if sc.share else "none",
            "timing": timing(sim),
            "digest": digest,
        }
        return cls(summary, sim.fault_log)

    @property
    def violations(self) -> dict[str, int]:
        s = self.summary
        return {k: s[k] for k in ("collisions", "jobs_lost", "jobs_duplicated", "digest_splits",
                                  "two_supers_in_a_term") if s[k]}


def timing(sim: "FleetSim") -> dict[str, int]:
    """What timing decided in the run, over the live robots (``Node.timing``):
    all zero, and the run is the same on any clock and across processes."""
    out: dict[str, int] = {}
    for r in sorted(sim.nodes):
        for k, v in sim.nodes[r].timing().items():
            out[k] = out.get(k, 0) + v
    # the world's too: a follower's move failed because its cell's occupant
    # had not left within follow_timeout_ms (a world pickled before it: 0)
    out["follow_timeouts"] = getattr(sim.world, "follow_timeouts", 0)
    return out


def run_digest(world_digest: str, done: Iterable[tuple[int, int, int]]) -> str:
    """A run's outcome: the world's digest (its moves up to the tick the
    outcome was settled at: the makespan when every job is done, else the
    last tick) and each done job's (job, robot, tick), in job order. The
    in-process simulator and ``dirac launch`` compute it alike, so the two
    can be compared."""
    h = hashlib.sha256(world_digest.encode())
    for j, robot, tick in sorted(done):
        h.update(f"{j}:{robot}:{tick};".encode())
    return h.hexdigest()


def tick_at(sim: "FleetSim", ms: float | None) -> int:
    """The fleet's tick at simulated time ``ms``."""
    if ms is None:
        return 0
    return bisect.bisect_right(sim.tick_times, ms) - 1


def lost_jobs(sim: "FleetSim") -> list[int]:
    """Jobs a leader took (acked or assigned) that are neither confirmed
    done nor held in their zone by a live robot: in the freshest agreed
    snapshot any live robot has (as open, assigned or done: a lost
    confirmation is answered at the controller's next poll), or in the
    working state of a live leader at that round or later. A successor
    still waiting for its first round holds what it inherited and has
    acked since, and a stale leader's later snapshot does not hide it
    (10,000-seed sweep seed 4729)."""
    freshest: dict[int, Any] = {}  # zone -> its zone_snapshot_t
    for node in sim.nodes.values():
        snaps = list(node.agent.latest.items())
        snaps += [(z, ldr.snapshot) for z, ldr in node.leading.items()
                  if ldr.snapshot is not None and ldr.snapshot.zone == z]
        for z, snap in snaps:
            cur = freshest.get(z)
            if cur is None or (snap.tick, snap.term) > (cur.tick, cur.term):
                freshest[z] = snap
    held = {j.job_id for s in freshest.values() for j in s.jobs}
    held |= {j for s in freshest.values() for j in s.done_jobs}
    for node in sim.nodes.values():
        for z, ldr in node.leading.items():
            snap = freshest.get(z)
            if snap is None or (ldr.tick, ldr.term) >= (snap.tick, snap.term):
                held |= set(ldr.state.pool) | set(ldr.state.done) | set(ldr.jobs.new_jobs)
            else:
                held |= set(ldr.jobs.new_jobs)
    lost = []
    for j, r in sim.controller.records().items():
        taken = r.acked_ms is not None or r.assignments
        if taken and r.done is None and r.refused is None and j not in held:
            lost.append(j)
    return lost
