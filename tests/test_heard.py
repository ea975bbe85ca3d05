"""``Heard`` (dirac.protocol.heard) against the set it replaces: the robots
in the live summaries' home robots and in the reports within the window,
rebuilt at every call, over random sequences of summaries, reports and
leader changes."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from dirac.protocol.heard import Heard


def rebuilt(now, w, reporters, summaries, leaders) -> int:
    heard = {r for r, t in reporters.items() if now - t <= w}
    for s, t in summaries.values():
        if now - t <= w and leaders.get(s.zone) == (s.leader_id, s.term):
            heard.update(s.home_robots)
    return len(heard)


@pytest.mark.parametrize("seed", range(20))
def test_heard_is_the_rebuilt_set(seed: int) -> None:
    rng = np.random.default_rng(seed)
    w, zones, robots = 40.0, 6, 30
    h, reporters, summaries, leaders = Heard(), {}, {}, {}
    now = 0.0
    for _ in range(400):
        now += float(rng.choice([0.0, 0.5, 3.0, 17.0]))
        kind = rng.integers(0, 4)
        if kind == 0:
            r = int(rng.integers(0, robots))
            reporters[r] = now
            h.report(r, now)
        elif kind == 1:
            z = int(rng.integers(0, zones))
            leader, term = leaders.setdefault(z, (int(rng.integers(0, robots)), 1))
            home = sorted(int(x) for x in rng.choice(robots, size=int(rng.integers(0, 8)), replace=False))
            summaries[z] = (SimpleNamespace(zone=z, leader_id=leader, term=term, home_robots=home), now)
        elif kind == 2:
            z = int(rng.integers(0, zones))
            leaders[z] = (int(rng.integers(0, robots)), leaders.get(z, (0, 0))[1] + 1)
            if rng.random() < 0.5:
                summaries.pop(z, None)
        live = {z: s for z, (s, t) in summaries.items()
                if now - t <= w and leaders.get(s.zone) == (s.leader_id, s.term)}
        assert h.size(now, w, live) == rebuilt(now, w, reporters, summaries, leaders)
