"""sim_backend.can_robot: the firmware emulator, fed raw DBC frames on a
virtual bus: a seq executes at most once, in serial order, one command at
a time; EStop; heartbeat and pose."""

import itertools
import os
import time

import pytest

from hal import can_frames as cf
from hal.frame import CellFrame
from sim_backend.body import FreeBody
from sim_backend.can_robot import CanRobot
from sim_backend.robot_faults import FaultPlan

pytestmark = pytest.mark.hil
FRAME = CellFrame(5, 5)
_n = itertools.count()


@pytest.fixture
def rig():
    name = f"virtual:can-emu-{os.getpid()}-{next(_n)}"
    host = cf.open_bus(name)
    body = FreeBody(2, 0, FRAME, speed=100.0)
    robot = CanRobot(2, cf.open_bus(name, 2, "robot"), body, FRAME, FaultPlan(), heartbeat_ms=10)
    yield host, robot, body
    host.shutdown()
    robot.bus.shutdown()


def frames(host, robot, seconds=0.05):
    """Frames for ``seconds``, and on while a move is under way (bounded: a loaded machine)."""
    out, end, limit = [], time.monotonic() + seconds, time.monotonic() + 5
    while time.monotonic() < end or (robot.current is not None and not robot.stalled and time.monotonic() < limit):
        robot.step()
        m = host.recv(0.001)
        while m is not None:
            d = cf.decode(m)
            if d and d[1] == 2:
                out.append(d)
            m = host.recv(0.0)
    return out


def statuses(got):
    return [(s["Seq"], s["Status"], s["Cell"]) for n, _, s in got if n == "MoveStatus"]


def move(host, seq, tick, cell, robot=2):
    host.send(cf.encode("MoveCmd", robot, Seq=seq, Tick=tick, Cell=cell))


def test_a_seq_executes_once_and_a_repeat_gets_its_status(rig):
    host, robot, body = rig
    move(host, 10, 0, 1)
    assert statuses(frames(host, robot)) == [(10, cf.ACCEPTED, 0), (10, cf.DONE, 1)]
    move(host, 10, 0, 1)  # repeated
    move(host, 9, 0, 2)  # older
    assert statuses(frames(host, robot)) == [(10, cf.DONE, 1)]
    assert body.moves == 1 and robot.repeats == 2 and body.pose() == 1


def test_one_command_at_a_time(rig):
    host, robot, body = rig
    body.speed = 4.0  # a 250 ms move
    move(host, 1, 0, 1)
    move(host, 2, 1, 2)
    got = statuses(frames(host, robot))
    assert (1, cf.ACCEPTED, 0) in got and (2, cf.REFUSED, 0) in got
    assert robot.last_seq == 1 and [e[0] for e in robot.executed] == [1]


def test_frames_of_other_robots_are_ignored(rig):
    host, robot, body = rig
    move(host, 1, 0, 1, robot=3)
    frames(host, robot)
    assert robot.executed == [] and body.pose() == 0


def test_estop_stops_and_refuses(rig):
    host, robot, body = rig
    host.send(cf.encode("EStop", 2, Engage=1))
    move(host, 1, 0, 1)
    got = frames(host, robot)
    assert statuses(got) == [(1, cf.REFUSED, 0)]
    beats = [s for n, _, s in got if n == "Heartbeat"]
    assert beats and beats[-1]["State"] == cf.ESTOPPED and beats[-1]["FaultCode"] == cf.F_ESTOP
    assert [s["FaultCode"] for n, _, s in got if n == "Fault"] == [cf.F_ESTOP]
    host.send(cf.encode("EStop", 2, Engage=0))
    move(host, 2, 0, 1)  # seq 1 was never executed: 2 is new and is
    assert statuses(frames(host, robot))[-1] == (2, cf.DONE, 1)


def test_heartbeat_and_pose(rig):
    host, robot, body = rig
    move(host, 40, 3, 5)
    got = frames(host, robot, 0.08)
    beat = [s for n, _, s in got if n == "Heartbeat"][-1]
    pose = [s for n, _, s in got if n == "Pose"][-1]
    assert (beat["LastSeq"], beat["HasSeq"], beat["State"]) == (40, 1, cf.IDLE)
    assert pose["Cell"] == 5 and (pose["X"], pose["Y"]) == FRAME.to_metres(5)
    assert robot.executed == [(40, 3, 5)]


def test_tick_unwraps_past_24_bits(rig):
    host, robot, body = rig
    robot.last_tick = cf.TICK_MOD - 1
    move(host, 1, 0, 0)
    frames(host, robot)
    assert robot.executed == [(1, cf.TICK_MOD, 0)]


def test_holds_while_the_host_is_silent(rig):
    host, robot, body = rig
    robot.host_timeout_ms = 100
    host.send(cf.encode("HostBeat", 2, Counter=1))
    frames(host, robot, 0.02)
    time.sleep(0.15)  # the host goes quiet
    move(host, 1, 0, 1)
    got = frames(host, robot)
    assert statuses(got) == [(1, cf.REFUSED, 0)] and body.pose() == 0
    beat = [s for n, _, s in got if n == "Heartbeat"][-1]
    assert (beat["State"], beat["FaultCode"]) == (cf.FAULTED, cf.F_LINK)
    assert [s["FaultCode"] for n, _, s in got if n == "Fault"] == [cf.F_LINK]  # said once
    host.send(cf.encode("HostBeat", 2, Counter=2))  # back: it resumes
    move(host, 2, 0, 1)
    assert statuses(frames(host, robot))[-1] == (2, cf.DONE, 1)


def test_a_robot_never_told_of_a_host_does_not_hold(rig):
    host, robot, body = rig
    robot.host_timeout_ms = 10
    time.sleep(0.05)
    move(host, 1, 0, 1)
    assert statuses(frames(host, robot))[-1] == (1, cf.DONE, 1)
