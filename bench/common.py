"""Helpers shared by the benchmarks: paths, peer CSVs, tables, progress, files, plots.

Nothing here knows about a particular benchmark; every function takes what it
needs as arguments (no module state besides constants).
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import math
import platform
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence, TextIO

BENCH_DIR = Path(__file__).resolve().parent
REPO_ROOT = BENCH_DIR.parent
DEFAULT_DATA = REPO_ROOT.parent / "shared" / "data"
DEFAULT_OUT = BENCH_DIR / "out"

# Peer CSVs in <data>/peers/, by the short name the benchmarks print.
PEER_FILES: dict[str, str] = {
    "pibt": "pypibt-1000steps.csv",
    "lacam3-10s": "lacam3-10s-1thread.csv",
    "lacam3-first": "lacam3-first-solution.csv",
}

PeerKey = tuple[str, int, int]  # (map stem, scenario number, agents)
TableCell = str | int | float | None


# --------------------------------------------------------------------------- #
# Arguments
# --------------------------------------------------------------------------- #


def parse_ranges(text: str) -> list[int]:
    """'1-3,7,9-10' -> [1, 2, 3, 7, 9, 10] (sorted, unique)."""
    out: set[int] = set()
    for part in filter(None, (p.strip() for p in text.split(","))):
        m = re.fullmatch(r"(\d+)(?:\s*-\s*(\d+))?", part)
        if not m:
            raise ValueError(f"bad range {part!r} in {text!r} (want e.g. 1-25 or 1,3,5-7)")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if lo > hi:
            raise ValueError(f"empty range {part!r}")
        out.update(range(lo, hi + 1))
    if not out:
        raise ValueError(f"no numbers in {text!r}")
    return sorted(out)


def format_ranges(values: Iterable[int]) -> str:
    """[1, 2, 3, 7] -> '1-3,7'."""
    vals = sorted(set(values))
    parts: list[str] = []
    i = 0
    while i < len(vals):
        j = i
        while j + 1 < len(vals) and vals[j + 1] == vals[j] + 1:
            j += 1
        parts.append(str(vals[i]) if i == j else f"{vals[i]}-{vals[j]}")
        i = j + 1
    return ",".join(parts)


# --------------------------------------------------------------------------- #
# Peer results
# --------------------------------------------------------------------------- #


@dataclass(frozen=True)
class PeerResult:
    """One reference solver's result on one instance (SoC: last step off goal + 1)."""

    solved: bool
    soc: int | None
    lb_soc: int | None
    makespan: int | None
    time_s: float | None
    at_goal: int | None = None  # robots on their goal at the end, where the CSV says

    @property
    def soc_over_lb(self) -> float | None:
        if not self.solved or self.soc is None or not self.lb_soc:
            return None
        return self.soc / self.lb_soc


PeerTable = dict[PeerKey, PeerResult]


def _opt_int(text: str | None) -> int | None:
    return int(text) if text not in (None, "") else None


def _opt_float(text: str | None) -> float | None:
    return float(text) if text not in (None, "") else None


def peer_key(row: Mapping[str, str]) -> PeerKey:
    """Normalise both CSV spellings: ``random-32-32-10.map`` / ``random-32-32-10`` and
    ``random-32-32-10-random-7.scen`` / ``7``."""
    map_name = row["map"].strip().removesuffix(".map")
    scen = row["scen"].strip()
    m = re.search(r"(\d+)(?:\.scen)?$", scen)
    if not m:
        raise ValueError(f"cannot read a scenario number from {scen!r}")
    return map_name, int(m.group(1)), int(row["N"])


def peer_result(row: Mapping[str, str]) -> PeerResult:
    solved = row["solved"].strip().lower() in ("1", "true", "yes")
    time_s = _opt_float(row.get("time_s") or row.get("wall_s"))
    return PeerResult(
        solved, _opt_int(row.get("soc")), _opt_int(row.get("lb_soc")),
        _opt_int(row.get("makespan")), time_s, _opt_int(row.get("agents_at_goal_at_end")),
    )


