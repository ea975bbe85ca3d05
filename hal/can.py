"""The ``can`` HAL: one robot over a CAN bus, frames from ``hal/robot.dbc``.

Spec: python-can's bus string (``can0``, ``socketcan:can0``,
``virtual:NAME``, ``udp_multicast:GROUP[:PORT]``; see ``hal.can_frames``).

One command per MoveCmd with a 16-bit sequence number. Until its outcome
comes back it is re-sent (the same seq) every ``retransmit_ms``; the
firmware executes a seq at most once and answers a repeat with that seq's
latest status, so a lost or repeated frame delays a move but never doubles
it, and an outcome counts only for the seq still pending (a stale or
repeated status is ignored): the agent never believes a move that did not
happen.

Supervision: the HAL sends HostBeat every 200 ms (a robot that stops
hearing it holds, and resumes when it comes back); no Heartbeat from the
robot for ``heartbeat_timeout_ms`` is a LINK fault; a
move not finished ``move_timeout_ms`` after the robot accepted it (or after
it was first sent, if never answered) is a STALL fault. Either way the HAL sends an EStop, reports the robot faulty in
``health()`` and reports no outcome from then on: where a robot that went
silent mid-move stands is unknown, so its zone keeps the cells it may hold
blocked (the protocol's exec timeout) rather than hear a guess.
"""

from __future__ import annotations

import time

from . import can_frames as cf
from .base import Hal, HalError, Health, MoveResult
from .frame import CellFrame


def _ms() -> float:
    return time.monotonic() * 1000.0


