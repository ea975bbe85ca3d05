"""hal.mavlink driving the ground-rover emulator over MAVLink 2 on UDP
127.0.0.1 (the rover runs in a thread of this process; the process test
runs it as its own process). Signed traffic reaches its cells; unsigned or
wrongly signed traffic is refused; each fault gives the expected outcome."""

import threading
import time

import pytest

from dirac.runtime.hal_links import free_udp_port
from hal import HalError, open_hal
from hal.frame import CellFrame
from hal.mavlink import F_LINK, F_STALL, MavlinkHal
from hal.mavlink_link import MavlinkError, load_key
from sim_backend.body import FreeBody
from sim_backend.mavlink_rover import MavlinkRover
from sim_backend.robot_faults import FaultPlan

pytestmark = pytest.mark.hil
FRAME = CellFrame(5, 5, cell_size=2.0)
KEY = bytes(range(32))
PATH = [1, 2, 2, 7, 12]


def eventually(cond, timeout_s=5.0) -> bool:
    """cond() within timeout_s (bounded; a loaded machine may be slow)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return cond()


class Rover:
    def __init__(self, key=KEY, faults=(), speed=100.0, **kw):
        self.port = free_udp_port()
        self.body = FreeBody(4, 0, FRAME, speed=speed)
        self.rover = MavlinkRover(4, f"udpin:127.0.0.1:{self.port}", self.body, FRAME, key=key,
                                  faults=FaultPlan.parse(list(faults)), heartbeat_ms=50, position_ms=50, **kw)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        end = time.monotonic() + 30  # bounded
        while not self.stop.is_set() and time.monotonic() < end:
            self.rover.step()
            time.sleep(0.001)

    def close(self):
        self.stop.set()
        self.thread.join(5)
        self.rover.close()


@pytest.fixture
def rovers():
    made = []

    def make(**kw):
        made.append(Rover(**kw))
        return made[-1]

    yield make
    for r in made:
        r.close()


def connect(rover, key=KEY, **kw):
    return MavlinkHal(4, f"mavlink:udpout:127.0.0.1:{rover.port}", frame=FRAME, key=key, **kw)


def pump(hal, seconds, until=lambda: False):
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end and not until():
        now = time.monotonic() * 1000
        hal.on_timer(now)
        out += hal.poll(now)
        time.sleep(0.001)
    return out


def drive(hal, path, per_move_s=2.0):
    hal.wait_pose(5.0)
    got = []
    for k, cell in enumerate(path):
        hal.command(k, cell, time.monotonic() * 1000)
        got += pump(hal, per_move_s, until=lambda: not hal.pending)
    return got


def triples(results):
    return [(r.tick, r.cell, r.ok) for r in results]


def test_signed_rover_reaches_its_cells(rovers):
    r = rovers()
    hal = connect(r)
    got = drive(hal, PATH)
    assert triples(got) == [(k, c, True) for k, c in enumerate(PATH)]
    assert r.rover.executed == list(enumerate(PATH)) and r.body.pose() == 12 and hal.pose() == 12
    assert r.rover.armed and hal.armed
    r.rover.battery = 57
    pump(hal, 0.2)
    assert hal.health() == (0.57, 0, True)  # SYS_STATUS battery, no fault, link up
    s, t = hal.signing(), r.rover.signing()
    assert s["goodsig_count"] > 0 and t["goodsig_count"] > 0
    assert s["badsig_count"] == s["unsigned_count"] == t["badsig_count"] == t["unsigned_count"] == 0
    hal.close()


def test_wrong_key_is_refused(rovers):
    r = rovers()
    hal = connect(r, key=bytes(32))
    with pytest.raises(HalError, match="HEARTBEAT"):
        hal.wait_pose(1.0)
    assert r.rover.signing()["badsig_count"] > 0 and hal.signing()["badsig_count"] > 0
    assert not r.rover.armed and r.rover.executed == []
    hal.close()


def test_unsigned_is_refused(rovers):
    r = rovers()
    hal = connect(r, key=None)
    assert hal.key is None
    with pytest.raises(HalError):
        hal.wait_pose(1.0)
    t = r.rover.signing()
    assert t["reject_count"] > 0 and t["goodsig_count"] == 0 and not r.rover.armed
    hal.close()


@pytest.mark.parametrize("fault", ["drop-rx:2", "dup-rx:2", "drop-tx:2", "dup-tx:2"])
def test_lost_or_repeated_message_never_doubles_a_move(rovers, fault):
    r = rovers(faults=[fault])
    hal = connect(r)
    got = drive(hal, PATH)
    assert triples(got) == [(k, c, True) for k, c in enumerate(PATH)]
    assert r.rover.executed == list(enumerate(PATH)) and r.body.moves == 4
    assert r.rover.faults.fired == [fault]
    hal.close()


def test_refused_target_is_a_failure_where_it_stands(rovers):
    r = rovers(faults=["refuse:2"])
    hal = connect(r)
    got = drive(hal, [1, 2, 6])
    assert triples(got) == [(0, 1, True), (1, 1, False), (2, 6, True)]
    hal.close()


def test_stall_is_a_fault_and_disarms(rovers):
    r = rovers(faults=["stall:2"])
    hal = connect(r, move_timeout_ms=300)
    got = drive(hal, [1, 2], per_move_s=1.0)
    assert triples(got) == [(0, 1, True)]
    assert hal.health().fault_code == F_STALL and hal.faulted
    pump(hal, 0.2)
    assert not r.rover.armed and r.body.pose() == 1
    hal.close()


def test_dead_link_is_a_fault_and_nothing_more_is_reported(rovers):
    r = rovers(faults=["die:2"])
    hal = connect(r, heartbeat_timeout_ms=300)
    got = drive(hal, [1, 2, 7], per_move_s=0.6)
    assert triples(got) == [(0, 1, True)]
    assert hal.health() == (1.0, F_LINK, False) and r.body.pose() == 1
    hal.close()


def test_gcs_failsafe_holds_the_rover(rovers):
    """The GCS goes silent mid-move: the rover finishes the step under way (a
    grid robot stops on a cell), disarms, and takes no target after."""
    r = rovers(speed=2.5, gcs_timeout_ms=700)  # a 0.8 s move
    hal = connect(r)
    hal.wait_pose(5.0)
    hal.command(0, 1, time.monotonic() * 1000)
    pump(hal, 0.1)
    hal.close()
    assert eventually(lambda: not r.rover.armed and r.body.move is None)
    assert r.body.pose() == 1
    gcs = connect(r, move_timeout_ms=60000)
    gcs.conn.mav.set_position_target_local_ned_send(1, 0, 0, 1, 3576, *FRAME.to_metres(2), 0, 0, 0, 0, 0, 0, 0, 0, 0)
    assert eventually(lambda: r.rover.refused == 1)
    assert r.rover.executed == [(0, 1)] and r.body.pose() == 1
    gcs.close()


def test_rearms_a_rover_its_failsafe_disarmed(rovers):
    """A HAL quiet for a while (an agent at the start barrier): the rover's
    failsafe disarms it; the first command arms it again, then moves."""
    r = rovers(gcs_timeout_ms=700)  # beyond the HAL's 500 ms GCS heartbeat
    hal = connect(r)
    hal.wait_pose(5.0)
    assert eventually(lambda: not r.rover.armed)
    pump(hal, 0.1)
    assert not hal.armed  # its heartbeat says so
    got = []
    for k, cell in enumerate(PATH):  # no wait_pose: the runtime just commands
        hal.command(k, cell, time.monotonic() * 1000)
        got += pump(hal, 2.0, until=lambda: not hal.pending)
    assert triples(got) == [(k, c, True) for k, c in enumerate(PATH)] and r.rover.armed
    hal.close()


def test_urls_and_keys():
    with pytest.raises(MavlinkError, match="127.0.0.1"):
        open_hal(1, "mavlink:udpout:10.0.0.1:14550", frame=FRAME)
    with pytest.raises(HalError):
        open_hal(1, "mavlink:udpout:127.0.0.1:14550")  # no frame
    for port in ("99999", "0"):
        with pytest.raises(MavlinkError, match=f"port {port} is not in 1..65535"):
            open_hal(1, f"mavlink:udpout:127.0.0.1:{port}", frame=FRAME)
    assert load_key("ab" * 32) == bytes([0xAB] * 32)
    with pytest.raises(MavlinkError):
        load_key(b"short")


def test_key_from_file_and_env(tmp_path, monkeypatch):
    f = tmp_path / "k"
    f.write_bytes(KEY)
    assert load_key(key_file=str(f)) == KEY
    monkeypatch.setenv("DIRAC_MAVLINK_KEY_FILE", str(f))
    assert load_key() == KEY
    monkeypatch.delenv("DIRAC_MAVLINK_KEY_FILE")
    monkeypatch.setenv("DIRAC_MAVLINK_KEY", KEY.hex())
    assert load_key() == KEY
    monkeypatch.delenv("DIRAC_MAVLINK_KEY")
    assert load_key() is None


@pytest.mark.parametrize("echo", ["boot", "none"])
def test_a_stock_autopilots_echo_or_none_still_drives_the_rover(rovers, echo):
    """An autopilot that stamps the echo with its own time, or sends none:
    the target is matched by its position, the move judged by
    LOCAL_POSITION_NED; each cell once, none believed before it is reached."""
    r = rovers(echo=echo)
    hal = connect(r)
    got = drive(hal, PATH)
    assert triples(got) == [(k, c, True) for k, c in enumerate(PATH)]
    assert r.rover.executed == list(enumerate(PATH)) and r.body.pose() == 12 and hal.pose() == 12


def test_an_unknown_echo_mode_is_refused():
    with pytest.raises(ValueError, match="echo"):
        MavlinkRover(4, "udpin:127.0.0.1:1", FreeBody(4, 0, FRAME), FRAME, echo="sometimes")
