"""What a robot works at (dirac/protocol/agent_work.py): the job its zone
assigns it, reported on its cell and dropped once confirmed; an idle
robot's priority that never grows."""
import dirac_msgs as m

from dirac.protocol import snapshot as snap
from dirac.protocol.io import Move
from test_agent import T, agent, pub, snapshot_of, tick


def test_takes_its_job_reports_it_first_and_drops_it_when_confirmed():
    a = agent(cell=9)
    (st,) = pub(a.on_tick(tick(0), 0.0), "DB_UPDATE")
    asg = m.job_assignment_t()
    asg.job_id, asg.robot_id, asg.zone, asg.cell, asg.priority = 11, 1, 0, 10, 2
    out = a.on_snapshot(snapshot_of([st], 0, assignments=[asg]), 1.0)
    (mv,) = [o for o in out if isinstance(o, Move)]
    a.on_move_done(0, mv.cell, True, 2.0)
    assert (a.status, a.goal, a.job_id, a.job_priority) == (m.agent_state_t.ON_JOB, 10, 11, 2)
    cell = 10
    a.cell = cell  # on the job's cell
    a._bookkeep(True, None, ())
    assert a.reporting == 11
    out = a.on_tick(tick(1), 3.0)
    (st,) = pub(out, "DB_UPDATE")
    assert st.reached_job == 11 and st.n_bids == 0  # the report rides in the state; on a job: no bids
    done = snap.build(0, 0, T, 1, [st], [], [], [], [], [(11, 1, 1)])
    out = a.on_snapshot(done, 4.0)
    (mv,) = [o for o in out if isinstance(o, Move)]
    a.on_move_done(1, mv.cell, True, 5.0)
    assert (a.status, a.job_id, a.reporting, a.stats["jobs"]) == (m.agent_state_t.IDLE, -1, None, 1)


def test_an_idle_robot_never_outranks_one_with_work():
    """Waiting time counts ticks away from a goal; an idle robot has none,
    so it stays at 0 and gets out of a working robot's way (PIBT order)."""
    a = agent(cell=9)
    for k in range(3):
        (st,) = pub(a.on_tick(tick(k), 10.0 * k), "DB_UPDATE")
        (mv,) = [o for o in a.on_snapshot(snapshot_of([st], k), 10.0 * k + 1) if isinstance(o, Move)]
        a.on_move_done(k, mv.cell, True, 10.0 * k + 2)
    assert a.status == m.agent_state_t.IDLE and a.waiting == 0


