"""The live WebSocket's messages: what the hub sends is what protocol.live and its schema describe."""

import json
import subprocess
import sys

from backend.fleet.hub import LiveHub, telemetry_message
from protocol.live import LIVE_ADAPTER, LiveAlert, LiveMission, LiveTelemetry
from protocol.messages import Telemetry, encode


def test_telemetry_written_around_the_sample_is_a_valid_live_message():
    sample = encode(Telemetry(mower_id="m1", boot="b", seq=7, t=1.0, lon=8.54, lat=47.37)).decode()
    on_mission = LIVE_ADAPTER.validate_json(telemetry_message("m1", sample, 0.25))
    assert isinstance(on_mission, LiveTelemetry)
    assert on_mission.covered_fraction == 0.25 and on_mission.telemetry.seq == 7
    idle = LIVE_ADAPTER.validate_json(telemetry_message("m1", sample))
    assert idle.covered_fraction is None and idle.mower_id == "m1"


def test_the_hub_sends_a_mission_change_as_its_model_encodes_it():
    hub = LiveHub()
    client = hub.connect()
    hub.publish(
        LiveMission(
            mission_id=3, mower_id="m1", state="paused", reason="", progress=0.5, covered_fraction=0.4
        ),
    )
    hub.publish(LiveAlert(id=1, mower_id="m1", mission_id=None, code="estop", message="", at="2026-01-01"))
    mission, alert = (json.loads(client.queue.get_nowait()) for _ in range(2))
    assert mission == {
        "type": "mission",
        "mission_id": 3,
        "mower_id": "m1",
        "state": "paused",
        "reason": "",
        "progress": 0.5,
        "covered_fraction": 0.4,
    }
    assert alert["type"] == "alert" and alert["mission_id"] is None


def test_schema_command_prints_every_message_type():
    out = subprocess.run(
        [sys.executable, "-m", "protocol.schema"], capture_output=True, text=True, check=True
    ).stdout
    schema = json.loads(out)
    members = [d.get("properties", {}) for d in schema["$defs"].values()]
    types = {m["type"]["const"] for m in members if "type" in m}
    assert types == {"hello", "telemetry", "mower", "mission", "alert"}
    assert schema["discriminator"]["propertyName"] == "type"
