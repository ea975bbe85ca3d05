"""The ``mavlink`` HAL: one ground rover over MAVLink 2 (pymavlink).

Spec: ``mavlink:URL`` with a pymavlink URL on 127.0.0.1 (``udpout:127.0.0.1:14550``)
or a serial device. The grid cell <-> LOCAL_NED mapping is the ``frame``.

Start-up (:meth:`wait_pose`): send the GCS heartbeat (a udpout side speaks
first), wait for the vehicle's ``HEARTBEAT``, arm it
(``MAV_CMD_COMPONENT_ARM_DISARM`` until ``COMMAND_ACK`` accepts), and take
its cell from ``LOCAL_POSITION_NED``.

A command is a ``SET_POSITION_TARGET_LOCAL_NED`` (``MAV_FRAME_LOCAL_NED``,
position-only mask) for the cell's centre with the tick in
``time_boot_ms`` (see ``hal.mavlink_link``). It is re-sent until the
vehicle echoes the target (``POSITION_TARGET_LOCAL_NED``: by its tick, or
by its position from an autopilot that stamps its own time; an absolute
target sent twice moves a rover once) or reaches it; it is done when
``LOCAL_POSITION_NED`` is within ``tolerance_m`` of the target, failed when
the vehicle's echo for the tick gives it up (its own spot instead). A
stock autopilot that echoes nothing is judged by its position alone.

Supervision: no vehicle heartbeat for ``heartbeat_timeout_ms`` (2.5 s: two
missed beats of a 1 Hz autopilot), or a move not done ``move_timeout_ms``
after the vehicle took it (or after it was first sent, if never taken): a
fault. The HAL
disarms the rover (it stops), reports the fault in ``health()`` and no
outcome from then on (where the rover stands is unknown: the zone keeps
its cells blocked). Signing: see ``hal.mavlink_link``.
"""

from __future__ import annotations

import time

from .base import Hal, HalError, Health, MoveResult
from .frame import CellFrame
from .mavlink_link import GCS_SYSID, POSITION_ONLY, TICK_MOD, connect, drain, load_key, mav, signing_counts

F_NONE, F_STALL, F_LINK = 0, 1, 2  # Health.fault_code (the CAN HAL's codes)
MATCH_M = 0.01  # an echo "is" our target within this


def _ms() -> float:
    return time.monotonic() * 1000.0


