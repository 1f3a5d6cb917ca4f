"""The agent's state on disk: what a restarted agent finds, and what it does with a file it cannot use."""

from __future__ import annotations

from test_agent import make_agent, make_order

from onboard_agent.saved_state import SavedMission, read_state, state_file, write_state
from protocol.messages import MissionState


def test_the_saved_mission_reads_back_as_it_was_written(tmp_path):
    path = state_file(tmp_path, "m1")
    order = make_order(mission_id=7)
    write_state(path, SavedMission(order, 3, MissionState.paused), {"lon": 8.54, "lat": 47.37, "yaw": 1.0})
    saved = read_state(path)
    assert saved.mission.order.model_dump(mode="json") == order.model_dump(mode="json")
    assert (saved.mission.segment, saved.mission.state) == (3, MissionState.paused)
    assert saved.pose == {"lon": 8.54, "lat": 47.37, "yaw": 1.0}
    assert not path.with_suffix(".tmp").exists()  # written aside, then renamed over


def test_an_unreadable_or_unusable_state_file_starts_the_agent_without_a_mission(tmp_path):
    path = state_file(tmp_path, "m1")
    path.write_text('{"mission": {"order": ')  # cut short by a crash
    agent, _ = make_agent(tmp_path)
    assert agent.mission is None and agent.status().mission_state is None

    path.write_text('{"mission": {"order": {"mission_id": 1}, "segment": 0, "state": "running"}}')
    assert read_state(path).mission is None
    agent, _ = make_agent(tmp_path)
    assert agent.mission is None
