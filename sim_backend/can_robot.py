"""A CAN robot's firmware, emulated: speaks ``hal/robot.dbc`` on any
python-can bus and drives a body (``sim_backend.body``).

It executes each MoveCmd seq at most once (serial-number order: an older
or repeated seq never moves the robot), answers a repeat with that seq's
latest status, runs one command at a time, streams Heartbeat and Pose
every ``heartbeat_ms``, honours EStop, holds while the host's HostBeat is
missing for ``host_timeout_ms`` (once heard), sends a Fault frame when it
is e-stopped or loses its host, and injects the faults of its
``FaultPlan``. Call :meth:`step` often (it never blocks).
"""

from __future__ import annotations

import time

import can

from hal import can_frames as cf
from hal.base import Hal
from hal.frame import CellFrame

from .body import body_xy
from .robot_faults import FaultPlan

STATUS_OF = {"": cf.DONE, "blocked": cf.BLOCKED, "timeout": cf.TIMEOUT}


def status_of(ok: bool, reason: str) -> int:
    if ok:
        return cf.DONE
    if reason.startswith("refused"):
        return cf.REFUSED
    return STATUS_OF.get(reason, cf.FAULT)


class CanRobot:
    def __init__(self, robot: int, bus: can.BusABC, body: Hal, frame: CellFrame,
                 faults: FaultPlan | None = None, heartbeat_ms: float = 100.0,
                 host_timeout_ms: float = 1000.0) -> None:
        self.robot, self.bus, self.body, self.frame = robot, bus, body, frame
        self.faults = faults or FaultPlan()
        self.heartbeat_ms = heartbeat_ms
        self.last_seq: int | None = None
        self.last_tick = -1
        self.last_status: can.Message | None = None  # the answer to a repeat of last_seq
        self.current: tuple[int, int, int] | None = None  # (seq, tick, cell) under way
        self.stalled = self.dead = self.estop = False
        self.host_timeout_ms, self.host_heard = host_timeout_ms, float("-inf")
        self.was_lost = False
        self.next_beat, self.counter = 0.0, 0
        self.executed: list[tuple[int, int, int]] = []  # (seq, tick, cell) given to the body
        self.repeats = self.dropped = self.refused = 0

    # ----------------------------------------------------------- the loop
    def step(self, now: float | None = None) -> None:
        now = time.monotonic() * 1000.0 if now is None else now
        if self.dead:
            return
        msg = self.bus.recv(0.0)
        while msg is not None and not self.dead:
            self._frame(msg, now)
            msg = self.bus.recv(0.0)
        if self.dead:
            return
        self.body.on_timer(now)
        for res in self.body.poll(now):
            if self.current is not None and res.tick == self.current[1]:
                seq = self.current[0]
                self.current = None
                self._outcome(seq, res.tick, status_of(res.ok, res.reason), res.cell)
        if now >= self.next_beat:
            self.next_beat = now + self.heartbeat_ms
            self._beat(now)

    def next_wakeup(self) -> float:
        """When :meth:`step` has work besides new frames (ms, the step clock)."""
        return float("inf") if self.dead else min(self.next_beat, self.body.next_deadline())

    def _frame(self, msg: can.Message, now: float) -> None:
        d = cf.decode(msg)
        if d is None or d[1] != self.robot:
            return
        name, _, s = d
        if name == "HostBeat":
            self.host_heard = now
            return
        if name == "EStop":
            engage = bool(s["Engage"])
            if engage and not self.estop:
                self._send(cf.encode("Fault", self.robot, FaultCode=cf.F_ESTOP, Seq=self.last_seq or 0))
            self.estop = engage
            if engage:
                self.body.stop()
            return
        if name != "MoveCmd":
            return
        f = self.faults.hit("rx", ("drop-rx", "dup-rx"))
        if f == "drop-rx":
            self.dropped += 1
            return
        for _ in range(2 if f == "dup-rx" else 1):
            self._move(s["Seq"], s["Tick"], s["Cell"], now)

    def _move(self, seq: int, tick_low: int, cell: int, now: float) -> None:
        if not cf.newer(seq, self.last_seq):
            self.repeats += 1
            if seq == self.last_seq and self.last_status is not None:
                self._send(self.last_status)
            return
        here = self.body.pose()
        if self.current is not None or self.estop or self.host_lost(now):
            self.refused += 1  # not taken: the seq stays unexecuted
            self._send(self._status(seq, cf.REFUSED, here, tick_low))
            return
        tick = cf.unwrap_tick(tick_low, self.last_tick)
        self.last_seq, self.last_tick = seq, tick
        f = self.faults.hit("moves", ("refuse", "stall", "die")) if cell != here else None
        if f == "die":
            self.dead = True
            return
        if f == "refuse":
            self.refused += 1
            return self._outcome(seq, tick, cf.REFUSED, here)
        self.current = (seq, tick, cell)
        self._remember(self._status(seq, cf.ACCEPTED, here, tick))
        self._send(self.last_status)
        if f == "stall":
            self.stalled = True  # accepted; the body is never told
            return
        self.executed.append((seq, tick, cell))
        self.body.command(tick, cell, now)

    # ----------------------------------------------------------- frames out
    def _status(self, seq: int, status: int, cell: int, tick: int) -> can.Message:
        return cf.encode("MoveStatus", self.robot, Seq=seq, Status=status, Cell=cell, Tick=tick & 0xFFFF)

    def _remember(self, msg: can.Message) -> None:
        self.last_status = msg

    def _outcome(self, seq: int, tick: int, status: int, cell: int) -> None:
        msg = self._status(seq, status, cell, tick)
        if seq == self.last_seq:
            self._remember(msg)
        f = self.faults.hit("tx", ("drop-tx", "dup-tx"))
        if f == "drop-tx":
            self.dropped += 1
            return
        for _ in range(2 if f == "dup-tx" else 1):
            self._send(msg)

    def host_lost(self, now: float) -> bool:
        """Heard the host once, and not for host_timeout_ms: hold."""
        return self.host_heard > float("-inf") and now - self.host_heard > self.host_timeout_ms

    def _beat(self, now: float) -> None:
        self.counter = (self.counter + 1) % 256
        lost = self.host_lost(now)
        if lost and not self.was_lost:  # said once, as it happens; the heartbeat repeats it
            self._send(cf.encode("Fault", self.robot, FaultCode=cf.F_LINK, Seq=self.last_seq or 0))
        self.was_lost = lost
        state = cf.ESTOPPED if self.estop else cf.FAULTED if lost else cf.MOVING if self.current else cf.IDLE
        code = cf.F_ESTOP if self.estop else cf.F_LINK if lost else cf.F_NONE
        self._send(cf.encode("Heartbeat", self.robot, Counter=self.counter, State=state, Battery=100.0,
                             FaultCode=code, LastSeq=self.last_seq or 0, HasSeq=int(self.last_seq is not None)))
        x, y = body_xy(self.body, self.frame, now)
        self._send(cf.encode("Pose", self.robot, X=round(x, 3), Y=round(y, 3), Cell=self.body.pose()))

    def _send(self, msg: can.Message) -> None:
        try:
            self.bus.send(msg)
        except can.CanError:
            pass
