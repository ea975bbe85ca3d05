"""sim_backend.robot_faults: rules parse strictly and each fires once."""

import pytest

from sim_backend.robot_faults import FaultPlan


def test_each_rule_fires_once_at_its_count():
    p = FaultPlan.parse(["drop-rx:2", "dup-rx:3", "stall:1"])
    assert [p.hit("rx", ("drop-rx", "dup-rx")) for _ in range(5)] == [None, "drop-rx", "dup-rx", None, None]
    assert [p.hit("moves", ("refuse", "stall", "die")) for _ in range(3)] == ["stall", None, None]
    assert p.fired == ["drop-rx:2", "dup-rx:3", "stall:1"]


@pytest.mark.parametrize("bad", ["drop", "drop-rx:0", "explode:1", "stall:x", "stall:-1"])
def test_bad_rules(bad):
    with pytest.raises(ValueError):
        FaultPlan.parse([bad])
