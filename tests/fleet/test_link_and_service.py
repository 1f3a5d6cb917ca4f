"""The backend's fleet service and the agent's link over a real Zenoh TCP session on 127.0.0.1.

The mower here is a scripted agent core behind the real AgentLink; the full agent runs in tests/e2e.
"""

from __future__ import annotations

import time

from sqlalchemy import func, select

from backend.db.models import TrackPoint
from onboard_agent.link import AgentLink
from protocol.messages import (
    CommandName,
    Event,
    EventKind,
    MissionState,
    Telemetry,
)
from tests.fleet.conftest import FRAME, ScriptedCore
from tests.system.harness import wait_for


def test_presence_and_live_telemetry(client, admin_headers, mower):
    _core, link, _ = mower
    body = client.get("/api/v1/mowers/m1", headers=admin_headers).json()
    assert body["approved"] and body["online"]
    assert body["telemetry"]["fix_quality"] == 4
    link.close()
    wait_for(
        lambda: not client.get("/api/v1/mowers/m1", headers=admin_headers).json()["online"], what="offline"
    )


def test_dispatch_pause_resume_complete_with_transitions(client, admin_headers, mower, fleet_app, app):
    core, link, _ = mower
    _, plan_id = fleet_app
    m = client.post(
        "/api/v1/missions", json={"plan_id": plan_id, "mower_id": "m1"}, headers=admin_headers
    ).json()
    assert m["state"] == "pending"
    r = client.post(f"/api/v1/missions/{m['id']}/dispatch", headers=admin_headers)
    assert r.status_code == 200, r.text
    assert r.json()["state"] == "dispatched"
    assert core.mission.mission_id == m["id"] and core.mission.cut_width_m == 1.2
    link.publish_event(
        Event(
            mower_id="m1",
            boot=core.boot,
            seq=1,
            t=time.time(),
            kind=EventKind.state,
            code="running",
            mission_id=m["id"],
            mission_state=MissionState.running,
        )
    )
    wait_for(
        lambda: client.get(f"/api/v1/missions/{m['id']}", headers=admin_headers).json()["state"] == "running",
        what="running",
    )
    assert client.post(f"/api/v1/missions/{m['id']}/pause", headers=admin_headers).json()["state"] == "paused"
    assert core.commands[-1].command == CommandName.pause
    assert (
        client.post(f"/api/v1/missions/{m['id']}/resume", headers=admin_headers).json()["state"] == "running"
    )
    wait_for(
        lambda: (
            client.get(f"/api/v1/missions/{m['id']}", headers=admin_headers).json()["covered_fraction"] > 0
        ),
        what="coverage",
    )
    wait_for(
        lambda: (
            client.get(f"/api/v1/missions/{m['id']}/track", headers=admin_headers).json()["stats"]["points"]
            > 3
        ),
        what="track points",
    )
    link.publish_event(
        Event(
            mower_id="m1",
            boot=core.boot,
            seq=2,
            t=time.time(),
            kind=EventKind.state,
            code="completed",
            mission_id=m["id"],
            mission_state=MissionState.completed,
        )
    )
    done = wait_for(
        lambda: (
            (b := client.get(f"/api/v1/missions/{m['id']}", headers=admin_headers).json())["state"]
            == "completed"
            and b
        ),
        what="completed",
    )
    assert [t["to_state"] for t in done["transitions"]] == [
        "pending",
        "dispatched",
        "running",
        "paused",
        "running",
        "completed",
    ]
    assert done["transitions"][3]["by"] == "admin"
    assert done["transitions"][2]["by"] == "mower:m1"
    assert done["progress"] == 1.0 and done["covered_fraction"] > 0
    track = client.get(f"/api/v1/missions/{m['id']}/track", headers=admin_headers).json()
    assert track["stats"]["points"] > 3
    cov = client.get(f"/api/v1/missions/{m['id']}/coverage", headers=admin_headers).json()
    assert cov["geometry"]["type"] in ("Polygon", "MultiPolygon") and cov["properties"]["mowed_area_m2"] > 0


def test_a_rejected_mission_fails_with_the_mowers_reason(client, admin_headers, mower, fleet_app):
    core, _, _ = mower
    core.reject_reason = "cutting width 1.2 m does not match the deck (2.4 m)"
    _, plan_id = fleet_app
    m = client.post(
        "/api/v1/missions", json={"plan_id": plan_id, "mower_id": "m1"}, headers=admin_headers
    ).json()
    r = client.post(f"/api/v1/missions/{m['id']}/dispatch", headers=admin_headers)
    assert r.status_code == 409
    assert "rejected by mower m1: cutting width" in r.json()["detail"]
    body = client.get(f"/api/v1/missions/{m['id']}", headers=admin_headers).json()
    assert body["state"] == "failed" and "cutting width" in body["reason"]


