"""hal.can driving the CAN firmware emulator on a python-can bus in one
process (``virtual``; ``socketcan`` on a real vcan0 when
DIRAC_TEST_SOCKETCAN names one, as python-can's CI gates it).

Each fault: the robot reaches its cells, executes every command at most
once, and the HAL reports only moves that happened."""

import itertools
import os
import time

import pytest

from hal import can_frames as cf
from hal import open_hal
from hal.can import CanHal
from hal.frame import CellFrame
from sim_backend.body import FreeBody
from sim_backend.can_robot import CanRobot
from sim_backend.robot_faults import FaultPlan

pytestmark = pytest.mark.hil
FRAME = CellFrame(5, 5)
_names = itertools.count()
PATH = [1, 2, 2, 7, 12]  # east, east, wait, south, south (from cell 0)


SOCKETCAN = os.environ.get("DIRAC_TEST_SOCKETCAN")  # e.g. vcan0 (after modprobe vcan)
BUS = {"kind": "virtual"}


@pytest.fixture(autouse=True, params=["virtual", "socketcan"])
def bus_kind(request):
    """Every test on python-can virtual, and again on real SocketCAN where one is named."""
    if request.param == "socketcan" and not SOCKETCAN:
        pytest.skip("real SocketCAN: set DIRAC_TEST_SOCKETCAN=vcan0 (no AF_CAN in this kernel)")
    BUS["kind"] = request.param
    yield request.param
    BUS["kind"] = "virtual"


def bus_name() -> str:
    if BUS["kind"] == "socketcan":
        return SOCKETCAN
    return f"virtual:hal-can-{os.getpid()}-{next(_names)}"


def pair(faults=(), bus=None, speed=50.0, **hal_kw):
    bus = bus or bus_name()
    body = FreeBody(3, 0, FRAME, speed=speed)
    robot = CanRobot(3, cf.open_bus(bus, 3, "robot"), body, FRAME, FaultPlan.parse(list(faults)), heartbeat_ms=20)
    hal = CanHal(3, bus, frame=FRAME, **hal_kw)
    return hal, robot, body


def pump(hal, robot, seconds: float, until=lambda: False):
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end and not until():
        robot.step()
        now = time.monotonic() * 1000
        hal.on_timer(now)
        out += hal.poll(now)
        if until():
            break
        time.sleep(0.001)
    return out


def drive(hal, robot, path, first_tick=0, per_move_s=2.0):
    pump(hal, robot, 2.0, until=lambda: hal.cell is not None and hal.last_heard > 0)
    results = []
    for k, cell in enumerate(path, start=first_tick):
        hal.command(k, cell, time.monotonic() * 1000)
        got = pump(hal, robot, per_move_s, until=lambda: not hal.pending)
        results += got + pump(hal, robot, 0.0)
    return results


@pytest.fixture(autouse=True)
def _close_buses(request):
    opened = []
    orig = cf.open_bus

    def track(*a, **k):
        b = orig(*a, **k)
        opened.append(b)
        return b

    cf.open_bus = track
    yield
    cf.open_bus = orig
    for b in opened:
        b.shutdown()


def cells_of(results):
    return [(r.tick, r.cell, r.ok) for r in results]


def test_spec_strings_pick_the_can_backend():
    hal = open_hal(3, bus_name(), frame=FRAME)
    assert isinstance(hal, CanHal) and hal.bus.channel_info
    hal.close()


def test_reaches_its_cells():
    hal, robot, body = pair()
    got = drive(hal, robot, PATH)
    assert cells_of(got) == [(k, c, True) for k, c in enumerate(PATH)]
    assert body.pose() == 12 and body.moves == 4 and hal.pose() == 12
    assert [e[1:] for e in robot.executed] == list(enumerate(PATH))
    pump(hal, robot, 0.1)  # the next Pose frame
    assert hal.xy == FRAME.to_metres(12)
    assert hal.health().link_ok and hal.health().fault_code == 0