def load_peer_csv(path: Path) -> PeerTable:
    """One peer CSV keyed by (map, scen, N); a repeated key is an error."""
    table: PeerTable = {}
    with path.open(newline="") as f:
        for row in csv.DictReader(f):
            key = peer_key(row)
            if key in table:
                raise ValueError(f"{path}: instance {key} appears twice")
            table[key] = peer_result(row)
    return table


def load_peers(peers_dir: Path, files: Mapping[str, str] = PEER_FILES) -> dict[str, PeerTable]:
    """Every peer CSV that exists; missing ones are reported on stderr and left out."""
    peers: dict[str, PeerTable] = {}
    for name, filename in files.items():
        path = peers_dir / filename
        if not path.is_file():
            warn(f"peer results {path} absent: the {name} columns stay empty")
            continue
        peers[name] = load_peer_csv(path)
    return peers


def peer_data_checks(peers: Mapping[str, PeerTable], keys: Iterable[PeerKey]) -> list[str]:
    """Oddities in the peer data over ``keys``: missing instances, lower bounds that
    disagree between CSVs, LaCAM3's 10 s result worse than its first solution."""
    keys = sorted(keys)
    notes: list[str] = []
    for name, table in peers.items():
        missing = [k for k in keys if k not in table]
        if missing:
            notes.append(f"{name}: {len(missing)} of {len(keys)} instances missing, e.g. {missing[:3]}")
    for k in keys:
        lbs = {name: t[k].lb_soc for name, t in peers.items() if k in t and t[k].lb_soc is not None}
        if len(set(lbs.values())) > 1:
            notes.append(f"{k}: peers disagree on lb_soc {lbs}")
    ten, first = peers.get("lacam3-10s", {}), peers.get("lacam3-first", {})
    worse = [
        (k, ten[k].soc, first[k].soc)
        for k in keys
        if k in ten and k in first and None not in (ten[k].soc, first[k].soc)
        and ten[k].soc > first[k].soc  # type: ignore[operator]
    ]
    if worse:
        shown = ", ".join(f"{k[0]} scen {k[1]} N={k[2]} ({a} > {b})" for k, a, b in worse[:6])
        notes.append(
            f"lacam3-10s has a higher SoC than lacam3-first on {len(worse)} of {len(keys)} "
            f"instances (the two CSVs are separate runs with different flags): {shown}"
            + (" ..." if len(worse) > 6 else "")
        )
    return notes


# --------------------------------------------------------------------------- #
# Numbers and tables
# --------------------------------------------------------------------------- #


def mean(values: Iterable[float | None]) -> float | None:
    """Mean of the values that are not None; None if there are none."""
    vals = [v for v in values if v is not None]
    return sum(vals) / len(vals) if vals else None


def fmt(value: float | None, digits: int = 3) -> str:
    """A number for a table; '–' for None."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{value:.{digits}f}"


def fmt_time(seconds: float | None) -> str:
    """Seconds with three significant figures (0.0123, 1.23, 123)."""
    if seconds is None:
        return "–"
    if seconds == 0:
        return "0"
    digits = max(0, 2 - int(math.floor(math.log10(abs(seconds)))))
    return f"{seconds:.{digits}f}"


def yes_no(flag: bool | None) -> str:
    return "–" if flag is None else ("yes" if flag else "NO")


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[TableCell]]) -> str:
    """A padded GitHub-markdown table (readable as plain text too); numbers right-aligned."""
    cells = [[("–" if c is None else str(c)) for c in row] for row in rows]
    widths = [max([len(h)] + [len(r[i]) for r in cells]) for i, h in enumerate(headers)]
    numeric = [all(_looks_numeric(r[i]) for r in cells) and bool(cells) for i in range(len(headers))]

    def line(values: Sequence[str]) -> str:
        parts = [v.rjust(w) if num else v.ljust(w) for v, w, num in zip(values, widths, numeric)]
        return "| " + " | ".join(parts) + " |"

    rule = "|" + "|".join(("-" * (w + 1) + ":") if num else ("-" * (w + 2)) for w, num in zip(widths, numeric)) + "|"
    return "\n".join([line(list(headers)), rule] + [line(r) for r in cells])


def _looks_numeric(text: str) -> bool:
    return bool(re.fullmatch(r"[–\-+]?[\d.,/x×%]*\d[\d.,/x×%]*|–", text.strip()))


# --------------------------------------------------------------------------- #
# Progress and messages
# --------------------------------------------------------------------------- #


def exception_line(exc: BaseException) -> str:
    """The last line of an exception's report: what a record keeps of a crash."""
    import traceback

    return traceback.format_exception_only(type(exc), exc)[-1].strip()


