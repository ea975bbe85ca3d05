"""One clock for every process of a run: milliseconds since a shared epoch
on CLOCK_MONOTONIC (system-wide on Linux, so processes agree; network
namespaces do not change it), and the start barrier that fixes the epoch."""

from __future__ import annotations

import os
import time
from pathlib import Path

GO_FILE = "go"
READY_DIR = "ready"


class Clock:
    def __init__(self, epoch: float | None = None) -> None:
        self.epoch = time.monotonic() if epoch is None else epoch

    def now(self) -> float:
        return (time.monotonic() - self.epoch) * 1000.0


def mark_ready(run_dir: Path, name: str) -> None:
    d = run_dir / READY_DIR
    d.mkdir(parents=True, exist_ok=True)
    (d / name).touch()


def ready_count(run_dir: Path) -> int:
    d = run_dir / READY_DIR
    return len(list(d.iterdir())) if d.is_dir() else 0


def write_go(run_dir: Path, epoch: float) -> None:
    tmp = run_dir / (GO_FILE + ".tmp")
    tmp.write_text(repr(epoch))
    os.replace(tmp, run_dir / GO_FILE)


def wait_go(run_dir: Path, timeout_s: float, stopping=lambda: False) -> float:
    """The run's epoch, once the launcher has written it (bounded); sleeps
    until the epoch itself so every process starts its machine together."""
    path, end = run_dir / GO_FILE, time.monotonic() + timeout_s
    while not path.exists():
        if time.monotonic() > end or stopping():
            raise TimeoutError(f"no start signal ({path}) within {timeout_s:.0f} s")
        time.sleep(0.01)
    epoch = float(path.read_text())
    delay = epoch - time.monotonic()
    if delay > 0:
        time.sleep(delay)
    return epoch
