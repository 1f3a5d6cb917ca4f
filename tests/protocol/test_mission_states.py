"""The mission-state groups agree with the backend's state machine."""

from backend.fleet.missions import ALLOWED
from protocol.messages import MissionState
from protocol.mission_states import ON_MOWER, OPEN, TERMINAL, is_terminal, on_mower


def test_every_state_is_open_or_terminal_and_terminal_states_go_nowhere():
    assert set(OPEN) | set(TERMINAL) == set(MissionState) and not set(OPEN) & set(TERMINAL)
    assert all(not ALLOWED[s] for s in TERMINAL)
    assert all(ALLOWED[s] for s in OPEN)


def test_a_mission_reaches_the_mower_only_by_being_dispatched():
    assert ALLOWED[MissionState.pending] & set(ON_MOWER) == {MissionState.dispatched}
    assert on_mower("paused") and not on_mower("pending") and not on_mower(None)
    assert is_terminal(MissionState.aborted) and not is_terminal("running")
