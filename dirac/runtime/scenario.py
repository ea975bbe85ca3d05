"""The run's scenario as a JSON file shared by every process of a launch:
the map (a path, or the paper's), zones, robots' starts, the job list and
the fleet-wide knobs (roster, balance, step time, protocol and planner
overrides). ``dirac launch`` writes it from the same options ``dirac sim``
takes, so both runs start from the same scenario."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from ..controller import JobSpec
from ..planning.decision import PlannerConfig
from ..protocol.config import ProtocolConfig
from ..world.grid import Grid
from ..world.maps import load_paper_map
from ..world.movingai import read_map
from ..world.zones import ZoneLayout, parse_zones


@dataclass
class Spec:
    map: str | None  # None: the paper's map
    zones: str
    overlap: int
    starts: list[int]
    jobs: list[JobSpec]
    seed: int = 0
    step_ms: float = 100.0
    balance: bool = True
    max_ticks: int = 2000
    protocol: dict = field(default_factory=dict)  # ProtocolConfig overrides
    controller: dict = field(default_factory=dict)  # JobController overrides (retransmit_ms, poll_ms)
    planner: dict = field(default_factory=dict)  # PlannerConfig.lifelong overrides
    frame: dict = field(default_factory=dict)  # grid cell <-> metres (hal.frame.CellFrame.from_config)
    hals: list[str] = field(default_factory=list)  # each robot's link: "sim" | "can" | "mavlink" (empty: all sim)
    grid: Grid | None = None
    layout: ZoneLayout | None = None

    @property
    def roster(self) -> int:
        return len(self.starts)

    def protocol_config(self) -> ProtocolConfig:
        return ProtocolConfig(**self.protocol)

    def planner_config(self) -> PlannerConfig:
        return PlannerConfig.lifelong(**self.planner)

    def resolve(self, map_override: str | None = None, zones: str | None = None,
                overlap: int | None = None) -> "Spec":
        if map_override:
            self.map = map_override
        self.zones = zones or self.zones
        self.overlap = self.overlap if overlap is None else overlap
        self.grid = read_map(self.map) if self.map else load_paper_map()
        rows, cols = parse_zones(self.zones)
        self.layout = ZoneLayout(self.grid.height, self.grid.width, rows, cols, self.overlap)
        return self


def write_spec(path: Path, spec: Spec) -> None:
    d = {f.name: getattr(spec, f.name) for f in fields(spec) if f.name not in ("grid", "layout")}
    d["jobs"] = [asdict(j) for j in spec.jobs]
    path.write_text(json.dumps(d, indent=1))


def load_spec(path: str | Path, map_override: str | None = None, zones: str | None = None,
              overlap: int | None = None) -> Spec:
    d = json.loads(Path(path).read_text())
    d["jobs"] = [JobSpec(**j) for j in d.get("jobs", [])]
    return Spec(**d).resolve(map_override, zones, overlap)