def report_exception(exc: BaseException) -> str:
    """Print the traceback of the exception being handled on stderr; its last line."""
    import traceback

    traceback.print_exc(file=sys.stderr)
    return exception_line(exc)


def warn(message: str, stream: TextIO | None = None) -> None:
    print(f"note: {message}", file=stream or sys.stderr, flush=True)


class Progress:
    """Plain-text progress on stderr: ``[12/150] warehouse 1000 scen 7 ... done 1.2 s``."""

    def __init__(self, total: int, stream: TextIO | None = None) -> None:
        self.total = total
        self.count = 0
        self.stream = stream or sys.stderr
        self.started = time.perf_counter()

    def start(self, label: str) -> None:
        self.count += 1
        width = len(str(self.total))
        print(f"[{self.count:>{width}}/{self.total}] {label} ...", end="", file=self.stream, flush=True)

    def done(self, note: str) -> None:
        elapsed = time.perf_counter() - self.started
        eta = elapsed / self.count * (self.total - self.count) if self.count else 0.0
        print(f" {note}  (elapsed {elapsed:.0f} s, eta {eta:.0f} s)", file=self.stream, flush=True)


# --------------------------------------------------------------------------- #
# Files
# --------------------------------------------------------------------------- #


def git_revision(repo: Path = REPO_ROOT) -> str:
    """HEAD's commit, with '+dirty' when tracked files differ; 'unknown' without git."""
    try:
        head = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def run_meta(argv: Sequence[str]) -> dict[str, Any]:
    """Where and when a benchmark ran, for the JSON and markdown headers."""
    return {
        "date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
        "argv": list(argv),
        "git": git_revision(),
        "python": platform.python_version(),
        "machine": f"{platform.machine()}, {_cpu_count()} cpus, {platform.system()}",
    }


def _cpu_count() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def write_json(path: Path, payload: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=1, sort_keys=False) + "\n")


def write_text(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text if text.endswith("\n") else text + "\n")


# --------------------------------------------------------------------------- #
# Plots
# --------------------------------------------------------------------------- #


@dataclass(frozen=True)
class BarPanel:
    """Grouped bars: one group per benchmark row, one bar per series.

    ``series`` maps a legend label to one value per group (None: no bar, 'n/a'
    is written instead). ``targets`` gives one marker per group (None: none).
    """

    title: str
    ylabel: str
    groups: Sequence[str]
    series: Mapping[str, Sequence[float | None]]
    targets: Sequence[float | None] = ()
    target_label: str = "target"
    log: bool = False


@dataclass(frozen=True)
class LinePanel:
    """Lines over a shared x axis, e.g. a cumulative count over time.

    ``series`` maps a legend label to (xs, ys); the labels in ``dashed`` are
    drawn as thin dashed lines (reference figures rather than measurements).
    """

    title: str
    xlabel: str
    ylabel: str
    series: Mapping[str, tuple[Sequence[float], Sequence[float]]]
    dashed: Sequence[str] = ()


