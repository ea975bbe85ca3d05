"""sim_backend.mavlink_rover on raw pymavlink messages (unsigned, UDP
127.0.0.1): heartbeat, arming with COMMAND_ACK, targets only while armed, in
the local NED frame with the position-only mask, each tick at most once."""

import time

import pytest

from dirac.runtime.hal_links import free_udp_port
from hal.frame import CellFrame
from hal.mavlink_link import GCS_SYSID, POSITION_ONLY, connect, drain, mav
from sim_backend.body import FreeBody
from sim_backend.mavlink_rover import MavlinkRover

pytestmark = pytest.mark.hil
FRAME = CellFrame(5, 5)


@pytest.fixture
def link():
    port = free_udp_port()
    body = FreeBody(1, 0, FRAME, speed=100.0)
    rover = MavlinkRover(1, f"udpin:127.0.0.1:{port}", body, FRAME, heartbeat_ms=20, position_ms=20)
    gcs = connect(f"udpout:127.0.0.1:{port}", GCS_SYSID, None)
    yield rover, body, gcs
    gcs.close()
    rover.close()


def exchange(rover, gcs, seconds=0.1):
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        rover.step()
        out += [m for m in drain(gcs)]
        time.sleep(0.001)
    return out


def target(gcs, tick, cell, frame=mav.MAV_FRAME_LOCAL_NED, mask=POSITION_ONLY):
    x, y = FRAME.to_metres(cell)
    gcs.mav.set_position_target_local_ned_send(tick, 2, 1, frame, mask, x, y, 0, 0, 0, 0, 0, 0, 0, 0, 0)


def echoes(msgs):
    return [(m.time_boot_ms, FRAME.to_cell(m.x, m.y)) for m in msgs if m.get_type() == "POSITION_TARGET_LOCAL_NED"]


def test_heartbeat_arming_and_targets(link):
    rover, body, gcs = link
    gcs.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)
    got = exchange(rover, gcs)
    beats = [m for m in got if m.get_type() == "HEARTBEAT"]
    assert beats and beats[-1].type == mav.MAV_TYPE_GROUND_ROVER and not beats[-1].base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    target(gcs, 0, 1)  # disarmed: not taken, the echo is where it stands
    assert echoes(exchange(rover, gcs)) == [(0, 0)] and body.pose() == 0
    gcs.mav.command_long_send(2, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    got = exchange(rover, gcs)
    acks = [m for m in got if m.get_type() == "COMMAND_ACK"]
    assert acks and acks[0].result == mav.MAV_RESULT_ACCEPTED and rover.armed
    target(gcs, 1, 1)
    got = exchange(rover, gcs)
    assert echoes(got) == [(1, 1)] and body.pose() == 1
    pos = [m for m in got if m.get_type() == "LOCAL_POSITION_NED"][-1]
    assert (pos.x, pos.y) == FRAME.to_metres(1)
    target(gcs, 1, 1)  # the same tick again: echoed, not executed
    target(gcs, 0, 2)  # an older tick: refused
    got = exchange(rover, gcs)
    assert (1, 1) in echoes(got) and rover.executed == [(1, 1)] and body.moves == 1


def test_a_stale_tick_long_gone_is_refused(link):
    rover, body, gcs = link
    rover.armed = True
    for k in range(10):
        target(gcs, k, 0)  # waits, ticks 0..9, one at a time
        exchange(rover, gcs, 0.03)
    target(gcs, 0, 1)  # tick 0 again, long past (no longer remembered): stale, not a new tick
    exchange(rover, gcs)
    assert rover.last_tick == 9 and body.pose() == 0 and rover.refused == 1


def test_wrong_frame_or_mask_is_refused(link):
    rover, body, gcs = link
    rover.armed = True
    target(gcs, 0, 1, frame=mav.MAV_FRAME_BODY_NED)
    target(gcs, 1, 1, mask=0)
    exchange(rover, gcs)
    assert rover.refused == 2 and rover.executed == [] and body.pose() == 0


def test_a_target_sent_before_the_last_step_ends_is_taken_next():
    """A GCS judges arrival by position within a tolerance, so the next
    target can come while the body ends its step: the rover takes it next
    (it used to refuse it, busy, and echo the cell it started from: a HAL
    under load then gave the move up, blocked)."""
    port = free_udp_port()
    body = FreeBody(1, 0, FRAME, speed=5.0)  # a step of 200 ms
    rover = MavlinkRover(1, f"udpin:127.0.0.1:{port}", body, FRAME, heartbeat_ms=20, position_ms=20)
    gcs = connect(f"udpout:127.0.0.1:{port}", GCS_SYSID, None)
    try:
        rover.armed = True
        target(gcs, 0, 1)
        got = exchange(rover, gcs, 0.05)
        assert body.move is not None and body.pose() == 0  # under way
        target(gcs, 1, 2)
        got += exchange(rover, gcs, 0.05)
        assert body.move is not None and rover.next == (1, 2)  # taken, next
        got += exchange(rover, gcs, 0.6)
        assert rover.executed == [(0, 1), (1, 2)] and body.pose() == 2 and rover.refused == 0
        assert echoes(got) == [(0, 1), (1, 2)]
    finally:
        gcs.close()
        rover.close()
