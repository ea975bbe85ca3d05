"""RobotState survives the wire: to agent_state_t, encode, decode, back."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from dirac.planning.state import Eviction, RobotState, inherited, own_key
from dirac.protocol.agent_state import from_message, to_message
from dirac_msgs import agent_state_t

cells = st.integers(0, 1024 * 1024 - 1)


@st.composite
def robot_states(draw) -> RobotState:
    robot = draw(st.integers(0, 9999))
    evict = None
    if draw(st.booleans()):
        pusher = RobotState(draw(st.integers(0, 9999)), 0, job_priority=draw(st.integers(0, 9)),
                            waiting=draw(st.integers(0, 10**6)), rank=draw(st.integers(0, 10**5)))
        evict = Eviction(draw(cells), inherited(own_key(pusher), robot))
    return RobotState(
        robot, draw(cells), draw(st.one_of(st.just(-1), cells)), draw(st.integers(0, 9)),
        draw(st.integers(0, 10**6)), draw(st.integers(0, 10**6)), evict,
        tuple(draw(st.lists(cells, max_size=20))), draw(st.integers(0, 10**5)),
    )


@given(robot_states())
def test_round_trip_through_the_encoded_message(s: RobotState) -> None:
    msg = to_message(s, zone=4, tick=123, term=7, intent=s.cell, zones=(1, 4))
    back = from_message(agent_state_t.decode(msg.encode()))
    assert back == s


def test_an_eviction_keeps_its_rank_against_the_target_zone() -> None:
    """The rank carried on the wire is still just below the pusher's rank a
    tick later, so the evicted robot outranks whoever the pusher outranked."""
    pusher = RobotState(3, 10, waiting=40)
    s = RobotState(8, 11, waiting=2, evict=Eviction(12, inherited(own_key(pusher), 8)))
    back = from_message(agent_state_t.decode(to_message(s, 0, 5, 1, 11, (0,)).encode()))
    later = own_key(pusher._replace(waiting=41))
    assert back.evict is not None and back.evict.key < later
    assert back.evict.key > own_key(RobotState(4, 20, waiting=41))
