"""recorder.py: a logger per port, the parts merged into one lcm-logger log."""

from __future__ import annotations

import lcm

from dirac.runtime.recorder import logger_urls, merge_logs


def write(path, events):
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for t, ch, data in events:
        log.write_event(t, ch, data)
    log.close()


def read(path):
    log = lcm.EventLog(str(path), "r")
    out = [(e.timestamp, e.channel, e.data) for e in log]
    log.close()
    return out


def test_one_url_without_zone_ports_else_every_port_of_the_plan():
    assert logger_urls("udpm://239.255.76.67:7667?ttl=0", 9) == ["udpm://239.255.76.67:7667?ttl=0"]
    assert logger_urls("tcpq://127.0.0.1:7700", 9) == ["tcpq://127.0.0.1:7700"]
    urls = logger_urls("udpm://239.255.76.67:7667?ttl=0&zone_ports=1", 2)
    assert urls == [f"udpm://239.255.76.67:{p}?ttl=0" for p in range(7667, 7667 + 4 + 128 + 2 * 3)]


def test_parts_merge_in_receive_time_order_ties_by_part_then_own_order(tmp_path):
    a, b, out = tmp_path / "a.lcm", tmp_path / "b.lcm", tmp_path / "run.log"
    write(a, [(10, "DIRAC_Z3_LEADER", b"1"), (30, "DIRAC_Z3_LEADER", b"3"), (30, "DIRAC_Z3_LEADER", b"4")])
    write(b, [(5, "DIRAC_Z0_TICK_ACK", b"0"), (30, "DIRAC_Z0_TICK_ACK", b"5"), (40, "DIRAC_Z0_TICK_ACK", b"6")])
    assert merge_logs([a, b], out) == (6, [])
    assert [d for _, _, d in read(out)] == [b"0", b"1", b"3", b"4", b"5", b"6"]
    assert read(out)[0] == (5, "DIRAC_Z0_TICK_ACK", b"0")


def test_a_port_nothing_was_said_on_adds_nothing(tmp_path):
    a, out = tmp_path / "a.lcm", tmp_path / "out" / "run.log"  # (its folder made, as lcm-logger makes it)
    write(a, [(1, "X", b"x")])
    (tmp_path / "empty.lcm").write_bytes(b"")
    assert merge_logs([a, tmp_path / "empty.lcm", tmp_path / "never.lcm"], out) == (1, [])
    assert read(out) == [(1, "X", b"x")]


def test_a_part_cut_off_mid_event_keeps_what_is_whole_and_says_so(tmp_path):
    a, out = tmp_path / "a.lcm", tmp_path / "run.log"
    write(a, [(1, "X", b"x" * 100), (2, "Y", b"y" * 100)])
    a.write_bytes(a.read_bytes()[:-50])  # a logger killed mid-write
    merged = merge_logs([a], out)
    assert merged.events == 1 and read(out) == [(1, "X", b"x" * 100)]
    assert len(merged.truncated) == 1 and str(a) in merged.truncated[0]
