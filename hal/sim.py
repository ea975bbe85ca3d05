"""The ``sim`` HAL: drives the ``dirac-world`` process over LCM.

Commands go on ``DIRAC_HAL_CMD`` (the world's one inbox), feedback comes
back on ``DIRAC_HAL_FB_<robot>``. Every command carries a ``seq`` that
strictly increases, across restarts too (it starts from the wall clock in
microseconds), so the world executes a repeated seq at most once and
answers it with that command's latest status: a command is re-sent every
``retransmit_ms`` until its outcome arrives, so a lossy link delays a move
but never loses or doubles it. At start-up a STOP asks the world where the
robot stands (a POSE reply).
"""

from __future__ import annotations

import time

import dirac_msgs as m

from dirac.transport import DEFAULT_URL, Transport, open_transport

from .base import Hal, HalError, Health, MoveResult

CMD_CHANNEL = "DIRAC_HAL_CMD"
FB = m.hal_feedback_t
TERMINAL = {FB.DONE: "", FB.BLOCKED: "blocked", FB.TIMEOUT: "timeout", FB.FAULT: "fault", FB.REFUSED: "refused"}


def feedback_channel(robot: int) -> str:
    return f"DIRAC_HAL_FB_{robot}"


class SimHal(Hal):
    def __init__(self, robot: int, spec: str = "sim", url: str | None = None,
                 transport: Transport | None = None, retransmit_ms: float = 40.0) -> None:
        super().__init__(robot, spec)
        _, _, tail = spec.partition(":")
        self.bus = transport or open_transport(url or tail or DEFAULT_URL)
        self.own_bus = transport is None
        self.bus.subscribe(feedback_channel(robot))
        self.retransmit_ms = retransmit_ms
        self.accepted_wait_ms = 3 * retransmit_ms  # an accepted move is re-asked for later
        self.seq = time.time_ns() // 1000
        self.pending: dict[int, tuple[m.hal_command_t, float]] = {}  # seq -> (command, last sent)
        self.results: list[MoveResult] = []
        self.cell: int | None = None
        self.battery, self.fault_code = 1.0, 0
        self.last_heard = float("-inf")
        self.resent = 0

    # ----------------------------------------------------------- commands
    def _send(self, kind: int, tick: int, cell: int, now: float) -> int:
        self.seq += 1
        c = m.hal_command_t()
        c.robot_id, c.seq, c.tick, c.kind = self.robot, self.seq, tick, kind
        c.from_cell = self.cell if self.cell is not None else -1
        c.to_cell = cell
        self.pending[c.seq] = (c, now)
        self.bus.publish(CMD_CHANNEL, c.encode())
        return c.seq

    def command(self, tick: int, cell: int, now: float) -> None:
        self._send(m.hal_command_t.MOVE, tick, cell, now)

    def stop(self) -> None:
        self._send(m.hal_command_t.STOP, -1, -1, 0.0)

    def wait_pose(self, timeout_s: float) -> int:
        """STOP until the world says where the robot stands (bounded)."""
        end = time.monotonic() + timeout_s
        while self.cell is None and time.monotonic() < end:
            self.pending.clear()
            self.stop()
            self._take(self.bus.receive(0.2))
        self.pending.clear()
        if self.cell is None:
            raise HalError(f"robot {self.robot}: no pose from the world in {timeout_s:.0f} s")
        return self.cell

    # ----------------------------------------------------------- feedback
    def poll(self, now: float) -> list[MoveResult]:
        self._take(self.bus.receive(0.0))
        out, self.results = self.results, []
        return out

    def _take(self, received) -> None:
        for r in received:
            try:
                fb = FB.decode(r.data)
            except Exception:
                self.bus.stats.dropped["hal_decode"] += 1
                continue
            if fb.robot_id != self.robot:
                continue
            self.last_heard = time.monotonic()
            self.battery, self.fault_code = fb.battery, fb.fault_code
            if fb.status == FB.POSE or fb.status in TERMINAL or fb.seq in self.pending:
                self.cell = fb.cell
            entry = self.pending.get(fb.seq)
            if entry is None:
                continue
            if fb.status == FB.ACCEPTED:  # under way: its outcome takes a step time
                self.pending[fb.seq] = (entry[0], entry[1] + self.accepted_wait_ms)
            if entry[0].kind == m.hal_command_t.STOP:
                if fb.status == FB.POSE:  # a STOP's answer
                    del self.pending[fb.seq]
            elif fb.status in TERMINAL:
                del self.pending[fb.seq]
                self.results.append(MoveResult(int(fb.tick), int(fb.cell), fb.status == FB.DONE, TERMINAL[fb.status]))

    def next_deadline(self) -> float:
        if not self.pending:
            return float("inf")
        return min(t for _, t in self.pending.values()) + self.retransmit_ms

    def on_timer(self, now: float) -> None:
        for seq, (c, sent) in list(self.pending.items()):
            if now - sent >= self.retransmit_ms:
                self.pending[seq] = (c, now)
                self.bus.publish(CMD_CHANNEL, c.encode())
                self.resent += 1

    # ----------------------------------------------------------- status
    def pose(self) -> int | None:
        return self.cell

    def health(self) -> Health:
        return Health(self.battery, self.fault_code, time.monotonic() - self.last_heard < 2.0)

    def fileno(self) -> int | None:
        return self.bus.fileno()

    def close(self) -> None:
        if self.own_bus:
            self.bus.close()
