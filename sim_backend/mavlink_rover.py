"""A MAVLink 2 ground rover, emulated (pymavlink), driving a body
(``sim_backend.body``).

Sends ``HEARTBEAT`` (``MAV_TYPE_GROUND_ROVER``, armed flag) and
``SYS_STATUS`` (battery) every ``heartbeat_ms`` and ``LOCAL_POSITION_NED`` every ``position_ms`` and at
once on arrival; arms and disarms on ``MAV_CMD_COMPONENT_ARM_DISARM`` with a
``COMMAND_ACK``; takes ``SET_POSITION_TARGET_LOCAL_NED`` (local NED frame,
position-only mask, the tick in ``time_boot_ms``) while armed, each tick
at most once, and echoes the target it holds as ``POSITION_TARGET_LOCAL_NED``
(its own spot when it gives one up). A target that comes while a move is
under way is taken next, when the body ends its step (an autopilot takes a
new target at any time, and a grid robot stops on a cell, never between
two): a GCS judges arrival by position, within a tolerance, and may send
the next one before the last step is done. Without a GCS heartbeat for
``gcs_timeout_ms`` it holds still and disarms (a GCS failsafe). Signing
and faults as ``hal.mavlink_link`` and ``sim_backend.robot_faults`` say.
"""

from __future__ import annotations

import time

from hal.base import Hal
from hal.frame import CellFrame
from hal.mavlink_link import GCS_SYSID, POSITION_ONLY, TICK_MOD, connect, drain, mav, signing_counts

from .body import body_xy
from .robot_faults import FaultPlan


