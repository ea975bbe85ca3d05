"""The processes a launch starts: each in its own process group, stopped
and killed only by the pid/pgid it started (never by name)."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class Proc:
    name: str
    cmd: list[str]
    log: Path
    env: dict | None = None
    popen: subprocess.Popen | None = None
    starts: int = 0
    history: list[str] = field(default_factory=list)

    def start(self) -> None:
        self.log.parent.mkdir(parents=True, exist_ok=True)
        with open(self.log, "ab") as out:
            self.popen = subprocess.Popen(self.cmd, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                          start_new_session=True, env=self.env)
        self.starts += 1

    @property
    def pid(self) -> int | None:
        return self.popen.pid if self.popen is not None else None

    def alive(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    def signal(self, sig: int) -> None:
        """To its process group (its session: it and whatever it spawned)."""
        if self.alive():
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                pass

    def kill9(self) -> None:
        self.signal(signal.SIGKILL)
        if self.popen is not None:
            try:
                self.popen.wait(timeout=5)
            except subprocess.TimeoutExpired:
                pass


def stop_all(procs: list[Proc], grace_s: float = 5.0) -> None:
    """SIGTERM, wait up to ``grace_s`` for them to write their reports, then SIGKILL."""
    for p in procs:
        p.signal(signal.SIGTERM)
    end = time.monotonic() + grace_s
    for p in procs:
        if p.popen is None:
            continue
        try:
            p.popen.wait(timeout=max(0.05, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
    for p in procs:
        if p.alive():
            p.kill9()


class TermGuard:
    """SIGTERM raised as KeyboardInterrupt in the launch that holds it, so its
    ``finally`` stops what it started and deletes its namespace (SIGTERM's
    default action ends the launcher at once and orphans its processes, each
    in its own session). A SIGTERM during that cleanup waits for it: raised
    when the guard is left. Only the main thread can set a handler: elsewhere
    the guard does nothing."""

    def __init__(self) -> None:
        self.cleaning = False
        self.pending = False
        self._old = None

    def __enter__(self) -> "TermGuard":
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGTERM, self._on_term)
        return self

    def _on_term(self, signum, frame) -> None:
        if self.cleaning:
            self.pending = True
            return
        self.cleaning = True
        raise KeyboardInterrupt(f"signal {signum}")

    def __exit__(self, *exc) -> None:
        if self._old is not None:
            signal.signal(signal.SIGTERM, self._old)
        if self.pending and exc[0] is None:
            raise KeyboardInterrupt("SIGTERM during the launch's cleanup")