def write_png(path: Path, panels: Sequence[BarPanel | LinePanel], title: str = "") -> None:
    """Stack the panels in one PNG (matplotlib's Agg backend, no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(panels), 1, figsize=(13, 4.2 * len(panels)), squeeze=False)
    colors = _series_colors(panels, plt.rcParams["axes.prop_cycle"].by_key()["color"])
    for ax, panel in zip(axes[:, 0], panels):
        if isinstance(panel, LinePanel):
            _draw_lines(ax, panel, colors)
        else:
            _draw_bars(ax, panel, colors)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _series_colors(panels: Sequence[BarPanel | LinePanel], palette: Sequence[str]) -> dict[str, str]:
    """One colour per series label, the same in every panel."""
    labels = list(dict.fromkeys(label for p in panels for label in p.series))
    return {label: palette[i % len(palette)] for i, label in enumerate(labels)}


def _draw_bars(ax: Any, panel: BarPanel, colors: Mapping[str, str]) -> None:
    n_series = max(len(panel.series), 1)
    width = 0.8 / n_series
    for i, (label, values) in enumerate(panel.series.items()):
        xs = [g + (i - (n_series - 1) / 2) * width for g in range(len(panel.groups))]
        heights = [v if v is not None else math.nan for v in values]
        ax.bar(xs, heights, width * 0.95, label=label, color=colors.get(label))
        for x, v in zip(xs, values):
            if v is None:
                ax.text(x, 0.02, "n/a", rotation=90, ha="center", va="bottom",
                        fontsize=7, transform=ax.get_xaxis_transform())
    _draw_targets(ax, panel)
    ax.set_xticks(range(len(panel.groups)))
    ax.set_xticklabels(panel.groups)
    ax.set_ylabel(panel.ylabel)
    ax.set_title(panel.title)
    if panel.log:
        ax.set_yscale("log")
    ax.grid(axis="y", alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def _draw_targets(ax: Any, panel: BarPanel) -> None:
    marked = [(g, t) for g, t in enumerate(panel.targets) if t is not None]
    if not marked:
        return
    for g, t in marked:
        ax.hlines(t, g - 0.45, g + 0.45, colors="red", linestyles="--", linewidth=1.2)
    ax.plot([g for g, _ in marked], [t for _, t in marked], "rv", markersize=7, label=panel.target_label)


def _draw_lines(ax: Any, panel: LinePanel, colors: Mapping[str, str]) -> None:
    for label, (xs, ys) in panel.series.items():
        dashed = label in panel.dashed
        ax.plot(xs, ys, label=label, color=colors.get(label),
                linestyle="--" if dashed else "-", linewidth=1.0 if dashed else 1.8)
    ax.set_xlabel(panel.xlabel)
    ax.set_ylabel(panel.ylabel)
    ax.set_title(panel.title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def pick(names: str | None, items: Sequence[Any], name_of: Any, what: str) -> list[Any]:
    """The items named in a comma-separated list (all when none), in its order."""
    if not names:
        return list(items)
    wanted = [n.strip() for n in names.split(",") if n.strip()]
    known = {name_of(i): i for i in items}
    unknown = [n for n in wanted if n not in known]
    if unknown:
        raise SystemExit(f"unknown {what} {unknown}; choose from {list(known)}")
    return [known[n] for n in wanted]


def report_written(written: Sequence[Path], summary: str, records: Sequence[Any], details: Path,
                   what: str = "run") -> int:
    """Name the files written and the summary line; warn about every record
    whose status is not "ok". The benchmark's exit status: 1 if any."""
    for p in written:
        print(f"wrote {p}")
    print(summary, flush=True)
    bad = [r for r in records if r.status != "ok"]
    if bad:
        warn(f"{len(bad)} {what}(s) unsafe or failed: see {details}")
    return 1 if bad else 0