class MavlinkRover:
    def __init__(self, robot: int, url: str, body: Hal, frame: CellFrame, key: bytes | None = None,
                 faults: FaultPlan | None = None, heartbeat_ms: float = 200.0, position_ms: float = 100.0,
                 gcs_timeout_ms: float = 3000.0, echo: str = "tick") -> None:
        """``echo``: "tick" echoes a target with its tick (the DiRAC
        convention), "boot" with the rover's own boot time as a stock
        autopilot does, "none" not at all."""
        if echo not in ("tick", "boot", "none"):
            raise ValueError(f"echo must be tick, boot or none, not {echo!r}")
        self.echo = echo
        self.robot, self.body, self.frame = robot, body, frame
        self.sysid = robot % 250 + 1
        self.conn = connect(url, self.sysid, key)
        self.faults = faults or FaultPlan()
        self.heartbeat_ms, self.position_ms, self.gcs_timeout_ms = heartbeat_ms, position_ms, gcs_timeout_ms
        self.armed = self.dead = self.stalled = False
        self.battery = 100  # % (SYS_STATUS.battery_remaining)
        self.last_tick = -1
        self.target: tuple[int, int] | None = None  # (tick, cell) under way
        self.next: tuple[int, int] | None = None  # (tick, cell) taken while a move was under way: started after it
        self.held: dict[int, tuple[float, float]] = {}  # tick -> the echo it was answered with (last few)
        self.gcs_heard = float("-inf")
        self.next_beat = self.next_pos = 0.0
        self.executed: list[tuple[int, int]] = []  # (tick, cell) given to the body
        self.repeats = self.dropped = self.refused = 0

    # ----------------------------------------------------------- the loop
    def step(self, now: float | None = None) -> None:
        now = time.monotonic() * 1000.0 if now is None else now
        if self.dead:
            return
        for m in drain(self.conn):
            if m.get_srcSystem() == GCS_SYSID:
                self._message(m, now)
            if self.dead:
                return
        if self.gcs_heard > 0 and now - self.gcs_heard > self.gcs_timeout_ms and self.armed:
            self.armed = False  # failsafe: hold still
            self.body.stop()
            self.next = None  # (nothing new is started)
        self.body.on_timer(now)
        for res in self.body.poll(now):
            if self.target is not None and res.tick == self.target[0]:
                self.target = None
                if not res.ok:  # given up: the target is where it stands
                    self._echo(res.tick, *self.frame.to_metres(res.cell))
                self._position(now)
                if self.next is not None:
                    (tick, cell), self.next = self.next, None
                    self._start(tick, cell, now)
        if now >= self.next_beat:
            self.next_beat = now + self.heartbeat_ms
            mode = mav.MAV_MODE_FLAG_GUIDED_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
            self.conn.mav.heartbeat_send(mav.MAV_TYPE_GROUND_ROVER, mav.MAV_AUTOPILOT_GENERIC, mode, 0,
                                         mav.MAV_STATE_ACTIVE)
            self.conn.mav.sys_status_send(0, 0, 0, 0, 12000, -1, self.battery, 0, 0, 0, 0, 0, 0)
        if now >= self.next_pos:
            self._position(now)

    def next_wakeup(self) -> float:
        """When :meth:`step` has work besides new messages (ms, the step clock)."""
        return float("inf") if self.dead else min(self.next_beat, self.next_pos, self.body.next_deadline())

    def _message(self, m, now: float) -> None:
        t = m.get_type()
        if t == "HEARTBEAT":
            self.gcs_heard = now
        elif t == "COMMAND_LONG" and m.command == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = m.param1 == 1
            if not self.armed:
                self.body.stop()
                self.next = None  # (nothing new is started)
            self.conn.mav.command_ack_send(m.command, mav.MAV_RESULT_ACCEPTED)
        elif t == "SET_POSITION_TARGET_LOCAL_NED":
            f = self.faults.hit("rx", ("drop-rx", "dup-rx"))
            if f == "drop-rx":
                self.dropped += 1
                return
            for _ in range(2 if f == "dup-rx" else 1):
                self._target(m, now)

    def _target(self, m, now: float) -> None:
        low = m.time_boot_ms
        if m.coordinate_frame != mav.MAV_FRAME_LOCAL_NED or m.type_mask != POSITION_ONLY:
            self.refused += 1
            return
        if low in self.held:  # a repeat: answered as before, never executed again
            self.repeats += 1
            self._echo(low, *self.held[low], remember=False)
            return
        ahead = low if self.last_tick < 0 else (low - self.last_tick) % TICK_MOD  # serial order, mod 2^32
        tick = self.last_tick + ahead if self.last_tick >= 0 else low
        here = self.body.pose()
        cell = self.frame.to_cell(m.x, m.y)
        stale = self.last_tick >= 0 and not 0 < ahead < TICK_MOD // 2
        if stale or not self.armed or self.next is not None or cell is None:
            self.refused += 1
            self._echo(low, *self.frame.to_metres(here))
            return
        self.last_tick = tick
        if self.target is not None:  # a move under way: this one next (see the module's docstring)
            self.next = (tick, cell)
            self._echo(low, m.x, m.y)
            return
        self._start(tick, cell, now)

    def _start(self, tick: int, cell: int, now: float) -> None:
        low, here = tick % TICK_MOD, self.body.pose()
        f = self.faults.hit("moves", ("refuse", "stall", "die")) if cell != here else None
        if f == "die":
            self.dead = True
            return
        if f == "refuse":
            self.refused += 1
            self._echo(low, *self.frame.to_metres(here))
            return
        self.target = (tick, cell)
        if low not in self.held:  # (a target taken next was echoed when it came)
            self._echo(low, *self.frame.to_metres(cell))
        if f == "stall":
            self.stalled = True
            return
        self.executed.append((tick, cell))
        self.body.command(tick, cell, now)

    # ----------------------------------------------------------- messages out
    def _echo(self, low: int, x: float, y: float, remember: bool = True) -> None:
        if remember:
            self.held[low] = (x, y)
            for k in sorted(self.held)[:-8]:
                del self.held[k]
        if self.echo == "none":
            return
        if self.echo == "boot":
            low = int(time.monotonic() * 1000.0) % TICK_MOD
        f = self.faults.hit("tx", ("drop-tx", "dup-tx"))
        if f == "drop-tx":
            self.dropped += 1
            return
        for _ in range(2 if f == "dup-tx" else 1):
            self.conn.mav.position_target_local_ned_send(low, mav.MAV_FRAME_LOCAL_NED, POSITION_ONLY,
                                                         x, y, 0.0, 0, 0, 0, 0, 0, 0, 0, 0)

    def _position(self, now: float) -> None:
        self.next_pos = now + self.position_ms
        x, y = body_xy(self.body, self.frame, now)
        self.conn.mav.local_position_ned_send(int(now) % TICK_MOD, x, y, 0.0, 0.0, 0.0, 0.0)

    def signing(self) -> dict[str, int]:
        return signing_counts(self.conn)

    def close(self) -> None:
        self.conn.close()
