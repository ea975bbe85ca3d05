"""The Cyclone DDS transport: ROS 2 names, IDL twins that match the LCM types,
exact bytes in one process and between two, subscriptions honoured, bad input
counted. Loopback configuration, a domain id of this test run's own."""

from __future__ import annotations

import os
import select
import subprocess
import sys
import time
from collections import defaultdict

import pytest

import dirac_msgs
from dirac.protocol import wire

try:
    from cyclonedds.idl import types as t

    from dirac.transport import dds, dds_types, open_transport
    from dirac.transport.base import TransportError
except Exception as e:  # the wheel's C library cannot load here
    pytest.skip(f"cyclonedds cannot load: {e}", allow_module_level=True)

from dirac_traffic import all_types, every_type_traffic, synthetic

DOMAIN = 100 + os.getpid() % 100  # not the default 0, nor another test run's
URL = f"dds://?domain={DOMAIN}"
SCALAR = {"int8_t": t.int8, "int16_t": t.int16, "int32_t": t.int32, "int64_t": t.int64, "byte": t.byte,
          "boolean": bool, "float": t.float32, "double": t.float64, "string": str}


def by_channel(msgs):
    out = defaultdict(list)
    for channel, data in msgs:
        out[channel].append(data)
    return dict(out)


def collect(tr, n: int, timeout_s: float = 5.0):
    got, end = [], time.monotonic() + timeout_s
    while len(got) < n and time.monotonic() < end:
        got += tr.receive(0.2)
    return got


def wait_matched(pub, channels, n: int = 1, timeout_s: float = 5.0) -> None:
    end = time.monotonic() + timeout_s
    for ch in channels:
        while pub.readers_matched(ch) < n:
            assert time.monotonic() < end, f"{ch}: no reader matched in {timeout_s} s"
            time.sleep(0.01)


# -- names and types (no network)

def test_type_names_are_ros2_style():
    assert dds_types.idl_type("agent_state_t").idl.__idl_typename__ == "dirac_msgs::msg::dds_::AgentState_"
    assert dds_types.idl_type("super_vote_request_t").idl.__idl_typename__ == "dirac_msgs::msg::dds_::SuperVoteRequest_"
    names = {dds_types.idl_type(n).idl.__idl_typename__ for n in all_types()}
    assert len(names) == len(all_types())
    assert dds_types.RawMessage.__idl_typename__ not in names


@pytest.mark.parametrize("name", all_types())
def test_idl_struct_matches_lcm_field_for_field(name):
    """Every LCM field, in order, with its IDL type; count fields dropped (sequences carry them)."""
    cls = getattr(dirac_msgs, name)
    counts = {d[0] for d in cls.__dimensions__ if d and isinstance(d[0], str)}
    expected = {}
    for field, ty, dims in zip(cls.__slots__, cls.__typenames__, cls.__dimensions__):
        if field in counts:
            continue
        elem = dds_types.idl_type(ty.split(".")[1]).idl if ty.startswith("dirac_msgs.") else SCALAR[ty]
        if dims:
            elem = t.array[elem, dims[0]] if isinstance(dims[0], int) else t.sequence[elem]
        expected[field] = elem
    idl = dds_types.idl_type(name).idl
    assert list(idl.__annotations__) == list(expected)
    for field, ann in expected.items():
        assert repr(idl.__annotations__[field]) == repr(ann), field


def test_topic_names_and_bijection():
    assert dds_types.route("DIRAC_Z4_DB_UPDATE").topic == "rt/dirac/zone_4/db_update"
    assert dds_types.route("DIRAC_Z4_LEADER").topic == "rt/dirac/zone_4/leader"
    assert dds_types.route("DIRAC_Z4_JOBS").topic == "rt/dirac/zone_4/jobs"
    assert dds_types.route("DIRAC_SUPER_VOTE_REQUEST").topic == "rt/dirac/super_vote_request"
    assert dds_types.route("DIRAC_HAL_FB_12").topic == "rt/dirac/raw/DIRAC_HAL_FB_12"
    assert dds_types.route("DIRAC_Z04_DB_UPDATE").type is None  # not canonical: raw, so it maps back
    channels = [ch for z in (0, 1, 4, 9, 10, 99, 1234) for ch in wire.zone_channels(z)]
    channels += list(wire.GLOBAL_TOPICS) + ["DIRAC_HAL_CMD", "DIRAC_HAL_FB_0", "DIRAC_Z04_DB_UPDATE", "OTHER"]
    topics = [dds_types.route(ch).topic for ch in channels]
    assert len(set(topics)) == len(channels)
    assert [dds_types.channel_of(tp) for tp in topics] == channels
    for ch in channels:
        r = dds_types.route(ch)
        assert (r.type is None) == (dds_types.typed(ch) is None)
        if r.type is not None:
            assert r.type.lcm is wire.type_of(ch)