@pytest.mark.parametrize("fault", ["drop-rx:2", "drop-tx:2", "dup-rx:2", "dup-tx:2", "drop-rx:1", "drop-tx:5"])
def test_lost_or_repeated_frame_never_doubles_a_move(fault):
    hal, robot, body = pair([fault])
    got = drive(hal, robot, PATH)
    assert cells_of(got) == [(k, c, True) for k, c in enumerate(PATH)]  # each outcome once
    assert [e[1:] for e in robot.executed] == list(enumerate(PATH))  # each command executed once
    assert body.moves == 4 and robot.faults.fired == [fault]
    if fault.startswith("drop"):
        assert hal.resent >= 1  # the retransmit recovered it
    else:
        assert robot.repeats + hal.repeats >= 1  # the repeat was recognised


def test_refused_move_is_a_failure_where_it_stands():
    hal, robot, body = pair(["refuse:2"])
    got = drive(hal, robot, [1, 2, 6])
    assert cells_of(got) == [(0, 1, True), (1, 1, False), (2, 6, True)]
    assert got[1].reason == "refused" and body.pose() == 6


def test_stalled_robot_is_faulty_and_no_outcome_is_believed():
    hal, robot, body = pair(["stall:2"], move_timeout_ms=300)
    got = drive(hal, robot, [1, 2], per_move_s=1.0)
    assert cells_of(got) == [(0, 1, True)]  # the stalled move never reported
    assert hal.faulted.startswith("move seq") and hal.health().fault_code == cf.F_STALL
    pump(hal, robot, 0.1)
    assert robot.estop and body.pose() == 1  # the HAL stopped it; it never moved
    hal.command(2, 6, time.monotonic() * 1000)  # a faulty robot is not driven
    assert pump(hal, robot, 0.3) == [] and body.pose() == 1 and len(robot.executed) == 1


def test_dead_link_is_a_fault_and_nothing_more_is_reported():
    hal, robot, body = pair(["die:2"], heartbeat_timeout_ms=150)
    got = drive(hal, robot, [1, 2, 7], per_move_s=0.6)
    assert cells_of(got) == [(0, 1, True)]
    assert hal.faulted == "heartbeat lost" and hal.health() == (1.0, cf.F_LINK, False)
    assert body.pose() == 1 and robot.dead


def test_stale_status_is_ignored():
    hal, robot, body = pair()
    drive(hal, robot, [1])
    # a MoveStatus DONE for an old seq and for one never sent: neither is believed
    hal._handle(cf.encode("MoveStatus", 3, Seq=hal.seq, Status=cf.DONE, Cell=2, Tick=1))
    hal._handle(cf.encode("MoveStatus", 3, Seq=(hal.seq + 7) % cf.SEQ_MOD, Status=cf.DONE, Cell=2, Tick=1))
    assert hal.poll(0.0) == [] and hal.repeats >= 2


def test_a_restarted_agent_continues_after_the_robots_last_seq():
    bus = bus_name()
    hal, robot, body = pair(bus=bus)
    drive(hal, robot, [1, 2])
    last = robot.last_seq
    hal.close()
    again = CanHal(3, bus, frame=FRAME)
    got = drive(again, robot, [7], first_tick=2)
    assert cells_of(got) == [(2, 7, True)] and again.seq == (last + 1) % cf.SEQ_MOD
    again.close()


def test_wait_pose_times_out_without_a_robot():
    hal = CanHal(3, bus_name(), frame=FRAME)
    with pytest.raises(OSError, match="no pose"):
        hal.wait_pose(0.2)
    hal.close()


def test_after_a_quiet_spell_the_robot_resumes():
    """An agent quiet at its start barrier: the robot holds meanwhile (no HostBeat),
    and the first command, preceded by a HostBeat, is executed."""
    hal, robot, body = pair()
    robot.host_timeout_ms = 100
    pump(hal, robot, 1.0, until=lambda: hal.cell is not None and hal.last_heard > 0)
    end = time.monotonic() + 0.3
    while time.monotonic() < end:  # the robot runs, the HAL does not
        robot.step()
        time.sleep(0.002)
    assert robot.host_lost(time.monotonic() * 1000)
    got = drive(hal, robot, [1, 2])
    assert cells_of(got) == [(0, 1, True), (1, 2, True)] and body.pose() == 2
