"""A robot's stable storage: the newest value of each key survives a restart,
a torn record and a kill -9 in the middle of a write (the old value or the new
one, never neither), and a value larger than its slots."""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time

from hypothesis import given, settings
from hypothesis import strategies as st

from dirac.runtime.store import HEAD, MIN_SLOT, StateDir, records


def test_round_trip_and_restart(tmp_path):
    s = StateDir(tmp_path / "r1")
    s.write("vote", (3, 7))
    s.write("zone/4", {"tick": 9})
    s.write("vote", (4, 7))
    s.close()
    (tmp_path / "r1" / "junk.slots").write_bytes(b"not a slot file")
    again = StateDir(tmp_path / "r1")
    assert again.load() == {"vote": (4, 7), "zone/4": {"tick": 9}}
    assert [again.bump(), again.bump()] == [0, 1]


def test_a_write_keeps_the_file_size_and_the_previous_record(tmp_path):
    s = StateDir(tmp_path)
    for v in range(5):
        s.write("agent", v)
    f = tmp_path / "agent.slots"
    assert f.stat().st_size == 2 * MIN_SLOT
    assert [seq for seq, _ in records(f.read_bytes())] == [5, 4]


def test_a_torn_record_falls_back_to_the_one_before(tmp_path):
    s = StateDir(tmp_path)
    s.write("agent", "old")
    s.write("agent", "new")  # sequence 2: the first slot
    s.close()
    f = tmp_path / "agent.slots"
    body = bytearray(f.read_bytes())
    body[HEAD.size + 3] ^= 0xFF  # a byte of the new record's payload
    f.write_bytes(bytes(body))
    assert StateDir(tmp_path).load() == {"agent": "old"}


def test_a_restart_writes_beside_the_newest_not_over_it(tmp_path):
    s = StateDir(tmp_path)
    s.write("vote", 1)
    s.write("vote", 2)
    s.close()
    again = StateDir(tmp_path)
    again.write("vote", 3)
    again.close()
    assert [seq for seq, _ in records((tmp_path / "vote.slots").read_bytes())] == [3, 2]
    assert StateDir(tmp_path).load() == {"vote": 3}


def test_a_value_larger_than_its_slot_grows_the_file(tmp_path):
    s = StateDir(tmp_path)
    s.write("zone/0", "small")
    big = "x" * (3 * MIN_SLOT)
    s.write("zone/0", big)
    size = (tmp_path / "zone%2F0.slots").stat().st_size
    assert size >= 2 * (3 * MIN_SLOT + HEAD.size)
    s.write("zone/0", "small again")
    s.close()
    assert StateDir(tmp_path).load() == {"zone/0": "small again"}
    assert (tmp_path / "zone%2F0.slots").stat().st_size == size


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["vote", "agent", "zone/3"]), st.integers(0, 3 * MIN_SLOT), st.booleans()),
                min_size=1, max_size=25))
def test_load_is_the_last_value_written_through_restarts(tmp_path_factory, ops):
    path = tmp_path_factory.mktemp("store")
    s, last = StateDir(path, fsync=False), {}
    for n, (key, size, restart) in enumerate(ops):
        value = (n, "v" * size)
        s.write(key, value)
        last[key] = value
        if restart:
            s.close()
            s = StateDir(path, fsync=False)
    s.close()
    assert StateDir(path).load() == last


WRITER = """
import sys
from dirac.runtime.store import StateDir
s = StateDir(sys.argv[1])
n = int(sys.argv[2])
while True:
    n += 1
    s.write("counter", (n, "p" * (n % 3000)))
    print(n, flush=True)
"""


def test_kill_9_mid_write_leaves_the_old_value_or_the_new(tmp_path):
    """A real writer killed at seeded random moments, 6 times: each time the
    value read back is the last one it confirmed or the one after."""
    rng = random.Random(7)
    start = 0
    for _ in range(6):
        p = subprocess.Popen([sys.executable, "-c", WRITER, str(tmp_path), str(start)],
                             stdout=subprocess.PIPE, text=True)
        try:
            confirmed = int(p.stdout.readline())  # it runs
            time.sleep(rng.uniform(0.0, 0.05))
        finally:
            p.send_signal(signal.SIGKILL)
            rest = p.communicate(timeout=10)[0].split()
        confirmed = int(rest[-1]) if rest else confirmed
        got = StateDir(tmp_path).load()["counter"]
        assert got[0] in (confirmed, confirmed + 1)
        assert got[1] == "p" * (got[0] % 3000)
        start = got[0]
