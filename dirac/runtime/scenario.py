"""The run's scenario as a JSON file shared by every process of a launch:
the map (a path, or the paper's), zones, robots' starts, the job list and
the fleet-wide knobs (roster, balance, step time, protocol and planner
overrides). ``dirac launch`` writes it from the same options ``dirac sim``
takes, so both runs start from the same scenario."""

from __future__ import annotations

import json
from collections import Counter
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
        self._check_starts()
        return self

    def _check_starts(self) -> None:
        """One free cell per robot, none shared (a typo would put two robots on one cell)."""
        if not isinstance(self.starts, list):
            raise ValueError(f"starts: expected a list of cells, one per robot, got {self.starts!r}")
        for r, c in enumerate(self.starts):
            if type(c) is not int:
                raise ValueError(f"starts[{r}]: {c!r} is not a cell number")
            if not self.grid.on_map(c):
                raise ValueError(f"robot {r}'s start {c} is off the {self.grid.height}x{self.grid.width} map")
            self.grid.check_free(c, f"robot {r}'s start")
        if len(set(self.starts)) != len(self.starts):
            twice = sorted(c for c, k in Counter(self.starts).items() if k > 1)
            raise ValueError(f"starts: cell(s) {twice} hold two robots")


def write_spec(path: Path, spec: Spec) -> None:
    d = {f.name: getattr(spec, f.name) for f in fields(spec) if f.name not in ("grid", "layout")}
    d["jobs"] = [asdict(j) for j in spec.jobs]
    path.write_text(json.dumps(d, indent=1))


class SpecError(ValueError):
    """A scenario file that cannot be read, parsed or resolved: says which and why."""


REQUIRED = ("map", "zones", "overlap", "starts")


def load_spec(path: str | Path, map_override: str | None = None, zones: str | None = None,
              overlap: int | None = None) -> Spec:
    """The scenario in ``path`` (JSON, or TOML for a ``.toml`` file), resolved:
    its map read and its zones laid out. ``SpecError`` names what is wrong."""
    d = _read(Path(path))
    names = {f.name for f in fields(Spec)} - {"grid", "layout"}
    unknown, missing = sorted(set(d) - names), [k for k in REQUIRED if k not in d]
    if unknown or missing:
        said = [f"unknown key(s) {', '.join(unknown)}"] if unknown else []
        said += [f"missing key(s) {', '.join(missing)}"] if missing else []
        raise SpecError(f"{path}: {'; '.join(said)} (keys: {', '.join(sorted(names))})")
    try:
        d["jobs"] = [JobSpec(**j) for j in d.get("jobs", [])]
        return Spec(**d).resolve(map_override, zones, overlap)
    except (OSError, TypeError, ValueError) as e:
        raise SpecError(f"{path}: {e}") from None


def _read(path: Path) -> dict:
    try:
        text = path.read_text()
    except OSError as e:
        raise SpecError(f"{path}: {e.strerror or e}") from None
    try:
        if path.suffix == ".toml":
            import tomllib  # (Python >= 3.11)

            d = tomllib.loads(text)
        else:
            d = json.loads(text)
    except ImportError:
        raise SpecError(f"{path}: a TOML scenario needs Python >= 3.11 (tomllib); write it as JSON") from None
    except ValueError as e:  # (json.JSONDecodeError and tomllib.TOMLDecodeError are ValueErrors)
        raise SpecError(f"{path}: not valid {'TOML' if path.suffix == '.toml' else 'JSON'}: {e}") from None
    if not isinstance(d, dict):
        raise SpecError(f"{path}: expected an object of scenario keys, got {type(d).__name__}")
    return d
