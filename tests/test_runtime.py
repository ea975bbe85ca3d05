"""The runtime's pieces that run in one process: the world's
HAL server (a repeated seq executed at most once), the launcher's URL rules,
a status file rewritten in place."""

from __future__ import annotations

import json

import dirac_msgs as m
import pytest

from dirac.runtime.launcher import resolve_url
from dirac.runtime.loop import InPlace
from dirac.runtime.world import WorldServer
from dirac.world.maps import load_paper_map
from hal.sim import CMD_CHANNEL
from sim_backend.world import World

FB = m.hal_feedback_t


def cmd(robot: int, seq: int, tick: int, cell: int, kind: int = m.hal_command_t.MOVE) -> bytes:
    c = m.hal_command_t()
    c.robot_id, c.seq, c.tick, c.kind, c.from_cell, c.to_cell = robot, seq, tick, kind, -1, cell
    return c.encode()


def statuses(out) -> list[tuple[int, int, int]]:
    return [(f.seq, f.status, f.cell) for f in (FB.decode(p.data) for p in out)]


def test_world_server_executes_a_seq_once():
    grid = load_paper_map()
    start = int(grid.free_cells()[0])
    nxt = next(c for c in (start + 1, start + grid.width) if grid.is_free(c))
    srv = WorldServer(World(grid, {0: start}, step_ms=100.0), 9)
    srv._last_poll = []
    assert statuses(srv.handle(CMD_CHANNEL, cmd(0, 1, -1, -1, m.hal_command_t.STOP), 0.0)) == [(1, FB.POSE, start)]
    assert statuses(srv.handle(CMD_CHANNEL, cmd(0, 5, 0, nxt), 0.0)) == [(5, FB.ACCEPTED, start)]
    assert statuses(srv.handle(CMD_CHANNEL, cmd(0, 5, 0, nxt), 10.0)) == [(5, FB.ACCEPTED, start)]  # a repeat
    assert srv.next_deadline() == 100.0
    assert statuses(srv.on_timer(100.0)) == [(5, FB.DONE, nxt)]
    assert statuses(srv.handle(CMD_CHANNEL, cmd(0, 5, 0, nxt), 150.0)) == [(5, FB.DONE, nxt)]  # answered, not redone
    assert statuses(srv.handle(CMD_CHANNEL, cmd(0, 4, 0, nxt), 150.0)) == []  # older: ignored
    assert srv.world.log() == [(0, 0, start, nxt)] and srv.repeats == 3
    assert srv.handle(CMD_CHANNEL, b"garbage", 160.0) == [] and srv.bad == 1


def test_launch_url_rules():
    assert resolve_url(None, True)[0].startswith("udpm://")
    assert resolve_url(None, False)[0].startswith("tcpq://127.0.0.1:")
    with pytest.raises(ValueError, match="--isolate"):
        resolve_url("udpm://239.255.76.67:7667?ttl=0", False)
    with pytest.raises(ValueError):
        resolve_url("memq://", True)


def test_a_launch_with_zone_ports_records_every_port(tmp_path):
    """An isolated launch puts channels on ports by audience (the default):
    its --record runs a logger on every port of the plan (transport/ports.py:
    4 fleet-wide, one per robot's HAL feedback up to 128, 3 per zone)."""
    from dirac.cli import build_parser
    from dirac.cli.launch import spec_of
    from dirac.runtime.launcher import Launch, LaunchConfig

    spec = spec_of(build_parser().parse_args(["launch", "--agents", "2", "--jobs", "1", "--zones", "2x2"]))
    launch = Launch(LaunchConfig(spec, isolate=True, record=str(tmp_path / "run.log"), run_dir=tmp_path))
    assert "zone_ports=1" in launch.url
    ports = [*range(7667, 7667 + 4 + 2), *range(7667 + 132, 7667 + 132 + 3 * 4)]
    assert [u for u, _ in launch.record_parts] == [f"udpm://239.255.76.67:{p}?ttl=0" for p in ports]
    one = Launch(LaunchConfig(spec, isolate=True, lcm_url="udpm://239.255.76.67:7667?ttl=0",
                              record=str(tmp_path / "one.log"), run_dir=tmp_path / "one"))
    assert [u for u, _ in one.record_parts] == ["udpm://239.255.76.67:7667?ttl=0"]

def test_a_record_that_cannot_be_written_is_said_not_raised(tmp_path):
    """The parts are merged in the launch's finally: a failure there must not
    hide the run's own error, so it is reported, and the parts kept."""
    from dirac.cli import build_parser
    from dirac.cli.launch import spec_of
    from dirac.runtime.launcher import Launch, LaunchConfig

    spec = spec_of(build_parser().parse_args(["launch", "--agents", "2", "--jobs", "1", "--zones", "2x2"]))
    (tmp_path / "a-file").write_text("")
    said = []
    launch = Launch(LaunchConfig(spec, isolate=True, record=str(tmp_path / "a-file" / "run.log"),
                                 run_dir=tmp_path / "run"), progress=said.append)
    launch._merge_record()
    assert launch.recorded is None and len(said) == 1 and "not written" in said[0] and "a-file" in said[0]


def test_a_batchs_subscriptions_take_effect_before_its_messages_go_out():
    """A robot's tick ack lets a zone it just entered open the round whose
    tick it must hear: the batch's Subscribe is applied before its Publish
    (memq loops a publish back to the bus's own subscriptions at once, so the
    order shows: subscribed after, the message would be missed)."""
    from dirac.protocol.io import Publish, Subscribe
    from dirac.runtime.clock import Clock
    from dirac.runtime.loop import Runtime
    from dirac.transport import open_transport

    bus = open_transport("memq://")
    rt = Runtime("t", machine=None, bus=bus, clock=Clock())
    t = m.tick_t()
    t.tick = 7
    rt.apply([Publish("DIRAC_Z0_GLOBAL_TICK", t.encode()), Subscribe("DIRAC_Z0_GLOBAL_TICK")])
    got = bus.receive(0.5)
    assert [(r.channel, m.tick_t.decode(r.data).tick) for r in got] == [("DIRAC_Z0_GLOBAL_TICK", 7)]
    bus.close()


def test_a_status_rewritten_in_place_reads_as_the_latest(tmp_path):
    f = tmp_path / "agent-3.status.json"
    f.write_text("stale from a run before")
    st = InPlace(f)
    for obj in ({"tick": 9, "leads": [1, 2, 3]}, {"tick": 10}, {"tick": 11, "leads": []}):
        st.write(json.dumps(obj).encode())
        assert json.loads(f.read_text()) == obj
    assert f.stat().st_size == len(json.dumps({"tick": 9, "leads": [1, 2, 3]}))
