"""A migration mandate lost on the way (DESIGN §2's balancing): sent again
every beat until its zone's leader acknowledges it, so that copies lost
before its round change nothing; one never heard is given up once its zone
is past its round and counted in the run's timing (its effect was lost)."""

from __future__ import annotations

from collections import Counter

from dirac.cli import build_parser
from dirac.cli.sim import scenario
from dirac.protocol.wire import decode
from dirac.sim.fleet import FleetSim

# the CI's launch scenario: 2 mandates (zone 1's and zone 3's of epoch 15)
ARGS = ["sim", "--agents", "8", "--jobs", "10", "--zones", "2x2", "--seed", "1"]


class LosingMandates(FleetSim):
    """Drops the first ``lose[id]`` copies of mandate ``id`` as they are sent."""

    lose: dict[int, int] = {}

    def _publish(self, src, p):
        if p.channel.endswith("_MANDATE"):
            mid = decode(p.channel, p.data).mandate_id
            self.copies[mid] += 1
            if self.copies[mid] <= self.lose.get(mid, 0):
                return
        super()._publish(src, p)


def run(lose: dict[int, int]) -> tuple[dict, Counter]:
    args = build_parser().parse_args(ARGS)
    sim = LosingMandates(scenario(args, args.seed))
    sim.lose, sim.copies = lose, Counter()
    return sim.run().summary, sim.copies


def test_copies_lost_before_its_round_change_nothing():
    base, sent = run({})
    assert len(sent) == 2 and set(sent.values()) == {1}  # acknowledged at once: never sent again
    for lose in ({mid: 2 for mid in sent}, {min(sent): 3}):
        s, copies = run(lose)
        assert s["digest"] == base["digest"] and not any(s["timing"].values()), (lose, s["timing"])
        assert all(copies[mid] == lose.get(mid, 0) + 1 for mid in sent), copies  # one copy more than lost


def test_a_mandate_never_heard_is_counted():
    base, sent = run({})
    mid = min(sent)
    s, copies = run({mid: 100})
    assert s["timing"]["unacked_mandates"] == 1 and copies[mid] > 1
    assert s["digest"] != base["digest"]  # (its robots stayed: the run's outcome changed, and it says so)
    assert (s["collisions"], s["jobs_lost"], s["jobs_duplicated"]) == (0, 0, 0) and s["finished"]
