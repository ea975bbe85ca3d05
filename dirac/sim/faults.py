"""The ``--faults SPEC`` language of ``dirac sim``, parsed into a :class:`FaultPlan`.

SPEC is comma-separated items (spaces around items are ignored); ``""`` or
``none`` means no faults.

Link items set the base :class:`~dirac.sim.network.LinkModel` (each key at
most once; unset keys keep the defaults)::

    loss=0.1          probability a delivery is dropped
    dup=0.02          probability a delivery arrives twice
    reorder=0.05      probability a delivery is delayed by up to reorder-ms more
    reorder-ms=20     the largest such extra delay, in ms
    delay=1-5         delivery delay range in ms (uniform); delay=2 is fixed

Event items, at simulator ticks::

    crash=robot7@100              robot 7's process dies
    crash-leader@200              the leader of the busiest zone dies
    crash-leader=zone2@200        zone 2's leader dies
    crash-super@400               the super-leader dies
    crash-random=3@100            3 robots picked by the simulator's seeded RNG die
    restart@600                   every crashed robot restarts
    restart=robot7@600            robot 7 restarts
    partition=zone4@300-500       the robots whose home zone is zone 4 when the
                                  window starts are cut off from everyone else
    partition=robot3+robot5@300-500   a named set of robots is cut off
    partition=leader=zone4@300-500    only zone 4's leader is cut off
    lossburst=0.5@100-200         loss is 0.5 in the window, then the base loss

How a tick is read: the robots' ticks are not in lockstep, so a fault
starts when the fleet's highest tick reaches ``at``. A window
(``@at-until``) ends when the fleet's highest tick reaches ``until`` or, if
the fleet stalls and that does not come, at a simulated-time fallback
deadline, so a window always ends. The simulator enforces both; this module
only parses and prints.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from .network import LinkModel

EVENT_KINDS = (
    "crash",
    "crash-leader",
    "crash-super",
    "crash-random",
    "restart",
    "partition",
    "lossburst",
)
LINK_KEYS = ("loss", "dup", "reorder", "reorder-ms", "delay")
_LINK_FIELDS = {"loss": "loss", "dup": "dup", "reorder": "reorder", "reorder-ms": "reorder_ms"}

# The form each kind is written in, quoted by the error messages.
_FORMS = {
    "loss": "loss=<probability>",
    "dup": "dup=<probability>",
    "reorder": "reorder=<probability>",
    "reorder-ms": "reorder-ms=<ms>",
    "delay": "delay=<ms> or delay=<min>-<max>",
    "crash": "crash=robot<N>@<tick>",
    "crash-leader": "crash-leader@<tick> or crash-leader=zone<N>@<tick>",
    "crash-super": "crash-super@<tick>",
    "crash-random": "crash-random=<count>@<tick>",
    "restart": "restart@<tick> or restart=robot<N>@<tick>",
    "partition": (
        "partition=zone<N>@<from>-<until>, partition=robot<N>[+robot<M>...]@<from>-<until>"
        " or partition=leader=zone<N>@<from>-<until>"
    ),
    "lossburst": "lossburst=<probability>@<from>-<until>",
}
_WINDOWED = {"partition", "lossburst"}

_NUM = r"(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_NUM_RE = re.compile(rf"^{_NUM}$")
_DELAY_RE = re.compile(rf"^({_NUM})(?:-({_NUM}))?$")
_TICKS_RE = re.compile(r"^(-?\d+)(?:-(-?\d+))?$")
_KEY_RE = re.compile(r"^([a-z][a-z-]*[a-z])(.*)$", re.DOTALL)
_ROBOT_RE = re.compile(r"^robot(\d+)$")
_ZONE_RE = re.compile(r"^zone(\d+)$")


class FaultSpecError(ValueError):
    """A malformed ``--faults`` SPEC: names the offending item and what is expected."""

    def __init__(self, item: str | None, reason: str) -> None:
        super().__init__(item, reason)  # every field, so the error pickles
        self.item = item
        self.reason = reason

    def __str__(self) -> str:
        if self.item is None:
            return f"faults: {self.reason}"
        return f"faults: {self.item!r}: {self.reason}"


def _num(x: float) -> str:
    """The shortest text that parses back to ``x`` (``2`` rather than ``2.0``)."""
    x = float(x)
    if x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


@dataclass(frozen=True)
class FaultEvent:
    """One scheduled fault; see the module docstring for each kind."""

    kind: str
    """"crash" | "crash-leader" | "crash-super" | "crash-random" | "restart" | "partition" | "lossburst"."""
    at: int
    """The tick it starts."""
    until: int | None
    """The tick it ends (partition, lossburst), else None."""
    target: str | None
    """"robot7" | "zone4" | "robot3+robot5" | "leader=zone4" | None."""
    value: float | None = None
    """crash-random's count, lossburst's loss probability, else None."""

    def sort_key(self) -> tuple:
        return (
            self.at,
            self.kind,
            "" if self.target is None else self.target,
            -1 if self.until is None else self.until,
            -1.0 if self.value is None else self.value,
        )

    def __str__(self) -> str:
        if self.target is not None:
            arg = f"={self.target}"
        elif self.value is not None:
            arg = f"={_num(self.value)}"
        else:
            arg = ""
        ticks = f"{self.at}" if self.until is None else f"{self.at}-{self.until}"
        return f"{self.kind}{arg}@{ticks}"


@dataclass(frozen=True)
class FaultPlan:
    """A base link model and the fault events, sorted by (at, kind, target)."""

    link: LinkModel = field(default_factory=LinkModel)
    events: tuple[FaultEvent, ...] = field(default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "events", tuple(sorted(self.events, key=FaultEvent.sort_key)))

    def __str__(self) -> str:
        """The canonical SPEC: ``parse_faults(str(plan)) == plan``."""
        items = []
        default = LinkModel()
        for key, name in _LINK_FIELDS.items():
            value = getattr(self.link, name)
            if value != getattr(default, name):
                items.append(f"{key}={_num(value)}")
        if self.link.delay_ms != default.delay_ms:
            lo, hi = self.link.delay_ms
            items.append(f"delay={_num(lo)}" if lo == hi else f"delay={_num(lo)}-{_num(hi)}")
        items.extend(str(e) for e in self.events)
        return ",".join(items) if items else "none"

    def check_fleet(self, n_robots: int, n_zones: int) -> None:
        """Every robot and zone an event names exists (robots 0..n_robots-1,
        zones 0..n_zones-1), and crash-random asks for no more robots than
        there are: a typo would otherwise give a run without the fault."""
        for e in self.events:
            item = str(e)
            if e.kind == "crash-random" and e.value is not None and e.value > n_robots:
                raise FaultSpecError(item, f"{int(e.value)} robots to crash, the fleet has {n_robots}")
            for name in _named(e.target):
                kind, limit = ("robot", n_robots) if name.startswith("robot") else ("zone", n_zones)
                if int(name.removeprefix(kind)) >= limit:
                    last = f"{kind}0..{kind}{limit - 1}" if limit else f"no {kind}s"
                    raise FaultSpecError(item, f"no {name} in this fleet ({last})")


def _named(target: str | None) -> list[str]:
    """The robots and zones a target names: "robot3+robot5", "zone4", "leader=zone4"."""
    return [] if target is None else target.removeprefix("leader=").split("+")


def parse_faults(spec: str) -> FaultPlan:
    """Parse a ``--faults`` SPEC (see the module docstring); raises FaultSpecError."""
    text = spec.strip()
    if text in ("", "none"):
        return FaultPlan()
    link: dict[str, object] = {}
    events: list[FaultEvent] = []
    seen: set[FaultEvent] = set()
    for raw in text.split(","):
        item = raw.strip()
        if not item:
            raise FaultSpecError(spec, "empty item (a stray comma?)")
        if item == "none":
            raise FaultSpecError(item, "'none' cannot be combined with other items")
        m = _KEY_RE.match(item)
        key = m.group(1) if m else None
        if key in LINK_KEYS:
            if key in link:
                raise FaultSpecError(item, f"duplicate link key {key!r}")
            link[key] = _parse_link(item, key, m.group(2))
        elif key in EVENT_KINDS:
            event = _parse_event(item, key, m.group(2))
            if event in seen:
                raise FaultSpecError(item, "duplicate item")
            seen.add(event)
            events.append(event)
        else:
            shown = key if key is not None else re.split(r"[=@]", item, maxsplit=1)[0]
            raise FaultSpecError(
                item,
                f"unknown key {shown!r}; expected one of {', '.join(LINK_KEYS + EVENT_KINDS)}",
            )
    kwargs = {_LINK_FIELDS[k]: v for k, v in link.items() if k != "delay"}
    if "delay" in link:
        kwargs["delay_ms"] = link["delay"]
    return FaultPlan(LinkModel(**kwargs), tuple(events))


def _parse_link(item: str, key: str, rest: str) -> object:
    expected = f"expected {_FORMS[key]}"
    if not rest.startswith("=") or "@" in rest:
        if key == "loss" and "@" in rest:
            expected += " (a timed loss is lossburst=<probability>@<from>-<until>)"
        raise FaultSpecError(item, expected)
    value = rest[1:]
    if key == "delay":
        m = _DELAY_RE.match(value)
        if not m:
            raise FaultSpecError(item, f"{expected}, delays in ms >= 0")
        lo = float(m.group(1))
        hi = lo if m.group(2) is None else float(m.group(2))
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise FaultSpecError(item, f"{expected}, finite delays")
        if hi < lo:
            raise FaultSpecError(item, f"{expected}, with <min> <= <max>")
        return (lo, hi)
    if not _NUM_RE.match(value):
        raise FaultSpecError(item, expected)
    x = float(value)
    if key == "reorder-ms":
        if not math.isfinite(x):
            raise FaultSpecError(item, f"{expected}, a finite delay")
        return x
    if not 0.0 <= x <= 1.0:
        raise FaultSpecError(item, f"{expected}, a probability in [0, 1]")
    return x


def _robot(item: str, text: str) -> str:
    m = _ROBOT_RE.match(text)
    if not m:
        raise FaultSpecError(item, "expected robot<N>")
    return f"robot{int(m.group(1))}"


def _zone(item: str, text: str) -> str:
    m = _ZONE_RE.match(text)
    if not m:
        raise FaultSpecError(item, "expected zone<N>")
    return f"zone{int(m.group(1))}"


def _parse_event(item: str, kind: str, rest: str) -> FaultEvent:
    expected = f"expected {_FORMS[kind]}"
    at_sign = rest.rfind("@")
    if at_sign < 0:
        raise FaultSpecError(item, f"{expected} (no @<tick>)")
    arg, ticks = rest[:at_sign], rest[at_sign + 1:]
    if arg and not arg.startswith("="):
        raise FaultSpecError(item, expected)
    arg = arg[1:] if arg else None
    at, until = _parse_ticks(item, ticks, kind in _WINDOWED)

    target: str | None = None
    value: float | None = None
    if kind == "crash":
        if arg is None:
            raise FaultSpecError(item, expected)
        target = _robot(item, arg)
    elif kind == "crash-leader":
        target = None if arg is None else _zone(item, arg)
    elif kind == "crash-super":
        if arg is not None:
            raise FaultSpecError(item, f"{expected} (it takes no target)")
    elif kind == "crash-random":
        if arg is None or not arg.isdigit() or int(arg) < 1:
            raise FaultSpecError(item, f"{expected}, a count >= 1")
        value = float(int(arg))
    elif kind == "restart":
        target = None if arg is None else _robot(item, arg)
    elif kind == "partition":
        if not arg:
            raise FaultSpecError(item, expected)
        if arg.startswith("leader="):
            target = "leader=" + _zone(item, arg[len("leader="):])
        elif arg.startswith("zone"):
            target = _zone(item, arg)
        else:
            ids = []
            for part in arg.split("+"):
                if not _ROBOT_RE.match(part):
                    raise FaultSpecError(item, f"{expected}: {part!r} is not robot<N>")
                ids.append(int(_ROBOT_RE.match(part).group(1)))
            if len(set(ids)) != len(ids):
                raise FaultSpecError(item, "a robot is named twice in the set")
            target = "+".join(f"robot{i}" for i in sorted(ids))
    elif kind == "lossburst":
        if arg is None or not _NUM_RE.match(arg) or not 0.0 <= float(arg) <= 1.0:
            raise FaultSpecError(item, f"{expected}, a probability in [0, 1]")
        value = float(arg)
    return FaultEvent(kind, at, until, target, value)


def _parse_ticks(item: str, text: str, window: bool) -> tuple[int, int | None]:
    form = "@<from>-<until>" if window else "@<tick>"
    m = _TICKS_RE.match(text)
    if not m:
        raise FaultSpecError(item, f"expected {form}, ticks as integers >= 0")
    at = int(m.group(1))
    until = None if m.group(2) is None else int(m.group(2))
    for tick in (at, until):
        if tick is not None and tick < 0:
            raise FaultSpecError(item, f"tick {tick} is negative; ticks are >= 0")
    if window:
        if until is None:
            raise FaultSpecError(item, f"expected a window {form}")
        if until <= at:
            raise FaultSpecError(item, f"the window must end after it starts ({until} <= {at})")
    elif until is not None:
        raise FaultSpecError(item, f"expected a single tick {form}, not a window")
    return at, until


def random_faults(
    rng: np.random.Generator, n_robots: int, n_zones: int, max_tick: int
) -> FaultPlan:
    """A random but bounded plan for seed sweeps.

    Base loss in [0, 0.3], sometimes dup (up to 0.05) and reorder (up to
    0.1); 0 to 3 events among crash, crash-leader, crash-super, partition and
    lossburst, each in a window starting no earlier than tick
    ``max_tick // 10`` and lasting at most ``max_tick // 5`` ticks (at least
    one), every window ending before ``0.7 * max_tick`` so the fleet can heal
    and finish. Every crash is followed by a restart at its window's end
    (``restart=robot<N>`` for a named robot, ``restart`` otherwise), which is
    not counted among the 0 to 3.
    """
    if n_robots < 0 or n_zones < 0 or max_tick < 0:
        raise ValueError("random_faults: n_robots, n_zones and max_tick must be >= 0")
    loss = round(float(rng.uniform(0.0, 0.3)), 3)
    dup = round(float(rng.uniform(0.0, 0.05)), 3) if rng.random() < 0.3 else 0.0
    reorder = round(float(rng.uniform(0.0, 0.1)), 3) if rng.random() < 0.3 else 0.0
    link = LinkModel(loss=loss, dup=dup, reorder=reorder)

    kinds = ["lossburst"]
    if n_robots > 0:
        kinds += ["crash", "partition"]
        if n_zones > 0:
            kinds += ["crash-leader", "crash-super"]
    last = (7 * max_tick - 1) // 10  # the last tick strictly before 0.7 * max_tick
    count = int(rng.integers(0, 4))
    events: list[FaultEvent] = []
    if last < 1:
        return FaultPlan(link, ())
    for _ in range(count):
        kind = kinds[int(rng.integers(len(kinds)))]
        at = int(rng.integers(min(last - 1, max_tick // 10), last))
        until = int(rng.integers(at + 1, min(last, at + max(1, max_tick // 5)) + 1))
        if kind == "crash":
            robot = f"robot{int(rng.integers(n_robots))}"
            events += [FaultEvent("crash", at, None, robot), FaultEvent("restart", until, None, robot)]
        elif kind in ("crash-leader", "crash-super"):
            zone = None
            if kind == "crash-leader" and rng.random() < 0.5:
                zone = f"zone{int(rng.integers(n_zones))}"
            events += [FaultEvent(kind, at, None, zone), FaultEvent("restart", until, None, None)]
        elif kind == "partition":
            forms = ["robots"] + (["zone", "leader"] if n_zones > 0 else [])
            form = forms[int(rng.integers(len(forms)))]
            if form == "robots":
                size = int(rng.integers(1, min(3, n_robots) + 1))
                ids = sorted(int(i) for i in rng.choice(n_robots, size=size, replace=False))
                target = "+".join(f"robot{i}" for i in ids)
            else:
                target = f"zone{int(rng.integers(n_zones))}"
                if form == "leader":
                    target = "leader=" + target
            events.append(FaultEvent("partition", at, until, target))
        else:
            p = round(float(rng.uniform(0.2, 0.6)), 2)
            events.append(FaultEvent("lossburst", at, until, None, p))
    # Two identical events would not parse back (a duplicate item): keep one.
    return FaultPlan(link, tuple(dict.fromkeys(events)))
