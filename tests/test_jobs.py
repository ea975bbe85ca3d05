"""Bids and the leader's assignment rule (dirac/protocol/jobs.py)."""
import dirac_msgs as m

from dirac.protocol.jobs import UNREACHABLE, assign, choose_bids


def job(job_id, cell, priority=0):
    j = m.job_t()
    j.job_id, j.cell, j.priority = job_id, cell, priority
    return j


def manhattan(w):
    return lambda a, b: abs(a // w - b // w) + abs(a % w - b % w)


def test_cheapest_idle_bidder_wins_highest_priority_first():
    jobs = [job(1, 0, priority=0), job(2, 5, priority=2)]
    bids = {7: {1: 3, 2: 4}, 8: {1: 9, 2: 1}, 9: {1: 2}}
    # job 2 (priority 2) first: robot 8 at cost 1; then job 1: robot 9 at 2 beats robot 7 at 3
    assert assign(jobs, {7, 8, 9}, bids) == [(2, 8, 1), (1, 9, 2)]


def test_a_robot_takes_one_job_and_ties_go_to_the_lower_id():
    jobs = [job(1, 0), job(2, 1)]
    bids = {4: {1: 5, 2: 5}, 3: {1: 5}}
    assert assign(jobs, {3, 4}, bids) == [(1, 3, 5), (2, 4, 5)]


def test_only_idle_robots_and_bid_jobs_are_assigned():
    jobs = [job(1, 0), job(2, 1)]
    assert assign(jobs, {5}, {5: {2: 1}, 6: {1: 0}}) == [(2, 5, 1)]
    assert assign(jobs, set(), {5: {1: 1}}) == []


def test_bids_prefer_priority_then_cost_and_skip_unreachable():
    cost = manhattan(10)
    jobs = [job(1, 99), job(2, 11, priority=1), job(3, 12), job(4, 55)]
    unreachable = lambda a, b: UNREACHABLE if b == 55 else cost(a, b)
    assert choose_bids(0, jobs, unreachable, 3) == [(2, 2), (3, 3), (1, 18)]
    assert choose_bids(0, jobs, unreachable, 1) == [(2, 2)]
