"""What the ``mavlink`` HAL and the rover emulator share: MAVLink 2
connections (loopback or serial only), the signing key, the position-only
type mask, and the tick carried in ``time_boot_ms``.

DiRAC's convention: a ``SET_POSITION_TARGET_LOCAL_NED`` carries the DiRAC
tick it is for in ``time_boot_ms`` (the sender's time stamp: a DiRAC robot's
time is the tick), and the vehicle's ``POSITION_TARGET_LOCAL_NED`` echoes
the target it holds for that tick. A vehicle that gives a target up (it is
blocked) echoes the spot where it stands instead.

Signing key: 32 bytes, from ``key=`` (bytes), ``$DIRAC_MAVLINK_KEY`` (64 hex
digits) or the file ``$DIRAC_MAVLINK_KEY_FILE`` (32 raw bytes or 64 hex
digits). With a key, unsigned and wrongly signed messages are refused.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")  # before mavutil is imported: MAVLink 2 (signing)
from pymavlink import mavutil  # noqa: E402

mav = mavutil.mavlink
POSITION_ONLY = (mav.POSITION_TARGET_TYPEMASK_VX_IGNORE | mav.POSITION_TARGET_TYPEMASK_VY_IGNORE
                 | mav.POSITION_TARGET_TYPEMASK_VZ_IGNORE | mav.POSITION_TARGET_TYPEMASK_AX_IGNORE
                 | mav.POSITION_TARGET_TYPEMASK_AY_IGNORE | mav.POSITION_TARGET_TYPEMASK_AZ_IGNORE
                 | mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE | mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
TICK_MOD = 1 << 32
GCS_SYSID = 255
LOOPBACK = re.compile(r"(udpin|udpout|udp|tcp|tcpin):(127\.0\.0\.1|localhost):(\d+)")


class MavlinkError(OSError):
    pass


def check_url(url: str) -> str:
    """Loopback UDP/TCP or a serial device only: no other address is a target."""
    m = LOOPBACK.fullmatch(url)
    if m and not 0 < int(m.group(3)) <= 65535:
        raise MavlinkError(f"MAVLink URL {url!r}: port {m.group(3)} is not in 1..65535")
    if m or url.startswith("/dev/"):
        return url
    raise MavlinkError(f"MAVLink URL {url!r}: only udpin/udpout/tcp on 127.0.0.1, or a serial /dev/... here")


def parse_key(text: bytes) -> bytes:
    s = text.strip()
    if len(s) == 64 and re.fullmatch(rb"[0-9a-fA-F]{64}", s):
        return bytes.fromhex(s.decode())
    if len(text) == 32:
        return text
    raise MavlinkError("a MAVLink signing key is 32 bytes (or 64 hex digits)")


def load_key(key: bytes | str | None = None, key_file: str | None = None) -> bytes | None:
    """The signing key: given, from a file, or from the environment; None: unsigned."""
    if isinstance(key, bytes):
        return parse_key(key)
    if isinstance(key, str):
        return parse_key(key.encode())
    path = key_file or os.environ.get("DIRAC_MAVLINK_KEY_FILE")
    if path:
        return parse_key(Path(path).read_bytes())
    env = os.environ.get("DIRAC_MAVLINK_KEY")
    return parse_key(env.encode()) if env else None


def connect(url: str, sysid: int, key: bytes | None, component: int = 1):
    conn = mavutil.mavlink_connection(check_url(url), source_system=sysid, source_component=component,
                                      dialect="common", autoreconnect=False)
    if key is not None:
        # refuse whatever is not signed with our key (pymavlink drops bad signatures itself)
        conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=lambda *_: False)
    return conn


def signing_counts(conn) -> dict[str, int]:
    s = conn.mav.signing
    return {k: getattr(s, k) for k in ("goodsig_count", "badsig_count", "unsigned_count", "reject_count")}


def drain(conn, limit: int = 1000):
    """Every message waiting (non-blocking, bounded)."""
    for _ in range(limit):
        m = conn.recv_match(blocking=False)
        if m is None:
            return
        if m.get_type() != "BAD_DATA":
            yield m
