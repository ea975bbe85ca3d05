"""A robot's stable storage: one file of two slots per ``Persist`` key in its
state directory, so a kill -9 (or a power cut) at any moment leaves either
the old value or the new one.

A write goes to the slot the last one did not use, as one ``pwrite`` of a
record (sequence number, length, CRC-32, pickle), then ``fdatasync``; a
read takes the valid record with the higher sequence number, and a torn
record fails its CRC. The file keeps its size, so the sync flushes one data
block and no metadata: a round's persists on a shared disk (a launch of 100
robots on one machine) no longer queue behind each other's journal commits,
as the temp file, fsync and rename per write they replace did (open and
rename: a sixth of a plain robot's CPU at 100 robot processes). A record
that outgrows its slot rewrites the file with larger ones, atomically (temp
file, fsync, rename, as before).
"""

from __future__ import annotations

import os
import pickle
import struct
import zlib
from pathlib import Path
from urllib.parse import quote, unquote

SUFFIX = ".slots"
MAGIC = b"DSL1"
HEAD = struct.Struct("<4sQII")  # magic, sequence, payload length, CRC-32 of the payload
MIN_SLOT = 4096


class StateDir:
    def __init__(self, path: str | Path, fsync: bool = True) -> None:
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        self.fsync = fsync
        self.writes = 0
        self._open: dict[str, tuple[int, int, int]] = {}  # key -> (fd, slot size, last sequence)

    def _file(self, key: str) -> Path:
        return self.path / (quote(key, safe="") + SUFFIX)

    def write(self, key: str, value: object) -> None:
        payload = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
        fd, slot, seq = self._open.get(key) or self._reopen(key)
        seq += 1
        rec = HEAD.pack(MAGIC, seq, len(payload), zlib.crc32(payload)) + payload
        if len(rec) > slot:
            self._grow(key, fd, rec, seq)
        else:
            os.pwrite(fd, rec, (seq & 1) * slot)
            if self.fsync:
                os.fdatasync(fd)
            self._open[key] = (fd, slot, seq)
        self.writes += 1

    def _reopen(self, key: str) -> tuple[int, int, int]:
        """The key's file, opened once (a new key: made with empty slots)."""
        target = self._file(key)
        if not target.exists():
            self._replace(target, bytes(2 * MIN_SLOT))
        fd = os.open(target, os.O_RDWR)
        size = os.fstat(fd).st_size
        got = records(os.pread(fd, size, 0))
        entry = (fd, size // 2, got[0][0] if got else 0)
        self._open[key] = entry
        return entry

    def _grow(self, key: str, fd: int, rec: bytes, seq: int) -> None:
        """Slots too small for ``rec``: a new file, the record in its slot."""
        os.close(fd)
        slot = max(MIN_SLOT, 1 << (2 * len(rec) - 1).bit_length())
        body = bytearray(2 * slot)
        body[(seq & 1) * slot:(seq & 1) * slot + len(rec)] = rec
        target = self._file(key)
        self._replace(target, bytes(body))
        self._open[key] = (os.open(target, os.O_RDWR), slot, seq)

    def _replace(self, target: Path, body: bytes) -> None:
        replace_atomically(target, body, self.fsync)
        if self.fsync:  # the rename itself, past a power cut
            dfd = os.open(self.path, os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)

    def load(self) -> dict[str, object]:
        """Every key's latest value; a file with no valid record is skipped."""
        out: dict[str, object] = {}
        for f in sorted(self.path.glob("*" + SUFFIX)):
            for _, value in candidates(f.read_bytes()):
                out[unquote(f.name[: -len(SUFFIX)])] = value
                break
        return out

    def bump(self, name: str = "incarnation") -> int:
        """A counter kept beside the state (how many times this robot started before)."""
        f = self.path / name
        n = int(f.read_text()) + 1 if f.exists() else 0
        replace_atomically(f, str(n).encode(), fsync=False)
        return n

    def close(self) -> None:
        for fd, _, _ in self._open.values():
            os.close(fd)
        self._open.clear()


def records(body: bytes) -> list[tuple[int, bytes]]:
    """The file's intact records, (sequence, payload), newest first."""
    slot, out = len(body) // 2, []
    for at in (0, slot):
        if at + HEAD.size > len(body):
            continue
        magic, seq, n, crc = HEAD.unpack_from(body, at)
        payload = body[at + HEAD.size: at + HEAD.size + n]
        if magic == MAGIC and HEAD.size + n <= slot and len(payload) == n and zlib.crc32(payload) == crc:
            out.append((seq, payload))
    return sorted(out, reverse=True)


def candidates(body: bytes):
    """(sequence, value) of each record that unpickles, newest first."""
    for seq, payload in records(body):
        try:
            yield seq, pickle.loads(payload)
        except Exception:
            continue


def replace_atomically(path: Path, body: bytes, fsync: bool) -> None:
    """``path`` holds ``body`` or what it held before, never part of it (temp file, rename)."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(body)
        if fsync:
            f.flush()
            os.fsync(f.fileno())
    os.replace(tmp, path)


def dump(path: str | Path, value: object) -> None:
    """An atomic pickle of ``value`` (a process's end-of-run report)."""
    replace_atomically(Path(path), pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL), fsync=False)