def test_commands_to_an_offline_or_unknown_mower_get_clear_errors(client, admin_headers, fleet_app):
    _, plan_id = fleet_app
    client.post("/api/v1/mowers", json={"id": "ghost"}, headers=admin_headers)
    m = client.post(
        "/api/v1/missions", json={"plan_id": plan_id, "mower_id": "ghost"}, headers=admin_headers
    ).json()
    r = client.post(f"/api/v1/missions/{m['id']}/dispatch", headers=admin_headers)
    assert r.status_code == 409 and "ghost is offline" in r.json()["detail"]
    assert client.get(f"/api/v1/missions/{m['id']}", headers=admin_headers).json()["state"] == "pending"
    r = client.post("/api/v1/mowers/ghost/commands", json={"command": "estop"}, headers=admin_headers)
    assert r.status_code == 409 and "offline" in r.json()["detail"]
    r = client.post("/api/v1/mowers/nobody/commands", json={"command": "estop"}, headers=admin_headers)
    assert r.status_code == 404


def test_an_unapproved_mower_is_listed_but_gets_no_missions(client, admin_headers, fleet_app):
    endpoint, plan_id = fleet_app
    core = ScriptedCore("stranger")
    link = AgentLink("stranger", endpoint, core)
    link.start()
    try:
        lon, lat = FRAME.to_wgs84(5, 5)
        wait_for(lambda: link.session is not None, what="session")
        for i in range(40):
            link.publish_telemetry(
                Telemetry(mower_id="stranger", boot=core.boot, seq=i, t=time.time(), lon=lon, lat=lat)
            )
            time.sleep(0.05)
            if any(x["id"] == "stranger" for x in client.get("/api/v1/mowers", headers=admin_headers).json()):
                break
        listed = {x["id"]: x for x in client.get("/api/v1/mowers", headers=admin_headers).json()}
        assert listed["stranger"]["approved"] is False
        r = client.post(
            "/api/v1/missions", json={"plan_id": plan_id, "mower_id": "stranger"}, headers=admin_headers
        )
        assert r.status_code == 409 and "unregistered" in r.json()["detail"]
        assert (
            client.post("/api/v1/mowers/stranger/approve", headers=admin_headers).json()["approved"] is True
        )
        r = client.post(
            "/api/v1/missions", json={"plan_id": plan_id, "mower_id": "stranger"}, headers=admin_headers
        )
        assert r.status_code == 201
    finally:
        link.close()


def test_telemetry_published_during_an_outage_is_filled_in(client, admin_headers, mower, app):
    _core, link, _seq = mower
    fleet = app.state.fleet
    # the mower keeps publishing, but its samples are lost on the way for a while
    real_pub = link._tel_pub
    link._tel_pub = None
    time.sleep(1.0)
    lost_from = fleet.mowers["m1"].seen_max + 1
    link._tel_pub = real_pub
    wait_for(lambda: fleet.mowers["m1"].seen_max > lost_from + 5, what="new samples")
    wait_for(lambda: not fleet.mowers["m1"].missing, what="gap filled")
    m = fleet.mowers["m1"]
    assert m.contiguous == m.seen_max
    assert fleet.stats["replayed"] >= 10


def test_samples_after_a_mission_ended_are_kept_but_are_not_its_track(
    client, admin_headers, mower, fleet_app, app
):
    """A mower goes on reporting its finished mission while it stands (and its engine runs); those samples
    are the mower's track, not the mission's: its report, energy and coverage stay as they were at its end."""
    core, link, seq = mower
    _, plan_id = fleet_app
    m = client.post(
        "/api/v1/missions", json={"plan_id": plan_id, "mower_id": "m1"}, headers=admin_headers
    ).json()
    assert client.post(f"/api/v1/missions/{m['id']}/dispatch", headers=admin_headers).status_code == 200
    wait_for(
        lambda: (
            client.get(f"/api/v1/missions/{m['id']}/track", headers=admin_headers).json()["stats"]["points"]
            > 3
        ),
        what="track points",
    )
    core.state = MissionState.completed  # from here on the samples say the mission is over
    ended_at_seq = seq[0]
    link.publish_event(
        Event(
            mower_id="m1",
            boot=core.boot,
            seq=1,
            t=time.time(),
            kind=EventKind.state,
            code="completed",
            mission_id=m["id"],
            mission_state=MissionState.completed,
        )
    )
    wait_for(
        lambda: (
            client.get(f"/api/v1/missions/{m['id']}", headers=admin_headers).json()["state"] == "completed"
        ),
        what="completed",
    )

    def stored_after_the_end() -> list[tuple]:
        with app.state.session_factory() as db:
            return db.execute(
                select(TrackPoint.seq, TrackPoint.mission_id).where(
                    TrackPoint.mower_id == "m1", TrackPoint.seq > ended_at_seq + 20
                )
            ).all()

    later = wait_for(lambda: stored_after_the_end() or None, what="samples stored after the mission's end")
    assert all(mission_id is None for _, mission_id in later)
    with app.state.session_factory() as db:
        last = db.scalar(select(func.max(TrackPoint.seq)).where(TrackPoint.mission_id == m["id"]))
    assert last is not None and last <= ended_at_seq