@pytest.mark.parametrize("topic", ["rt/dirac/zone_4/DB_UPDATE", "rt/dirac/zone_04/db_update", "rt/dirac/zone_x/db_update",
                                   "rt/dirac/zone_4/job", "rt/dirac/ELECTION", "rt/dirac/raw/DIRAC_ELECTION",
                                   "rt/dirac/raw/a b", "rt/dirac/raw/", "rt/other/jobs", "dirac/jobs"])
def test_foreign_topics_have_no_channel(topic):
    with pytest.raises(dds_types.MappingError):
        dds_types.channel_of(topic)


def test_samples_round_trip_to_the_same_bytes():
    for channel, data in every_type_traffic():
        r = dds_types.route(channel)
        sample = r.to_sample(data)
        again = type(sample).deserialize(sample.serialize())
        assert r.to_bytes(again) == data, channel


def test_samples_that_map_to_no_lcm_message():
    snap = dds_types.route("DIRAC_Z4_SNAPSHOT")
    sample = snap.to_sample(synthetic("zone_snapshot_t").encode())
    sample.dead_cells = sample.dead_cells[:-1]  # n_dead sizes both dead and dead_cells
    with pytest.raises(dds_types.MappingError):
        snap.to_bytes(sample)
    ack = dds_types.route("DIRAC_Z4_STATE_ACK")
    sample = ack.to_sample(synthetic("state_ack_t").encode())
    sample.digest = sample.digest[:31]
    with pytest.raises(dds_types.MappingError):
        ack.to_bytes(sample)


def test_qos_table_in_docstring_is_the_profile():
    kinds = set(wire.ZONE_TOPICS) | set(wire.GLOBAL_TOPICS) | {"RAW"}
    assert set(dds.PROFILE) == kinds
    rows = {line.split()[0]: line.split()[1:3] for line in dds.__doc__.splitlines()
            if line.strip() and line.split()[0] in kinds}
    for kind, (reliable, depth) in dds.PROFILE.items():
        assert rows[kind] == ["reliable" if reliable else "best_effort", str(depth)], kind


@pytest.mark.parametrize("url", ["dds://?domain=300", "dds://?domain=x", "dds://host", "dds://?colour=red",
                                 "dds://?config=lan", "dds://?late_ms=-1", "udpm://?domain=1"])
def test_bad_urls(url):
    with pytest.raises(TransportError):
        dds.parse_url(url)


def test_url_options():
    assert dds.parse_url("dds://") == (0, "loopback", 0)
    assert dds.parse_url("dds://?domain=7&config=env&late_ms=500") == (7, "env", 500)


# -- one process

@pytest.fixture
def pair():
    a, b = open_transport(URL), open_transport(URL)
    yield a, b
    a.close()
    b.close()


def test_every_message_type_exact_in_one_process(pair):
    a, b = pair
    traffic = every_type_traffic()
    channels = sorted({ch for ch, _ in traffic})
    for ch in channels:
        b.subscribe(ch)
    wait_matched(a, channels)
    for ch, data in traffic:
        a.publish(ch, data)
    got = collect(b, len(traffic))
    assert by_channel(got) == by_channel(traffic)
    assert a.stats.published == len(traffic) and b.stats.received == len(traffic)
    assert a.stats.sent == b.stats.heard == {ch: len(d) for ch, d in by_channel(traffic).items()}
    assert not a.stats.dropped and not b.stats.dropped
    assert a.receive() == []  # a subscribed to nothing


def test_subscribe_and_unsubscribe_are_honoured(pair):
    a, b = pair
    tick, state = wire.zone_channel(4, "GLOBAL_TICK"), wire.zone_channel(4, "DB_UPDATE")
    t_data, s_data = synthetic("tick_t").encode(), synthetic("agent_state_t").encode()
    b.subscribe(tick)
    b.subscribe(tick)  # idempotent
    wait_matched(a, [tick])
    a.publish(state, s_data)  # nobody listens
    a.publish(tick, t_data)
    assert collect(b, 1) == [(tick, t_data)]
    b.unsubscribe(tick)
    b.unsubscribe(tick)
    b.subscribe(state)
    wait_matched(a, [state])
    a.publish(tick, t_data)
    a.publish(state, s_data)
    assert collect(b, 2, timeout_s=1.0) == [(state, s_data)]