class CanHal(Hal):
    def __init__(self, robot: int, spec: str, frame: CellFrame | None = None, bus=None,
                 retransmit_ms: float = 40.0, heartbeat_timeout_ms: float = 500.0,
                 move_timeout_ms: float = 5000.0) -> None:
        super().__init__(robot, spec)
        self.bus = bus or cf.open_bus(spec, robot, "host")
        self.own_bus = bus is None
        self.frame = frame
        self.retransmit_ms, self.accepted_wait_ms = retransmit_ms, 3 * retransmit_ms
        self.heartbeat_timeout_ms, self.move_timeout_ms = heartbeat_timeout_ms, move_timeout_ms
        self.seq: int | None = None  # the last seq sent
        self.pending: dict[int, list] = {}  # seq -> [tick, cell, last sent, first sent, accepted at]
        self.results: list[MoveResult] = []
        self.cell: int | None = None
        self.xy: tuple[float, float] | None = None
        self.battery, self.fault_code, self.state = 1.0, cf.F_NONE, cf.IDLE
        self.last_heard = float("-inf")
        self.robot_seq: int | None = None  # the firmware's LastSeq
        self.faulted = ""  # why the HAL gave up on the robot ("": it has not)
        self.next_host_beat, self.host_counter = 0.0, 0
        self.resent = self.repeats = self.stale = 0

    # ----------------------------------------------------------- commands
    def _next_seq(self) -> int:
        if self.seq is None:  # after what the firmware executed last (a restarted agent)
            self.seq = self.robot_seq if self.robot_seq is not None else time.time_ns() // 1000 % cf.SEQ_MOD
        self.seq = (self.seq + 1) % cf.SEQ_MOD
        return self.seq

    def command(self, tick: int, cell: int, now: float) -> None:
        if self.faulted:
            return  # a faulty robot is not driven, and reports nothing
        self._host_beat()  # first: a robot holding after our silence (the start barrier) resumes
        seq = self._next_seq()
        self.pending[seq] = [tick, cell, now, _ms(), None]
        self._send_move(seq)

    def _send_move(self, seq: int) -> None:
        tick, cell = self.pending[seq][:2]
        self._send(cf.encode("MoveCmd", self.robot, Seq=seq, Tick=tick % cf.TICK_MOD, Cell=cell))

    def _send(self, msg) -> None:
        try:
            self.bus.send(msg)
        except Exception:  # a full or broken bus: the retransmit or the supervision deals with it
            pass

    def stop(self) -> None:
        self._send(cf.encode("EStop", self.robot, Engage=1))

    def _host_beat(self) -> None:
        t = _ms()
        if t >= self.next_host_beat:
            self.next_host_beat = t + cf.HOST_BEAT_MS
            self.host_counter = (self.host_counter + 1) % 256
            self._send(cf.encode("HostBeat", self.robot, Counter=self.host_counter))

    def wait_pose(self, timeout_s: float) -> int:
        """Wait for the robot's Pose and Heartbeat (bounded)."""
        end = time.monotonic() + timeout_s
        while (self.cell is None or self.last_heard < 0) and time.monotonic() < end:
            self._host_beat()
            self._take(0.05)
        if self.cell is None or self.last_heard < 0:
            raise HalError(f"robot {self.robot}: no pose and heartbeat on {self.spec!r} in {timeout_s:.0f} s")
        return self.cell

    # ----------------------------------------------------------- feedback
    def poll(self, now: float) -> list[MoveResult]:
        self._take(0.0)
        out, self.results = self.results, []
        return out

    def _take(self, timeout: float) -> None:
        msg = self.bus.recv(timeout)
        while msg is not None:
            self._handle(msg)
            msg = self.bus.recv(0.0)

    def _handle(self, msg) -> None:
        d = cf.decode(msg)
        if d is None or d[1] != self.robot:
            return
        name, _, s = d
        if name == "Heartbeat":
            self.last_heard = _ms()
            self.battery, self.state = s["Battery"] / 100.0, s["State"]
            if not self.faulted:  # our own verdict (stall, link) stands over the robot's (e-stop)
                self.fault_code = s["FaultCode"]
            if s["HasSeq"]:
                self.robot_seq = s["LastSeq"]
        elif name == "Pose":
            self.cell, self.xy = s["Cell"], (s["X"], s["Y"])
        elif name == "Fault" and not self.faulted:
            self.fault_code = s["FaultCode"]
        elif name == "MoveStatus" and not self.faulted:
            self._status(s["Seq"], s["Status"], s["Cell"])

    def _status(self, seq: int, status: int, cell: int) -> None:
        p = self.pending.get(seq)
        if p is None:
            self.repeats += 1  # an answer to a repeat, or to a seq already settled
            return
        if status == cf.ACCEPTED:  # under way: its outcome takes a step time
            p[2] += self.accepted_wait_ms
            p[4] = p[4] or _ms()
            return
        del self.pending[seq]
        self.cell = cell
        self.results.append(MoveResult(p[0], cell, status == cf.DONE, cf.REASON.get(status, "fault")))

    def next_deadline(self) -> float:
        if not self.pending:
            return float("inf")
        return min(p[2] for p in self.pending.values()) + self.retransmit_ms

    def on_timer(self, now: float) -> None:
        if self.faulted:
            return  # no host heartbeat either: the robot holds by itself too
        self._host_beat()
        t = _ms()
        if t - self.last_heard > self.heartbeat_timeout_ms and self.last_heard > 0:
            return self._give_up(cf.F_LINK, "heartbeat lost")
        for seq, p in list(self.pending.items()):
            if t - (p[4] or p[3]) > self.move_timeout_ms:  # taken and not finished, or never answered
                return self._give_up(cf.F_STALL, f"move seq {seq} not finished in {self.move_timeout_ms:.0f} ms")
            if now - p[2] >= self.retransmit_ms:
                p[2] = now
                self._send_move(seq)
                self.resent += 1

    def _give_up(self, code: int, why: str) -> None:
        self.faulted, self.fault_code = why, code
        self.pending.clear()  # their outcome is unknown: none is reported
        self.stop()

    # ----------------------------------------------------------- status
    def pose(self) -> int | None:
        return self.cell

    def health(self) -> Health:
        link = not self.faulted and _ms() - self.last_heard <= self.heartbeat_timeout_ms
        return Health(self.battery, self.fault_code, link)

    def fileno(self) -> int | None:
        try:
            return self.bus.fileno()
        except (NotImplementedError, AttributeError, OSError):
            return None

    def close(self) -> None:
        if self.own_bus and self.bus is not None:
            self.bus.shutdown()
            self.bus = None
