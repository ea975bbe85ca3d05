"""Fault injection for the robot emulators: a plan of ``kind:N`` rules,
each firing once (bounded by construction).

* ``drop-rx:N`` -- the Nth command frame received is lost;
* ``drop-tx:N`` -- the Nth outcome frame (done/failed) is lost;
* ``dup-rx:N`` -- the Nth command frame arrives twice;
* ``dup-tx:N`` -- the Nth outcome frame is sent twice;
* ``refuse:N`` -- the Nth move (to another cell) is refused;
* ``stall:N`` -- the Nth move is accepted and never finishes (heartbeat goes on);
* ``die:N`` -- at the Nth move the robot goes silent for good.

Waits (a command to the robot's own cell) are not moves: N counts real moves.
"""

from __future__ import annotations

from dataclasses import dataclass, field

KINDS = ("drop-rx", "drop-tx", "dup-rx", "dup-tx", "refuse", "stall", "die")


@dataclass
class FaultPlan:
    rules: dict[str, set[int]] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    fired: list[str] = field(default_factory=list)

    @classmethod
    def parse(cls, specs: list[str] | tuple[str, ...] = ()) -> "FaultPlan":
        plan = cls()
        for s in specs:
            kind, _, n = s.partition(":")
            if kind not in KINDS or not n.isdigit() or int(n) < 1:
                raise ValueError(f"bad fault {s!r}: KIND:N with KIND one of {', '.join(KINDS)} and N >= 1")
            plan.rules.setdefault(kind, set()).add(int(n))
        return plan

    def hit(self, counter: str, kinds: tuple[str, ...]) -> str | None:
        """Count one event on ``counter``; the kind of rule that fires now, if any."""
        n = self.counts[counter] = self.counts.get(counter, 0) + 1
        for k in kinds:
            if n in self.rules.get(k, ()):
                self.fired.append(f"{k}:{n}")
                return k
        return None
