"""A robot's stable storage: one pickle per ``Persist`` key in its state
directory, written atomically (temp file, fsync, rename), so a kill -9 at
any moment leaves either the old value or the new one."""

from __future__ import annotations

import os
import pickle
from pathlib import Path
from urllib.parse import quote, unquote

SUFFIX = ".pkl"


class StateDir:
    def __init__(self, path: str | Path, fsync: bool = True) -> None:
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        self.fsync = fsync
        self.writes = 0

    def _file(self, key: str) -> Path:
        return self.path / (quote(key, safe="") + SUFFIX)

    def write(self, key: str, value: object) -> None:
        target = self._file(key)
        tmp = target.with_name(target.name + ".tmp")
        with open(tmp, "wb") as f:
            pickle.dump(value, f, protocol=pickle.HIGHEST_PROTOCOL)
            if self.fsync:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, target)
        self.writes += 1

    def load(self) -> dict[str, object]:
        """Every key's latest value; a file that does not unpickle is skipped (never half-written)."""
        out: dict[str, object] = {}
        for f in sorted(self.path.glob("*" + SUFFIX)):
            try:
                with open(f, "rb") as fh:
                    out[unquote(f.name[: -len(SUFFIX)])] = pickle.load(fh)
            except Exception:
                continue
        return out

    def bump(self, name: str = "incarnation") -> int:
        """A counter kept beside the state (how many times this robot started before)."""
        f = self.path / name
        n = int(f.read_text()) + 1 if f.exists() else 0
        tmp = f.with_name(name + ".tmp")
        tmp.write_text(str(n))
        os.replace(tmp, f)
        return n


def dump(path: str | Path, value: object) -> None:
    """An atomic pickle of ``value`` (a process's end-of-run report)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        pickle.dump(value, f, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, path)
