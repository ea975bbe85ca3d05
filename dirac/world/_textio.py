"""Line splitting and token parsing shared by the map/scenario/problem readers."""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

from dirac.world.errors import MapFormatError

_INT = re.compile(r"-?[0-9]+")  # ASCII digits only: int() would take ' 3', '3_0', '٣'


def read_text(path: str | os.PathLike[str]) -> str:
    # Decode bytes ourselves: read_text() would turn a stray '\r' into a line
    # break, and a bad byte becomes U+FFFD that the parser then reports.
    return Path(path).read_bytes().decode("utf-8", errors="replace")


def split_lines(text: str) -> list[str]:
    """Lines of ``text``; tolerates one trailing newline and CRLF endings."""
    lines = text.split("\n")
    if lines[-1] == "":
        lines.pop()
    return [line[:-1] if line.endswith("\r") else line for line in lines]


def parse_int(token: str, what: str, path: str, line: int) -> int:
    if not _INT.fullmatch(token):
        raise MapFormatError(path, line, f"{what} is not an integer: {token!r}")
    return int(token)


def parse_positive(token: str, what: str, path: str, line: int) -> int:
    value = parse_int(token, what, path, line)
    if value < 1:
        raise MapFormatError(path, line, f"{what} must be positive, got {value}")
    return value


def parse_length(token: str, what: str, path: str, line: int) -> float:
    """A finite, non-negative decimal number."""
    try:
        value = float(token)
    except ValueError:
        value = math.nan
    # float() also takes ' 1', '1_0', 'inf', 'nan': none belongs in these files.
    if token != token.strip() or "_" in token or not math.isfinite(value) or value < 0:
        raise MapFormatError(path, line, f"{what} is not a non-negative number: {token!r}")
    return value