class MavlinkHal(Hal):
    def __init__(self, robot: int, spec: str, frame: CellFrame | None = None, key: bytes | str | None = None,
                 key_file: str | None = None, retransmit_ms: float = 60.0, heartbeat_timeout_ms: float = 2500.0,
                 move_timeout_ms: float = 5000.0, tolerance_m: float | None = None) -> None:
        super().__init__(robot, spec)
        if frame is None:
            raise HalError("the mavlink HAL needs the grid's metric frame (frame=CellFrame)")
        name, _, url = spec.partition(":")
        if name != "mavlink" or not url:
            raise HalError(f"not a MAVLink HAL spec: {spec!r} (mavlink:udpout:127.0.0.1:PORT)")
        self.frame = frame
        self.key = load_key(key, key_file)
        self.conn = connect(url, GCS_SYSID, self.key, component=mav.MAV_COMP_ID_MISSIONPLANNER)
        self.tolerance_m = tolerance_m if tolerance_m is not None else 0.1 * frame.cell_size
        self.retransmit_ms, self.heartbeat_timeout_ms, self.move_timeout_ms = \
            retransmit_ms, heartbeat_timeout_ms, move_timeout_ms
        self.target_system = self.target_component = 0
        self.pending: dict[int, list] = {}  # tick -> [cell, x, y, last sent, taken at, first sent]
        self.results: list[MoveResult] = []
        self.xy: tuple[float, float] | None = None
        self.armed = False
        self.battery = 1.0  # SYS_STATUS.battery_remaining, 0..1
        self.last_heard = float("-inf")
        self.next_gcs_beat = 0.0
        self.faulted, self.fault_code = "", F_NONE
        self.resent = self.repeats = 0

    # ----------------------------------------------------------- start-up
    def wait_pose(self, timeout_s: float) -> int:
        end = time.monotonic() + timeout_s
        next_arm = 0.0
        while time.monotonic() < end and not (self.armed and self.xy is not None and self.last_heard > 0):
            self._gcs_beat()
            if self.last_heard > 0 and not self.armed and time.monotonic() >= next_arm:
                self._arm()
                next_arm = time.monotonic() + 0.3
            self.conn.select(0.05)
            self._take()
        if self.last_heard < 0:
            raise HalError(f"robot {self.robot}: no (validly signed) HEARTBEAT on {self.spec!r} in "
                           f"{timeout_s:.0f} s; signing {signing_counts(self.conn)}")
        if not self.armed or self.xy is None:
            raise HalError(f"robot {self.robot}: vehicle heard but not armed / no LOCAL_POSITION_NED")
        return self.pose()

    def _arm(self) -> None:
        self.conn.mav.command_long_send(self.target_system, self.target_component,
                                        mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)

    def _gcs_beat(self) -> None:
        t = _ms()
        if t >= self.next_gcs_beat:
            self.next_gcs_beat = t + 500.0
            self.conn.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)

    # ----------------------------------------------------------- commands
    def command(self, tick: int, cell: int, now: float) -> None:
        if self.faulted:
            return
        if not self.armed:  # disarmed by its GCS failsafe while we were quiet (the start barrier)
            self._arm()
        x, y = self.frame.to_metres(cell)
        self.pending[tick] = [cell, x, y, now, None, _ms()]
        self._send_target(tick)

    def _send_target(self, tick: int) -> None:
        _, x, y = self.pending[tick][:3]
        self.conn.mav.set_position_target_local_ned_send(
            tick % TICK_MOD, self.target_system, self.target_component, mav.MAV_FRAME_LOCAL_NED, POSITION_ONLY,
            x, y, 0.0, 0, 0, 0, 0, 0, 0, 0, 0)

    def stop(self) -> None:
        """Disarm: a disarmed rover holds still."""
        self.conn.mav.command_long_send(self.target_system, self.target_component,
                                        mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)

    # ----------------------------------------------------------- feedback
    def poll(self, now: float) -> list[MoveResult]:
        self._take()
        out, self.results = self.results, []
        return out

    def _take(self) -> None:
        for m in drain(self.conn):
            if m.get_srcSystem() == GCS_SYSID:
                continue
            t = m.get_type()
            if t == "HEARTBEAT":
                if m.type != mav.MAV_TYPE_GROUND_ROVER:
                    continue
                self.last_heard = _ms()
                self.target_system, self.target_component = m.get_srcSystem(), m.get_srcComponent()
                self.armed = bool(m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
            elif t == "COMMAND_ACK" and m.command == mav.MAV_CMD_COMPONENT_ARM_DISARM:
                if m.result == mav.MAV_RESULT_ACCEPTED:
                    self.armed = self.armed or not self.faulted
            elif t == "SYS_STATUS" and m.battery_remaining >= 0:
                self.battery = m.battery_remaining / 100.0
            elif t == "LOCAL_POSITION_NED":
                self.xy = (m.x, m.y)
                self._arrivals()
            elif t == "POSITION_TARGET_LOCAL_NED":
                self._echo(m.time_boot_ms, m.x, m.y)

    def _echo(self, tick_low: int, x: float, y: float) -> None:
        tick = next((k for k in self.pending if k % TICK_MOD == tick_low), None)
        if tick is None:  # a stock autopilot stamps its own time: our target by its position
            tick = next((k for k, p in sorted(self.pending.items())
                         if abs(x - p[1]) <= MATCH_M and abs(y - p[2]) <= MATCH_M), None)
        if tick is None or self.faulted:
            self.repeats += 1
            return
        p = self.pending[tick]
        if abs(x - p[1]) <= MATCH_M and abs(y - p[2]) <= MATCH_M:
            p[4] = p[4] or _ms()  # taken: no more re-sending
            self._arrivals()
        else:  # given up: it stands at (x, y)
            del self.pending[tick]
            self.results.append(MoveResult(tick, self._cell_at(x, y), False, "blocked"))

    def _arrivals(self) -> None:
        if self.xy is None or self.faulted:
            return
        for tick, p in sorted(self.pending.items()):  # (at the target: done, echoed or not)
            if abs(self.xy[0] - p[1]) <= self.tolerance_m and abs(self.xy[1] - p[2]) <= self.tolerance_m:
                del self.pending[tick]
                self.results.append(MoveResult(tick, p[0], True, ""))

    def _cell_at(self, x: float, y: float) -> int:
        c = self.frame.to_cell(x, y)
        if c is None:
            raise HalError(f"robot {self.robot} reports ({x:.2f}, {y:.2f}) m: off the grid")
        return c

    # ----------------------------------------------------------- timers
    def next_deadline(self) -> float:
        waiting = [p[3] for p in self.pending.values() if p[4] is None]
        return min(waiting) + self.retransmit_ms if waiting else float("inf")

    def on_timer(self, now: float) -> None:
        if self.faulted:
            return
        self._gcs_beat()
        t = _ms()
        if t - self.last_heard > self.heartbeat_timeout_ms and self.last_heard > 0:
            return self._give_up(F_LINK, "heartbeat lost")
        for tick, p in list(self.pending.items()):
            if t - (p[4] or p[5]) > self.move_timeout_ms:  # taken and not reached, or never taken
                return self._give_up(F_STALL, f"tick {tick}: not at the target {self.move_timeout_ms:.0f} ms on")
            if p[4] is None and now - p[3] >= self.retransmit_ms:
                p[3] = now
                self._send_target(tick)
                self.resent += 1

    def _give_up(self, code: int, why: str) -> None:
        self.faulted, self.fault_code, self.armed = why, code, False
        self.pending.clear()
        self.stop()

    # ----------------------------------------------------------- status
    def pose(self) -> int | None:
        return None if self.xy is None else self._cell_at(*self.xy)

    def health(self) -> Health:
        link = not self.faulted and _ms() - self.last_heard <= self.heartbeat_timeout_ms
        return Health(self.battery, self.fault_code, link)

    def signing(self) -> dict[str, int]:
        return signing_counts(self.conn)

    def fileno(self) -> int | None:
        try:
            return self.conn.port.fileno()
        except AttributeError:
            return None

    def close(self) -> None:
        if self.conn is not None:
            self.conn.close()
            self.conn = None
