"""Errors raised by the map, scenario and problem file readers."""

from __future__ import annotations

import os


class MapFormatError(ValueError):
    """A malformed input file: names the file, the 1-based line and the fault.

    ``line`` is None when the problem belongs to the whole file (it is empty,
    or it holds fewer entries than asked for).
    """

    def __init__(self, path: str | os.PathLike[str], line: int | None, reason: str) -> None:
        # Pass every field to ValueError so the error pickles (multiprocessing).
        super().__init__(os.fspath(path), line, reason)
        self.path = os.fspath(path)
        self.line = line
        self.reason = reason

    def __str__(self) -> str:
        if self.line is None:
            return f"{self.path}: {self.reason}"
        return f"{self.path}:{self.line}: {self.reason}"
