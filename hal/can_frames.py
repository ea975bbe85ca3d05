"""The robot's CAN frames (``hal/robot.dbc``), shared by the ``can`` HAL and
the firmware emulator: extended ids ``function << 16 | robot``, cantools
encoding, 16-bit sequence numbers in serial-number order (RFC 1982), and
python-can bus strings.

Bus strings are python-can's own interface and channel:
``can0`` / ``vcan0`` / ``socketcan:can0``, ``virtual:NAME``,
``udp_multicast:GROUP[:PORT]`` (IPv4 group; TTL 0, so the frames never
leave the host: run it inside a private network namespace).
"""

from __future__ import annotations

import re
from pathlib import Path

import can
import cantools

DBC_PATH = Path(__file__).with_name("robot.dbc")
DB = cantools.database.load_file(str(DBC_PATH))
ROBOT_MASK = 0xFFFF
FUNC = {m.name: m.frame_id >> 16 for m in DB.messages}  # MoveCmd 1, MoveStatus 2, ...
BY_FUNC = {m.frame_id >> 16: m for m in DB.messages}
SEQ_MOD = 1 << 16
HOST_BEAT_MS = 200.0  # the host's heartbeat period
TICK_MOD = 1 << 24

# MoveStatus.Status
ACCEPTED, DONE, BLOCKED, TIMEOUT, REFUSED, FAULT = range(6)
REASON = {DONE: "", BLOCKED: "blocked", TIMEOUT: "timeout", REFUSED: "refused", FAULT: "fault"}
# Heartbeat.State
IDLE, MOVING, FAULTED, ESTOPPED = range(4)
# FaultCode (also the HAL's Health.fault_code)
F_NONE, F_STALL, F_LINK, F_ESTOP, F_OFF_GRID = range(5)


class CanSpecError(ValueError):
    pass


def frame_id(name: str, robot: int) -> int:
    if not 0 <= robot <= ROBOT_MASK:
        raise ValueError(f"robot id {robot} does not fit a CAN id (0..{ROBOT_MASK})")
    return FUNC[name] << 16 | robot


def encode(name: str, robot: int, **signals) -> can.Message:
    m = DB.get_message_by_name(name)
    return can.Message(arbitration_id=frame_id(name, robot), data=m.encode(signals), is_extended_id=True)


def decode(msg: can.Message) -> tuple[str, int, dict] | None:
    """(message name, robot, signals); None for a frame not ours."""
    if not msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame:
        return None
    m = BY_FUNC.get(msg.arbitration_id >> 16)
    if m is None or len(msg.data) < m.length:
        return None
    try:
        return m.name, msg.arbitration_id & ROBOT_MASK, m.decode(bytes(msg.data), decode_choices=False)
    except Exception:  # a malformed frame is not ours either
        return None


def newer(seq: int, than: int | None) -> bool:
    """``seq`` comes after ``than`` in serial-number order (None: anything does)."""
    if than is None:
        return True
    d = (seq - than) % SEQ_MOD
    return 0 < d < SEQ_MOD // 2


def unwrap_tick(low: int, after: int) -> int:
    """The smallest tick > ``after`` whose low 24 bits are ``low``."""
    base = (after + 1) - ((after + 1) % TICK_MOD)
    t = base + low
    return t if t > after else t + TICK_MOD


def bus_config(spec: str) -> dict:
    """python-can Bus kwargs for a bus string (see the module doc)."""
    name, _, rest = spec.partition(":")
    if re.fullmatch(r"v?can\d+", name) and not rest:
        return {"interface": "socketcan", "channel": name}
    if name == "socketcan" and rest:
        return {"interface": "socketcan", "channel": rest}
    if name == "virtual" and rest:
        return {"interface": "virtual", "channel": rest, "receive_own_messages": False}
    if name == "udp_multicast":
        group, _, port = rest.partition(":")
        if not re.fullmatch(r"2(2[4-9]|3\d)(\.\d{1,3}){3}", group):
            raise CanSpecError(f"{spec!r}: udp_multicast needs an IPv4 multicast group (224.0.0.0/4)")
        cfg = {"interface": "udp_multicast", "channel": group, "hop_limit": 0}
        if port:
            cfg["port"] = int(port)
        return cfg
    raise CanSpecError(f"not a CAN bus string: {spec!r} (can0, socketcan:can0, virtual:NAME, udp_multicast:GROUP)")


def open_bus(spec: str, robot: int | None = None, side: str = "host") -> can.BusABC:
    """A bus; with ``robot`` on SocketCAN, kernel-filtered to that robot's frames from
    the other side. (Not on the others: python-can filters them in software, and a
    ``recv(0)`` that meets a filtered frame returns None with more frames waiting,
    so a drain would fall behind. Callers drop frames not theirs by id.)"""
    cfg = bus_config(spec)
    if robot is not None and cfg["interface"] == "socketcan":
        mine = ("MoveStatus", "Pose", "Heartbeat", "Fault") if side == "host" else ("MoveCmd", "EStop", "HostBeat")
        cfg["can_filters"] = [{"can_id": frame_id(n, robot), "can_mask": 0x1FFFFFFF, "extended": True} for n in mine]
    try:
        return can.Bus(**cfg)
    except OSError as e:
        hint = ""
        if cfg["interface"] == "socketcan":  # (EAFNOSUPPORT: no CAN in the kernel; ENODEV: no such interface)
            hint = (" (SocketCAN needs the kernel's can modules and the interface up: `ip link show "
                    f"{cfg.get('channel')}`; without them use virtual:NAME, or udp_multicast:GROUP in a namespace)")
        raise OSError(f"CAN bus {spec!r}: {e}{hint}") from e
