"""Which multicast port carries a channel (``udpm://...&zone_ports=1``).

LCM's udpm provider reads every datagram sent to its port and only then
drops those on channels nobody subscribed to; a publish is copied by the
kernel to every socket on the port, and each copy wakes the receiving
process's LCM thread. So a channel's port is chosen by who listens to it
(its audience), and a robot's sockets are on the ports of what it hears:

    offset  channels                                          heard by
    0       DIRAC_SUPER_HEARTBEAT, _VOTE_REQUEST, DIRAC_Z<Z>_LEADER  every robot (a zone's
            namings: its robots and its neighbours', who change as robots move)
    1       DIRAC_ZONE_SUMMARY, DIRAC_ELECTION, DIRAC_SUPER_VOTE the super-leader (and candidates)
            DIRAC_MANDATE_ACK
    2       DIRAC_JOB_ACK, DIRAC_JOB_DONE, DIRAC_ASSIGNMENTS    the job controller
    3       DIRAC_HAL_CMD                                     the world
    4+r%128 DIRAC_HAL_FB_<r>                                  robot r (a fleet past 128: 1 in 128 of the others)
    132+3Z  zone Z, to its members: GLOBAL_TICK, SNAPSHOT, RESYNC
    133+3Z  zone Z, to its leader: DB_UPDATE, STATE_ACK, TICK_ACK, JOIN, ...
    134+3Z  zone Z's ROUND_DONE                               the neighbouring zones' leaders

Offsets are from the URL's port. Measured at 30 robot processes before
this plan (one port per zone, the rest on the URL's): 463,605 datagrams
delivered to sockets for 25,808 handed to a robot, 18 to 1 (``/proc/net/snmp``
in the run's namespace). The world's move feedback on 8 ports (1 robot in 8
hearing each robot's) cost a 100-robot fleet half its deliveries: 5,220 a round
for 1,341 sent, 2,647 with a port per robot, and 1.68 ticks/s became 2.44
(bench/process_bench.py, 20 ms step): a datagram no one handles still wakes
LCM's receive thread.
"""

from __future__ import annotations

FLEET, TO_SUPER, TO_CONTROLLER, HAL_CMD = 0, 1, 2, 3
HAL_FB_BASE, HAL_FB_PORTS = 4, 128
ZONE_BASE = HAL_FB_BASE + HAL_FB_PORTS
TO_MEMBERS, TO_LEADER, BETWEEN_LEADERS = 0, 1, 2
PER_ZONE = 3

GLOBAL_OFFSETS = {
    "DIRAC_ZONE_SUMMARY": TO_SUPER, "DIRAC_ELECTION": TO_SUPER, "DIRAC_SUPER_VOTE": TO_SUPER,
    "DIRAC_MANDATE_ACK": TO_SUPER,
    "DIRAC_JOB_ACK": TO_CONTROLLER, "DIRAC_JOB_DONE": TO_CONTROLLER, "DIRAC_ASSIGNMENTS": TO_CONTROLLER,
    "DIRAC_HAL_CMD": HAL_CMD,
}  # any other channel: FLEET
ZONE_AUDIENCE = {"GLOBAL_TICK": TO_MEMBERS, "SNAPSHOT": TO_MEMBERS, "RESYNC": TO_MEMBERS,
                 "ROUND_DONE": BETWEEN_LEADERS}  # LEADER: FLEET; any other zone topic: TO_LEADER
HAL_FB = "DIRAC_HAL_FB_"
ZONE_PREFIX = "DIRAC_Z"

_memo: dict[str, int] = {}
_MEMO_MAX = 1 << 16


def zone_offset(zone: int, audience: int) -> int:
    return ZONE_BASE + PER_ZONE * zone + audience


def port_offset(channel: str) -> int:
    """The port (an offset from the URL's) that carries ``channel``."""
    hit = _memo.get(channel)
    if hit is None:
        hit = _offset(channel)
        if len(_memo) < _MEMO_MAX:
            _memo[channel] = hit
    return hit


def _offset(channel: str) -> int:
    if channel.startswith(ZONE_PREFIX):
        head, _, topic = channel[len(ZONE_PREFIX):].partition("_")
        if head.isdigit():
            return FLEET if topic == "LEADER" else zone_offset(int(head), ZONE_AUDIENCE.get(topic, TO_LEADER))
    if channel.startswith(HAL_FB):
        tail = channel[len(HAL_FB):]
        if tail.isdigit():
            return HAL_FB_BASE + int(tail) % HAL_FB_PORTS
    return GLOBAL_OFFSETS.get(channel, FLEET)


def offsets(zones: int, robots: int = HAL_FB_PORTS) -> list[int]:
    """Every port offset a fleet of ``zones`` zones and ``robots`` robots
    uses (what a recording listens to)."""
    hal_fb = range(HAL_FB_BASE, HAL_FB_BASE + min(robots, HAL_FB_PORTS))
    return [*range(HAL_FB_BASE), *hal_fb, *(zone_offset(z, a) for z in range(zones) for a in range(PER_ZONE))]


__all__ = ["port_offset", "offsets", "zone_offset"]
