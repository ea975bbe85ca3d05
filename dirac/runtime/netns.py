"""Private network namespaces for a run: multicast never leaves them.

``Namespace``: one namespace with lo up, multicast on and 224.0.0.0/4
routed to lo (every process of the run inside it), plus nftables rules in
it (loss on the input hook). Created on enter, deleted on exit, even on
an error or Ctrl-C; every ``ip``/``nft`` call is bounded in time.
"""

from __future__ import annotations

import os
import shutil
import subprocess

LCM_PORT = 7667
TABLE = "dirac"


class NetnsError(OSError):
    pass


def can_isolate() -> str | None:
    """None when namespaces can be made here, else why not."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    if shutil.which("ip") is None:
        return "no 'ip' command (iproute2)"
    return None


def run(cmd: list[str], input: str | None = None, check: bool = True) -> subprocess.CompletedProcess:
    r = subprocess.run(cmd, input=input, capture_output=True, text=True, timeout=20)
    if check and r.returncode != 0:
        raise NetnsError(f"{' '.join(cmd)}: {r.stderr.strip() or r.returncode}")
    return r


class Namespace:
    def __init__(self, name: str) -> None:
        self.name = name
        self.created = False

    def prefix(self) -> list[str]:
        return ["ip", "netns", "exec", self.name]

    def __enter__(self) -> "Namespace":
        why = can_isolate()
        if why:
            raise NetnsError(f"--isolate: {why}")
        run(["ip", "netns", "add", self.name])
        self.created = True
        try:
            run(["ip", "-n", self.name, "link", "set", "lo", "up"])
            run(["ip", "-n", self.name, "link", "set", "lo", "multicast", "on"])
            run(["ip", "-n", self.name, "route", "add", "224.0.0.0/4", "dev", "lo"])
        except Exception:
            self.delete()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.delete()

    def delete(self) -> None:
        if self.created:
            run(["ip", "netns", "delete", self.name], check=False)
            self.created = False

    # ----------------------------------------------------------- nftables
    def nft(self, script: str) -> None:
        if shutil.which("nft") is None:
            raise NetnsError("no 'nft' command (nftables): make deps")
        run(self.prefix() + ["nft", "-f", "-"], input=script)

    def set_loss(self, percent: float, ports: tuple[int, int] = (LCM_PORT, LCM_PORT)) -> None:
        self.nft(loss_script(percent, ports))

    def clear_loss(self) -> None:
        self.nft(f"table inet {TABLE}\ndelete table inet {TABLE}\n")


def loss_script(percent: float, ports: tuple[int, int] = (LCM_PORT, LCM_PORT)) -> str:
    """nftables: drop ``percent`` % of LCM datagrams as they arrive, on the
    ports ``lo..hi`` the run's channels use (``Launch._loss_ports``; input
    hook: a drop on output would fail sendto with EPERM instead)."""
    lo, hi = ports
    if not 0 < lo <= hi <= 65535:
        raise ValueError(f"not a UDP port range: {lo}-{hi}")
    return (f"table inet {TABLE}\ndelete table inet {TABLE}\n"
            f"table inet {TABLE} {{\n chain loss {{\n  type filter hook input priority 0; policy accept;\n"
            f"  udp dport {lo}-{hi} numgen random mod 100 < {int(round(percent))} drop\n"
            f" }}\n}}\n")
