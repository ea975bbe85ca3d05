"""A launch's robot links: which robot drives which HAL (``--hal-mix
sim:20,can:5,mavlink:5``, or the scenario's ``hals`` list), and the
emulator process each CAN or MAVLink robot needs.

Robots take their links in id order, in the order the mix names them
(sim:2,can:1 -> robots 0, 1 sim, robot 2 CAN), or by id (1=can,4=mavlink:
the others sim). CAN robots share one
python-can ``udp_multicast`` bus, which exists only inside the run's private
namespace (``--isolate``); each MAVLink robot has its own UDP port on
127.0.0.1 and the run's signing key (a fresh 32-byte key in
``RUN_DIR/mavlink.key``).
"""

from __future__ import annotations

import json
import os
import socket
from collections import Counter
from pathlib import Path

KINDS = ("sim", "can", "mavlink")
CAN_BUS = "udp_multicast:239.74.163.2"


def parse_hal_mix(text: str, robots: int) -> list[str]:
    """``sim:20,can:5,mavlink:5`` (counts, in id order) or ``3=can,7=mavlink``
    (chosen robots; the others sim) -> each robot's link."""
    if "=" in text:
        return _hal_map(text, robots)
    kinds: list[str] = []
    for part in text.split(","):
        kind, _, n = part.strip().partition(":")
        if kind not in KINDS or not n.isdigit():
            raise ValueError(f"--hal-mix {text!r}: KIND:N,... with KIND one of {', '.join(KINDS)}")
        kinds += [kind] * int(n)
    if len(kinds) != robots:
        raise ValueError(f"--hal-mix {text!r} names {len(kinds)} robots, the fleet has {robots}")
    return kinds


def _hal_map(text: str, robots: int) -> list[str]:
    kinds = ["sim"] * robots
    for part in text.split(","):
        r, _, kind = part.strip().partition("=")
        if not r.isdigit() or kind not in KINDS or int(r) >= robots:
            raise ValueError(f"--hal-mix {text!r}: ROBOT=KIND,... with ROBOT < {robots} and KIND one of {', '.join(KINDS)}")
        kinds[int(r)] = kind
    return kinds


def parse_robot_faults(items: list[str]) -> dict[int, list[str]]:
    """``R:KIND:N`` items -> {robot: ["KIND:N", ...]}."""
    out: dict[int, list[str]] = {}
    for it in items:
        r, _, rule = it.partition(":")
        if not r.isdigit() or not rule:
            raise ValueError(f"--robot-fault {it!r}: ROBOT:KIND:N (e.g. 3:stall:2)")
        out.setdefault(int(r), []).append(rule)
    return out


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class HalLinks:
    def __init__(self, kinds: list[str], run_dir: Path, isolate: bool,
                 faults: dict[int, list[str]] | None = None) -> None:
        self.kinds, self.run_dir = kinds, run_dir
        self.faults = faults or {}
        bad = [r for r in self.faults if r >= len(kinds) or kinds[r] == "sim"]
        if bad:
            raise ValueError(f"--robot-fault: robots {bad} have no emulator (they are sim robots)")
        if "can" in kinds and not isolate:
            raise ValueError("CAN robots run on python-can udp_multicast, only inside a private namespace: add --isolate")
        self.ports = {r: free_udp_port() for r, k in enumerate(kinds) if k == "mavlink"}
        self.key_file = run_dir / "mavlink.key"
        if self.ports and not self.key_file.exists():
            self.key_file.write_bytes(os.urandom(32))
            self.key_file.chmod(0o600)

    def robots(self) -> list[int]:
        """Robots with an emulator."""
        return [r for r, k in enumerate(self.kinds) if k != "sim"]

    def agent_args(self, r: int) -> list[str]:
        k = self.kind(r)
        if k == "can":
            return ["--hal", CAN_BUS]
        if k == "mavlink":
            return ["--hal", f"mavlink:udpout:127.0.0.1:{self.ports[r]}"]
        return []

    def emulator_args(self, r: int) -> list[str]:
        k = self.kind(r)
        link = ["--can", CAN_BUS] if k == "can" else ["--mavlink", f"udpin:127.0.0.1:{self.ports[r]}",
                                                      "--key-file", str(self.key_file)]
        return ["--id", str(r), *link, *(a for f in self.faults.get(r, ()) for a in ("--fault", f))]

    def kind(self, r: int) -> str:
        return self.kinds[r] if r < len(self.kinds) else "sim"

    def env(self) -> dict:
        return {"DIRAC_MAVLINK_KEY_FILE": str(self.key_file)} if self.ports else {}

    def reports(self) -> dict[str, dict | None]:
        """Each emulator's report (RUN_DIR/emulator-N.json; None: it wrote none)."""
        out = {}
        for r in self.robots():
            try:
                out[str(r)] = json.loads((self.run_dir / f"emulator-{r}.json").read_text())
            except (OSError, ValueError):
                out[str(r)] = None
        return out

    def summary(self) -> dict:
        """Counts for the run's summary (the full reports: :meth:`reports`)."""
        emus = {}
        for r, rep in self.reports().items():
            if rep is None:
                emus[r] = None
                continue
            e = {"commands": len(rep["executed"]), **{k: rep[k] for k in ("repeats", "dropped", "refused")}}
            e.update({k: rep[k] for k in ("fired", "dead", "stalled", "signing") if rep.get(k)})
            emus[r] = e
        return {"links": dict(sorted(Counter(self.kinds).items())), "emulators": emus}
