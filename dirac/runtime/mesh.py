"""Per-process network namespaces on one bridge, for faults that must cut
traffic between chosen processes (one namespace cannot: every process
there shares lo, and a multicast datagram on lo is one packet for all).

A hub namespace holds bridge ``br0`` (multicast snooping off: every
datagram floods to every port); each process gets its own namespace with
one veth (``eth0``, 10.77.x.y/16) whose peer ``p<i>`` is a bridge port, and
the multicast route on it. LCM runs with ttl=1, so a datagram crosses the
bridge and nothing else (the hub has no uplink). Faults are nftables rules
in the hub's bridge family forward hook: loss per delivered copy
(``numgen``), a partition as drops between two sets of ports. Everything
is deleted at the end, even on an error.
"""

from __future__ import annotations

from .netns import NetnsError, can_isolate, run

UDPM_TTL1 = "udpm://239.255.76.67:7667?ttl=1"
TABLE = "dirac"


class Mesh:
    def __init__(self, tag: str, names: list[str]) -> None:
        self.hub = f"{tag}-hub"
        self.index = {name: i for i, name in enumerate(names)}
        self.ns = {name: f"{tag}-{i}" for i, name in enumerate(names)}
        self.made: list[str] = []
        self.loss, self.cut = 0.0, (set(), set())

    def prefix(self, name: str) -> list[str]:
        return ["ip", "netns", "exec", self.ns[name]]

    def port(self, name: str) -> str:
        return f"p{self.index[name]}"

    def __enter__(self) -> "Mesh":
        why = can_isolate()
        if why:
            raise NetnsError(f"--isolate: {why}")
        try:
            self._add(self.hub)
            run(["ip", "-n", self.hub, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0"])
            run(["ip", "-n", self.hub, "link", "set", "br0", "up"])
            for name, ns in self.ns.items():
                self._join(name, ns)
            self._rules()
        except Exception:
            self.delete()
            raise
        return self

    def _add(self, ns: str) -> None:
        run(["ip", "netns", "add", ns])
        self.made.append(ns)

    def _join(self, name: str, ns: str) -> None:
        i, port = self.index[name], self.port(name)
        self._add(ns)
        run(["ip", "-n", self.hub, "link", "add", port, "type", "veth", "peer", "name", "eth0", "netns", ns])
        run(["ip", "-n", self.hub, "link", "set", port, "master", "br0", "up"])
        for cmd in (["addr", "add", f"10.77.{i // 250}.{i % 250 + 1}/16", "dev", "eth0"],
                    ["link", "set", "eth0", "up"], ["link", "set", "lo", "up"],
                    ["route", "add", "224.0.0.0/4", "dev", "eth0"]):
            run(["ip", "-n", ns, *cmd])

    def __exit__(self, *exc) -> None:
        self.delete()

    def delete(self) -> None:
        for ns in reversed(self.made):
            run(["ip", "netns", "delete", ns], check=False)
        self.made = []

    # ----------------------------------------------------------- faults
    def set_loss(self, percent: float) -> None:
        self.loss = percent
        self._rules()

    def clear_loss(self) -> None:
        self.set_loss(0.0)

    def partition(self, side: set[str], others: set[str]) -> None:
        """Cut every datagram between the ports of ``side`` and ``others``."""
        self.cut = ({self.port(n) for n in side}, {self.port(n) for n in others})
        self._rules()

    def heal(self) -> int:
        """End the partition; returns how many datagrams it dropped."""
        dropped = self.cut_count()
        self.cut = (set(), set())
        self._rules()
        return dropped

    def cut_count(self) -> int:
        out = run(["ip", "netns", "exec", self.hub, "nft", "list", "table", "bridge", TABLE]).stdout
        return sum(int(w) for line in out.splitlines() if "iifname" in line
                   for k, w in zip(line.split(), line.split()[1:]) if k == "packets")

    def _rules(self) -> None:
        a, b = self.cut
        lines = [f"table bridge {TABLE}", f"delete table bridge {TABLE}", f"table bridge {TABLE} {{",
                 " chain cut {", "  type filter hook forward priority 0; policy accept;"]
        if a and b:
            lines += [f"  iifname {{ {', '.join(sorted(a))} }} oifname {{ {', '.join(sorted(b))} }} counter drop",
                      f"  iifname {{ {', '.join(sorted(b))} }} oifname {{ {', '.join(sorted(a))} }} counter drop"]
        if self.loss > 0:
            lines.append(f"  numgen random mod 100 < {int(round(self.loss))} drop")
        lines += [" }", "}", ""]
        run(["ip", "netns", "exec", self.hub, "nft", "-f", "-"], input="\n".join(lines))


def check_mesh_size(n: int) -> None:
    if n > 2000:
        raise NetnsError("the mesh gives each process a namespace: at most 2000")
