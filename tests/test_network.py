"""The simulated pub/sub network (dirac.sim.network).

Who gets a copy (subscribers only, ascending; the sender too when it is
subscribed), when (the delay range; self-delivery at the minimum), which
faults apply (loss at its rate, duplicates later, reordering, partitions),
determinism per seed, and the exact counters.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dirac.sim.network import Delivery, LinkModel, SimNetwork

DEFAULT = LinkModel()
FIXED = LinkModel(delay_ms=(2.0, 2.0))


def make(seed=0, link=DEFAULT, subs=(), channel="c"):
    net = SimNetwork(seed, link)
    for node in subs:
        net.subscribe(node, channel)
    return net


def test_delivers_to_subscribers_only_in_ascending_order():
    net = make(link=FIXED)
    for node in (5, -1, 3, 0):
        net.subscribe(node, "a")
    net.subscribe(9, "b")
    out = net.send(10.0, 7, "a", b"hi")
    assert out == [Delivery(12.0, n, "a", b"hi") for n in (-1, 0, 3, 5)]
    assert net.subscribers("a") == (-1, 0, 3, 5)
    assert net.subscribers("b") == (9,)
    assert net.subscribers("none") == ()
    assert net.send(0.0, 7, "none", b"x") == []


def test_subscribe_is_idempotent_and_the_cache_follows_changes():
    net = make(subs=(2, 1))
    first = net.subscribers("c")
    assert net.subscribers("c") is first  # cached
    net.subscribe(1, "c")
    assert net.subscribers("c") == (1, 2)
    net.subscribe(0, "c")
    assert net.subscribers("c") == (0, 1, 2)


def test_self_loopback_at_minimum_delay_never_lost():
    net = make(link=LinkModel(delay_ms=(1.0, 3.0), loss=1.0, dup=1.0, reorder=1.0), subs=(0, 1, 2))
    for k in range(50):
        out = net.send(float(k), 1, "c", b"x")
        assert out == [Delivery(k + 1.0, 1, "c", b"x")]


def test_unsubscribe_and_unsubscribe_all():
    net = make(link=FIXED, subs=(0, 1, 2))
    net.subscribe(1, "d")
    net.unsubscribe(1, "c")
    net.unsubscribe(1, "c")  # idempotent
    net.unsubscribe(8, "nowhere")
    assert [d.dst for d in net.send(0.0, 0, "c", b"")] == [0, 2]
    assert net.subscribers("d") == (1,)
    net.unsubscribe_all(2)
    net.unsubscribe_all(2)
    assert net.subscribers("c") == (0,)
    net.unsubscribe_all(1)
    assert net.subscribers("d") == ()
    assert net.send(0.0, 0, "d", b"") == []


def test_delays_within_bounds():
    net = make(seed=3, link=LinkModel(delay_ms=(1.5, 4.0)), subs=range(200))
    times = [d.time - 100.0 for _ in range(20) for d in net.send(100.0, -1, "c", b"x")]
    assert len(times) == 4000
    assert all(1.5 <= t <= 4.0 for t in times)
    assert min(times) < 1.6 and max(times) > 3.9  # the whole range is used
    # A fixed delay is exact.
    assert {d.time for d in make(link=FIXED, subs=range(10)).send(5.0, -1, "c", b"")} == {7.0}


def test_loss_one_drops_everything_but_self():
    net = make(link=LinkModel(loss=1.0), subs=range(10))
    out = net.send(0.0, 4, "c", b"x")
    assert [d.dst for d in out] == [4]
    assert net.stats.lost == 9
    assert net.send(0.0, -1, "c", b"x") == []
    assert net.stats.lost == 19


def test_loss_rate_is_binomial():
    n, p = 10_000, 0.3
    net = make(seed=11, link=LinkModel(loss=p), subs=range(100))
    got = sum(len(net.send(float(k), -1, "c", b"x")) for k in range(100))
    lost = n - got
    assert net.stats.lost == lost
    sd = math.sqrt(n * p * (1 - p))  # about 46
    assert abs(lost - n * p) < 5 * sd


def test_dup_delivers_a_later_second_copy():
    net = make(seed=2, link=LinkModel(dup=1.0), subs=(0, 1, 2, 3))
    out = net.send(0.0, 0, "c", b"x")
    by_dst: dict[int, list[float]] = {}
    for d in out:
        by_dst.setdefault(d.dst, []).append(d.time)
    assert by_dst[0] == [1.0]  # self: one copy
    for dst in (1, 2, 3):
        first, second = by_dst[dst]
        assert 1.0 <= first <= 3.0
        assert first + 1.0 <= second <= first + 3.0
    assert net.stats.duplicated == 3
    assert net.stats.deliveries == 7


def test_dup_rate_is_about_right():
    net = make(seed=5, link=LinkModel(dup=0.1), subs=range(100))
    got = sum(len(net.send(0.0, -1, "c", b"")) for _ in range(100))
    assert net.stats.duplicated == got - 10_000
    assert abs(net.stats.duplicated - 1000) < 5 * math.sqrt(10_000 * 0.1 * 0.9)


def test_reorder_can_invert_two_sends():
    def inversions(link, seed):
        net = make(seed=seed, link=link, subs=(1,))
        count = 0
        for k in range(200):
            (a,) = net.send(10.0 * k, 0, "c", b"a")
            (b,) = net.send(10.0 * k + 1.0, 0, "c", b"b")
            count += b.time < a.time
        return count

    assert inversions(LinkModel(delay_ms=(1.0, 1.0)), 0) == 0
    assert inversions(LinkModel(delay_ms=(1.0, 1.0), reorder=0.5, reorder_ms=20.0), 0) > 0
    net = make(link=LinkModel(delay_ms=(1.0, 1.0), reorder=1.0, reorder_ms=5.0), subs=range(500))
    extra = [d.time - 1.0 for d in net.send(0.0, -1, "c", b"")]
    assert all(0.0 <= e < 5.0 for e in extra) and max(extra) > 4.5


def test_partition_cuts_and_heals():
    net = make(link=FIXED, subs=(-1, 0, 1, 2, 3))
    net.partition([{0, 1}, [2]])  # -1 and 3 are named nowhere: one more group
    assert net.reachable(0, 1) and net.reachable(-1, 3) and net.reachable(2, 2)
    assert not net.reachable(0, 2) and not net.reachable(1, 3) and not net.reachable(2, -1)
    assert [d.dst for d in net.send(0.0, 0, "c", b"")] == [0, 1]
    assert [d.dst for d in net.send(0.0, 2, "c", b"")] == [2]
    assert [d.dst for d in net.send(0.0, -1, "c", b"")] == [-1, 3]
    assert [d.dst for d in net.send(0.0, 9, "c", b"")] == [-1, 3]
    assert net.stats.cut == 3 + 4 + 3 + 3
    # Subscriptions made during the partition obey it too.
    net.subscribe(4, "c")
    assert [d.dst for d in net.send(0.0, 0, "c", b"")] == [0, 1]
    assert [d.dst for d in net.send(0.0, 3, "c", b"")] == [-1, 3, 4]
    net.partition(None)
    assert net.reachable(0, 2)
    assert [d.dst for d in net.send(0.0, 0, "c", b"")] == [-1, 0, 1, 2, 3, 4]
    net.partition([{0}])
    assert [d.dst for d in net.send(0.0, 0, "c", b"")] == [0]
    net.partition([])
    assert len(net.send(0.0, 0, "c", b"")) == 6
    with pytest.raises(ValueError, match="node 1"):
        net.partition([{0, 1}, {1, 2}])


def run(seed, link, sends=50):
    net = make(seed=seed, link=link, subs=range(20))
    net.subscribe(0, "d")
    out = []
    for k in range(sends):
        out += net.send(float(k), k % 25, "c" if k % 3 else "d", bytes([k]))
    return out


FAULTY = LinkModel(delay_ms=(0.5, 4.0), loss=0.2, dup=0.1, reorder=0.1)


def test_deterministic_per_seed():
    assert run(42, FAULTY) == run(42, FAULTY)
    assert run(42, FAULTY) != run(43, FAULTY)
    # Without faults and with a fixed delay the seed does not matter.
    assert run(1, FIXED) == run(2, FIXED)


def test_fault_free_fixed_delay_draws_nothing():
    a, b = SimNetwork(7, FIXED), SimNetwork(7, FAULTY)
    for net in (a, b):
        for node in range(5):
            net.subscribe(node, "c")
    for k in range(10):
        a.send(float(k), 0, "c", b"x")
    a.set_link(FAULTY)
    assert a.link == FAULTY
    assert [a.send(0.0, 1, "c", b"y") for _ in range(10)] == [
        b.send(0.0, 1, "c", b"y") for _ in range(10)
    ]


def test_stats_exact():
    net = make(link=FIXED, subs=(0, 1, 2))
    net.subscribe(-1, "jobs")
    net.send(0.0, 0, "c", b"abc")  # 3 deliveries
    net.send(0.0, -1, "c", b"0123456789")  # 3
    net.send(0.0, 0, "jobs", b"j")  # 1
    net.partition([{0}])
    net.send(0.0, 1, "c", b"xy")  # 2 delivered, 1 cut
    net.send(0.0, 5, "empty", b"zzzz")  # nobody
    s = net.stats
    assert (s.messages, s.bytes, s.deliveries, s.lost, s.duplicated, s.cut) == (5, 20, 9, 0, 0, 1)
    assert s.sent_msgs == {0: 2, -1: 1, 1: 1, 5: 1}
    assert s.sent_bytes == {0: 4, -1: 10, 1: 2, 5: 4}

    lossy = make(seed=1, link=LinkModel(loss=0.5, dup=0.5), subs=range(10))
    total = sum(len(lossy.send(0.0, 3, "c", b"ab")) for _ in range(30))
    s = lossy.stats
    assert s.deliveries == total
    assert s.deliveries - s.duplicated + s.lost + s.cut == 300
    assert s.bytes == 60 and s.sent_msgs == {3: 30}


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"loss": -0.1}, "loss"),
        ({"loss": 1.5}, "loss"),
        ({"dup": 2}, "dup"),
        ({"reorder": float("nan")}, "reorder"),
        ({"delay_ms": (3.0, 1.0)}, "inverted"),
        ({"delay_ms": (-1.0, 2.0)}, "negative"),
        ({"delay_ms": (1.0, float("inf"))}, "finite"),
        ({"delay_ms": (1.0,)}, "pair"),
        ({"reorder_ms": -1.0}, "reorder_ms"),
    ],
)
def test_bad_link_model_raises(kwargs, word):
    with pytest.raises(ValueError, match=word):
        LinkModel(**kwargs)


def test_link_model_normalises_delay():
    assert LinkModel(delay_ms=[2, 5]).delay_ms == (2.0, 5.0)
    assert LinkModel(loss=0.0, dup=1.0, reorder=1).dup == 1.0


@pytest.mark.parametrize("link", [DEFAULT, FIXED, LinkModel(loss=0.3, dup=0.2, reorder=0.3)], ids=str)
def test_send_arrays_gives_the_copies_of_send(link):
    a, b = make(5, link, subs=range(40)), make(5, link, subs=range(40))
    for k in range(30):
        times, dsts = b.send_arrays(float(k), k % 45, "c", b"xy")
        assert a.send(float(k), k % 45, "c", b"xy") == [Delivery(t, d, "c", b"xy") for t, d in zip(times, dsts)]
    assert a.stats == b.stats


@pytest.mark.parametrize("link", [
    LinkModel(), LinkModel(delay_ms=(2.0, 2.0)), LinkModel(loss=0.3), LinkModel(dup=0.2, reorder=0.3),
    LinkModel(delay_ms=(0.5, 4.0), loss=0.2, dup=0.1, reorder=0.1, reorder_ms=7.0),
])
def test_send_numpy_is_send_arrays_as_arrays(link: LinkModel) -> None:
    """The same draws, counts and copies, in the same order (the simulator's
    fan-out to the whole fleet uses it), and the random stream drawn ahead in
    blocks is the one a draw per send would give."""
    a, b = SimNetwork(9, link), SimNetwork(9, link)
    for net in (a, b):
        for node in range(0, 40, 3):
            net.subscribe(node, "DIRAC_Z3_LEADER")
            net.subscribe(node + 1, "DIRAC_Z0_SNAPSHOT")
    rng = np.random.default_rng(1)
    for k in range(300):
        ch = "DIRAC_Z3_LEADER" if k % 3 else "DIRAC_Z0_SNAPSHOT"
        src = int(rng.integers(0, 40))
        t1, d1 = a.send_arrays(float(k), src, ch, b"x" * k)
        t2, d2 = b.send_numpy(float(k), src, ch, b"x" * k)
        assert isinstance(t2, np.ndarray) and isinstance(d2, np.ndarray)
        assert list(t1) == t2.tolist() and list(d1) == d2.tolist()
    assert a.stats == b.stats
    plain = np.random.Generator(np.random.PCG64(9))
    c = SimNetwork(9, link)
    c.subscribe(1, "C")
    c.subscribe(2, "C")
    for k in range(50):
        assert c._uniforms(7 * k % 5 + 1).tolist() == plain.random(7 * k % 5 + 1).tolist()