def test_own_messages_come_back_as_over_lcm(pair):
    """udpm and memq deliver a publisher's own messages to its subscriptions: so does DDS
    (a leader is a member of its zone too)."""
    a, _ = pair
    ch, data = wire.zone_channel(2, "GLOBAL_TICK"), synthetic("tick_t").encode()
    a.subscribe(ch)
    a.publish(ch, data)
    assert collect(a, 1) == [(ch, data)]


def test_fileno_is_readable_when_something_is_waiting(pair):
    a, b = pair
    ch = "DIRAC_Z4_JOBS"
    b.subscribe(ch)
    wait_matched(a, [ch])
    assert select.select([b.fileno()], [], [], 0.05)[0] == []
    a.publish(ch, synthetic("job_t").encode())
    assert select.select([b.fileno()], [], [], 5.0)[0] == [b.fileno()]
    assert len(b.receive()) == 1
    assert select.select([b.fileno()], [], [], 0.05)[0] == []


def test_bad_input_is_counted_not_raised(pair):
    a, b = pair
    ch = wire.zone_channel(4, "SNAPSHOT")
    b.subscribe(ch)
    wait_matched(a, [ch])
    good = synthetic("zone_snapshot_t").encode()
    wrong_fp = synthetic("tick_t").encode()
    for bad in (good[:-5], good + b"\0", wrong_fp, b"", b"\xff" * 40):
        a.publish(ch, bad)
    a.publish("not a channel!", good)
    assert a.stats.dropped == {"publish_payload": 5, "publish_channel": 1}
    # a foreign writer on the same topic, with a sample no LCM message has
    from cyclonedds.pub import DataWriter
    r = dds_types.route(ch)
    foreign = DataWriter(a._dp, a._topic(r), dds.qos(r.kind))
    sample = r.to_sample(good)
    sample.dead = sample.dead + [7]
    foreign.write(sample)
    a.publish(ch, good)
    assert collect(b, 1) == [(ch, good)]
    time.sleep(0.1)
    assert b.receive() == [] and b.stats.dropped == {"payload": 1}
    with pytest.raises(TransportError):
        b.subscribe("not a channel!")


@pytest.mark.parametrize("late_ms, pause_s, expected", [(0, 0.0, 0), (3000, 0.0, 1), (100, 0.4, 0)])
def test_late_ms_delivers_recent_writes_to_late_readers(late_ms, pause_s, expected):
    """Volatile by default (as LCM); with late_ms a reader matched after a write
    gets it while it is younger than late_ms; best-effort kinds stay volatile."""
    url = f"{URL}&late_ms={late_ms}"
    with open_transport(url) as a, open_transport(url) as b:
        tick, beat = wire.zone_channel(4, "GLOBAL_TICK"), wire.zone_channel(4, "HEARTBEAT")
        a.publish(tick, synthetic("tick_t").encode())
        a.publish(beat, synthetic("heartbeat_t").encode())
        time.sleep(pause_s)
        b.subscribe(tick)
        b.subscribe(beat)
        got = collect(b, 2, timeout_s=0.5)
        assert [ch for ch, _ in got] == [tick] * expected


def test_closed_transport():
    tr = open_transport(URL)
    tr.close()
    tr.close()
    with pytest.raises(TransportError):
        tr.publish("DIRAC_Z4_JOBS", synthetic("job_t").encode())


# -- two processes

PEER = r"""
import sys, time
from dirac.transport import open_transport
url, n, channels = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
tr = open_transport(url)
for ch in channels:
    tr.subscribe(ch)
end = time.monotonic() + 10
while not all(tr.writers_matched(ch) for ch in channels) and time.monotonic() < end:
    time.sleep(0.01)  # the publisher's writers exist already: wait until each reader knows its writer
print("ready", flush=True)
got, end = [], time.monotonic() + 15
while len(got) < n and time.monotonic() < end:
    got += tr.receive(0.2)
for ch, data in got:
    print(ch, data.hex(), flush=True)
tr.close()
"""


def test_every_message_type_exact_between_two_processes():
    traffic = every_type_traffic()
    channels = sorted({ch for ch, _ in traffic})
    pub = open_transport(URL)
    for ch in channels:
        pub.advertise(ch)
    peer = subprocess.Popen([sys.executable, "-c", PEER, URL, str(len(traffic)), *channels],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert peer.stdout.readline().strip() == "ready"
        wait_matched(pub, channels, timeout_s=10)
        for ch, data in traffic:
            pub.publish(ch, data)
        out, _ = peer.communicate(timeout=20)
    finally:
        pub.close()
        if peer.poll() is None:
            peer.kill()
            peer.wait()
    got = [(line.split()[0], bytes.fromhex(line.split()[1])) for line in out.splitlines()]
    assert by_channel(got) == by_channel(traffic)
