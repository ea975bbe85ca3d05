"""The ``--faults SPEC`` language (dirac.sim.faults).

Every item kind parses to its exact event or link setting, plans print back
to a SPEC that parses to the same plan, every kind of bad item is refused by
name, and random plans for seed sweeps are deterministic, parse back, end
their windows before 0.7 of the run and restart every crashed robot.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dirac.sim.faults import (
    FaultEvent,
    FaultPlan,
    FaultSpecError,
    parse_faults,
    random_faults,
)
from dirac.sim.network import LinkModel


@pytest.mark.parametrize(
    "item, event",
    [
        ("crash=robot7@100", FaultEvent("crash", 100, None, "robot7")),
        ("crash=robot0@0", FaultEvent("crash", 0, None, "robot0")),
        ("crash-leader@200", FaultEvent("crash-leader", 200, None, None)),
        ("crash-leader=zone2@200", FaultEvent("crash-leader", 200, None, "zone2")),
        ("crash-super@400", FaultEvent("crash-super", 400, None, None)),
        ("crash-random=3@100", FaultEvent("crash-random", 100, None, None, 3.0)),
        ("restart@600", FaultEvent("restart", 600, None, None)),
        ("restart=robot7@600", FaultEvent("restart", 600, None, "robot7")),
        ("partition=zone4@300-500", FaultEvent("partition", 300, 500, "zone4")),
        ("partition=robot3+robot5@300-500", FaultEvent("partition", 300, 500, "robot3+robot5")),
        ("partition=robot5+robot3@300-500", FaultEvent("partition", 300, 500, "robot3+robot5")),
        ("partition=robot9@1-2", FaultEvent("partition", 1, 2, "robot9")),
        ("partition=leader=zone4@300-500", FaultEvent("partition", 300, 500, "leader=zone4")),
        ("lossburst=0.5@100-200", FaultEvent("lossburst", 100, 200, None, 0.5)),
        ("crash=robot007@5", FaultEvent("crash", 5, None, "robot7")),
    ],
)
def test_event_items(item, event):
    plan = parse_faults(item)
    assert plan == FaultPlan(LinkModel(), (event,))
    assert plan.events == (event,)
    assert parse_faults(str(plan)) == plan


@pytest.mark.parametrize(
    "item, link",
    [
        ("loss=0.1", LinkModel(loss=0.1)),
        ("dup=0.02", LinkModel(dup=0.02)),
        ("reorder=0.05", LinkModel(reorder=0.05)),
        ("reorder-ms=35", LinkModel(reorder_ms=35.0)),
        ("delay=1-5", LinkModel(delay_ms=(1.0, 5.0))),
        ("delay=2", LinkModel(delay_ms=(2.0, 2.0))),
        ("delay=0.5-2.5", LinkModel(delay_ms=(0.5, 2.5))),
        ("loss=1", LinkModel(loss=1.0)),
        ("loss=1e-3", LinkModel(loss=0.001)),
    ],
)
def test_link_items(item, link):
    plan = parse_faults(item)
    assert plan == FaultPlan(link, ())
    assert parse_faults(str(plan)) == plan


@pytest.mark.parametrize("spec", ["", "none", "  none ", "   "])
def test_no_faults(spec):
    assert parse_faults(spec) == FaultPlan() == FaultPlan(LinkModel(), ())
    assert str(FaultPlan()) == "none"


FULL = (
    "lossburst=0.5@100-200, crash=robot7@100,loss=0.1,dup=0.02,reorder=0.05,delay=1-5,"
    "crash-leader@200,crash-leader=zone2@200,crash-super@400,crash-random=3@100,"
    "restart@600,restart=robot7@600,partition=zone4@300-500,"
    "partition=robot5+robot3@300-500,partition=leader=zone4@300-500"
)


def test_full_spec_sorted_and_canonical():
    plan = parse_faults(FULL)
    assert plan.link == LinkModel(delay_ms=(1.0, 5.0), loss=0.1, dup=0.02, reorder=0.05)
    keys = [(e.at, e.kind, e.target or "") for e in plan.events]
    assert keys == sorted(keys) and len(keys) == 11
    assert str(plan) == (
        "loss=0.1,dup=0.02,reorder=0.05,delay=1-5,"
        "crash=robot7@100,crash-random=3@100,lossburst=0.5@100-200,"
        "crash-leader@200,crash-leader=zone2@200,"
        "partition=leader=zone4@300-500,partition=robot3+robot5@300-500,partition=zone4@300-500,"
        "crash-super@400,restart@600,restart=robot7@600"
    )
    assert parse_faults(str(plan)) == plan
    assert str(parse_faults(str(plan))) == str(plan)


def test_plan_sorts_events_it_is_given():
    a = FaultEvent("restart", 9, None, None)
    b = FaultEvent("crash", 3, None, "robot1")
    assert FaultPlan(LinkModel(), (a, b)).events == (b, a)
    assert FaultPlan(LinkModel(), (a, b)) == FaultPlan(LinkModel(), (b, a))


@pytest.mark.parametrize(
    "item, words",
    [
        ("crash=robot@10", "expected robot<N>"),
        ("crash=zone1@10", "expected robot<N>"),
        ("crash@10", "crash=robot<N>@<tick>"),
        ("crash=robot7", "@<tick>"),
        ("crash=robot7@-5", "negative"),
        ("crash=robot7@ten", "@<tick>"),
        ("crash=robot7@5-9", "single tick"),
        ("crash-leader=robot1@5", "expected zone<N>"),
        ("crash-super=zone1@5", "no target"),
        ("crash-random@5", "count"),
        ("crash-random=0@5", "count"),
        ("crash-random=1.5@5", "count"),
        ("restart=zone1@5", "expected robot<N>"),
        ("partition=zone4@300", "window"),
        ("partition=zone4@500-300", "end after"),
        ("partition=zone4@300-300", "end after"),
        ("partition=zone4@-1-300", "negative"),
        ("partition@1-2", "partition=zone<N>"),
        ("partition=robot1+zone2@1-2", "'zone2' is not robot<N>"),
        ("partition=robot1+robot1@1-2", "twice"),
        ("partition=leader=robot1@1-2", "expected zone<N>"),
        ("partition=zonex@1-2", "expected zone<N>"),
        ("lossburst=1.5@1-2", "[0, 1]"),
        ("lossburst=@1-2", "lossburst=<probability>"),
        ("lossburst=0.5@7", "window"),
        ("loss=1.1", "[0, 1]"),
        ("loss=-0.1", "loss=<probability>"),
        ("loss=abc", "loss=<probability>"),
        ("loss=0.1@5", "lossburst"),
        ("loss", "loss=<probability>"),
        ("dup=2", "[0, 1]"),
        ("reorder=nan", "reorder=<probability>"),
        ("delay=5-1", "<min> <= <max>"),
        ("delay=-1-2", "delay=<ms>"),
        ("delay=a", "delay=<ms>"),
        ("reorder-ms=x", "reorder-ms=<ms>"),
        ("jitter=0.1", "unknown key 'jitter'"),
        ("Crash=robot1@4", "unknown key"),
        ("crashes=robot1@4", "unknown key 'crashes'"),
        ("@5", "unknown key"),
    ],
)
def test_bad_items(item, words):
    with pytest.raises(FaultSpecError) as err:
        parse_faults(item)
    assert repr(item) in str(err.value)
    assert words in str(err.value)
    assert str(err.value).startswith("faults: ")
    # Named inside a longer SPEC too.
    with pytest.raises(FaultSpecError, match="faults: ") as err:
        parse_faults(f"loss=0.1,{item},restart@9")
    assert repr(item) in str(err.value)


def test_the_documented_message():
    with pytest.raises(ValueError) as err:
        parse_faults("crash=robot@10")
    assert str(err.value) == "faults: 'crash=robot@10': expected robot<N>"


@pytest.mark.parametrize(
    "spec, words",
    [
        ("loss=0.1,loss=0.2", "duplicate link key 'loss'"),
        ("delay=1,delay=1-2", "duplicate link key 'delay'"),
        ("crash=robot1@5,crash=robot1@5", "duplicate item"),
        ("none,loss=0.1", "'none' cannot be combined"),
        ("loss=0.1,,dup=0.1", "empty item"),
        ("loss=0.1,", "empty item"),
    ],
)
def test_bad_specs(spec, words):
    with pytest.raises(FaultSpecError, match=words):
        parse_faults(spec)


def test_error_pickles():
    err = FaultSpecError("x@1", "why")
    again = pickle.loads(pickle.dumps(err))
    assert str(again) == str(err) == "faults: 'x@1': why"
    assert isinstance(again, ValueError)


CRASHES = {"crash", "crash-leader", "crash-super", "crash-random"}


def check_random(seed, n_robots, n_zones, max_tick):
    plan = random_faults(np.random.default_rng(seed), n_robots, n_zones, max_tick)
    assert plan == random_faults(np.random.default_rng(seed), n_robots, n_zones, max_tick)
    assert parse_faults(str(plan)) == plan
    assert 0.0 <= plan.link.loss <= 0.3
    assert plan.link.delay_ms == LinkModel().delay_ms
    horizon = 0.7 * max_tick
    main = [e for e in plan.events if e.kind != "restart"]
    assert len(main) <= 3
    for e in plan.events:
        assert 0 <= e.at < horizon
        assert e.until is None or e.at < e.until < horizon
        if e.target is not None:
            for name in e.target.removeprefix("leader=").split("+"):
                if name.startswith("robot"):
                    assert int(name[5:]) < n_robots
                else:
                    assert int(name.removeprefix("zone")) < n_zones
        if e.kind in CRASHES:
            assert any(
                r.kind == "restart" and r.at > e.at and r.target in (None, e.target)
                for r in plan.events
            ), (e, plan)
    return plan


@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 2**63 - 1),
    n_robots=st.integers(0, 200),
    n_zones=st.integers(0, 16),
    max_tick=st.integers(0, 5000),
)
def test_random_faults_properties(seed, n_robots, n_zones, max_tick):
    check_random(seed, n_robots, n_zones, max_tick)


def test_random_faults_cover_every_kind():
    kinds = set()
    events = 0
    for seed in range(300):
        plan = check_random(seed, 50, 9, 1000)
        kinds |= {e.kind for e in plan.events}
        events += len(plan.events)
        if plan.link.dup or plan.link.reorder:
            kinds.add("dup/reorder")
    assert kinds == {
        "crash", "crash-leader", "crash-super", "partition", "lossburst", "restart", "dup/reorder",
    }
    assert events > 300
    # Different seeds, different plans.
    assert len({str(random_faults(np.random.default_rng(s), 50, 9, 1000)) for s in range(50)}) > 40


def test_random_faults_tiny_runs_have_no_events():
    for max_tick in (0, 1):
        for seed in range(20):
            assert random_faults(np.random.default_rng(seed), 10, 2, max_tick).events == ()
    with pytest.raises(ValueError):
        random_faults(np.random.default_rng(0), -1, 2, 100)


@st.composite
def plans(draw):
    link = LinkModel(
        delay_ms=tuple(sorted(draw(st.lists(st.floats(0, 50), min_size=2, max_size=2)))),
        loss=draw(st.floats(0, 1)),
        dup=draw(st.sampled_from([0.0, 0.01, 1.0])),
        reorder=draw(st.floats(0, 1)),
        reorder_ms=draw(st.floats(0, 100)),
    )
    events = set()
    for _ in range(draw(st.integers(0, 6))):
        at = draw(st.integers(0, 10_000))
        kind = draw(st.sampled_from(sorted(CRASHES | {"restart", "partition", "lossburst"})))
        robot = f"robot{draw(st.integers(0, 999))}"
        zone = f"zone{draw(st.integers(0, 99))}"
        if kind in ("partition", "lossburst"):
            until = at + draw(st.integers(1, 1000))
            if kind == "lossburst":
                events.add(FaultEvent(kind, at, until, None, draw(st.floats(0, 1))))
            else:
                target = draw(st.sampled_from([zone, "leader=" + zone, robot]))
                events.add(FaultEvent(kind, at, until, target))
        elif kind == "crash-random":
            events.add(FaultEvent(kind, at, None, None, float(draw(st.integers(1, 50)))))
        else:
            target = {
                "crash": robot,
                "crash-leader": draw(st.sampled_from([None, zone])),
                "crash-super": None,
                "restart": draw(st.sampled_from([None, robot])),
            }[kind]
            events.add(FaultEvent(kind, at, None, target))
    return FaultPlan(link, tuple(events))


@settings(max_examples=300, deadline=None)
@given(plans())
def test_round_trip_any_plan(plan):
    assert parse_faults(str(plan)) == plan


# ------------------------------------------------------------ against a fleet
@pytest.mark.parametrize("spec, words", [
    ("crash=robot10@5", "no robot10 in this fleet (robot0..robot9)"),
    ("restart=robot12@5", "no robot12"),
    ("partition=robot1+robot99@3-5", "no robot99"),
    ("partition=zone9@3-5", "no zone9 in this fleet (zone0..zone8)"),
    ("partition=leader=zone9@3-5", "no zone9"),
    ("crash-leader=zone11@3", "no zone11"),
    ("crash-random=11@4", "11 robots to crash, the fleet has 10"),
])
def test_an_event_naming_what_the_fleet_lacks_is_refused(spec, words):
    plan = parse_faults(spec)
    with pytest.raises(FaultSpecError) as err:
        plan.check_fleet(10, 9)
    assert words in str(err.value) and str(plan.events[0]) in str(err.value)


def test_the_last_robot_and_zone_are_in_the_fleet():
    parse_faults("crash=robot9@5,restart=robot9@8,partition=robot0+robot9@3-5,"
                 "partition=leader=zone8@6-7,crash-leader=zone8@2,crash-random=10@4,restart@9").check_fleet(10, 9)
    parse_faults("loss=0.1,crash-super@3,lossburst=0.5@1-2").check_fleet(1, 0)


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**63 - 1), n_robots=st.integers(1, 50), n_zones=st.integers(1, 16))
def test_random_faults_fit_their_fleet(seed, n_robots, n_zones):
    random_faults(np.random.default_rng(seed), n_robots, n_zones, 150).check_fleet(n_robots, n_zones)
