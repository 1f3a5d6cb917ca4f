"""Issue: the fleet link end to end. Backend and two simulated agents as separate processes over Zenoh TCP."""

from __future__ import annotations

import pytest

from protocol.geo import LocalFrame
from tests.system.harness import wait_for

FRAME = LocalFrame(8.5400, 47.3700)


def rectangle(w: float, h: float, x0: float = 20.0, y0: float = 20.0) -> dict:
    ring = FRAME.coords_to_wgs84([(x0, y0), (x0 + w, y0), (x0 + w, y0 + h), (x0, y0 + h), (x0, y0)])
    return {"type": "Polygon", "coordinates": [[list(p) for p in ring]]}


AUTO = {"pattern": "auto", "headland_passes": "auto", "angle_deg": "auto"}
# The whole mission runs on both databases; the refusals and the recorded boundary are about the fleet link,
# and store what the API tests already store on both: they run on SQLite alone.
ON_SQLITE = pytest.mark.parametrize("database", [None], ids=["sqlite"])
NUMBERS = {"cut_width_m": 1.2, "min_turn_radius_m": 2.77}  # a deck alone: the body is not planned for


def field_and_plan(system, w: float, h: float, params: dict | None = None, mower_id: str = "m1") -> dict:
    """A w x h m field near the simulated mowers' home, and its plan: made for the mower's announced
    profile (once it is online), unless ``params`` give the vehicle."""
    field = system.ok("POST", "/fields", json={"name": "lawn", "geometry": rectangle(w, h)})
    params = {**AUTO, **(params or {})}
    if not {"mower_id", "vehicle_profile_id", "cut_width_m"} & set(params):
        system.wait_online(mower_id)
        params["mower_id"] = mower_id
    return system.ok("POST", f"/fields/{field['id']}/plans", json=params)


def paused_progress(live, mission_id: int) -> list[float]:
    """The progress in each telemetry sample of m1 that the mower sent with the mission paused."""
    return [
        x["telemetry"]["progress"]
        for x in live.of_type("telemetry")
        if x["mower_id"] == "m1"
        and x["telemetry"]["mission_id"] == mission_id
        and x["telemetry"]["mission_state"] == "paused"
    ]


def test_plan_dispatch_watch_pause_resume_complete(system):
    for mid in ("m1", "m2"):
        system.register(mid)
        system.start_agent(mid)
    live = system.live()
    try:
        # 20 x 12 m: every stage of a mission, pause and reversals included, in 450 s of the mower's time
        plan = field_and_plan(system, 20, 12)
        predicted = 1.0 - plan["stats"]["predicted_missed_fraction"]
        system.wait_online("m1")
        system.wait_online("m2")

        m = system.ok("POST", "/missions", json={"plan_id": plan["id"], "mower_id": "m1"})
        assert m["state"] == "pending"
        assert system.ok("POST", f"/missions/{m['id']}/dispatch")["state"] in ("dispatched", "running")
        system.wait_state(m["id"], "running", 60)
        wait_for(lambda: system.mission(m["id"])["progress"] > 0.1, 120, "progress")

        paused = system.ok("POST", f"/missions/{m['id']}/pause")
        assert paused["state"] == "paused"
        wait_for(
            lambda: abs(system.ok("GET", "/mowers/m1")["telemetry"]["speed_mps"]) < 0.01, 60, "standstill"
        )
        # it stops within 2 % of the mission from where it was told to (read from the mower's own telemetry,
        # so however late a loaded machine brings the samples) and stays there while paused
        wait_for(lambda: len(paused_progress(live, m["id"])) >= 10, 60, "telemetry while paused")
        assert paused_progress(live, m["id"])[-1] - paused_progress(live, m["id"])[0] < 0.02
        still = paused_progress(live, m["id"])[-5:]
        assert max(still) - min(still) < 0.001, still  # standing: only the GNSS's centimetres of noise

        assert system.ok("POST", f"/missions/{m['id']}/resume")["state"] == "running"
        done = system.wait_state(m["id"], "completed", 300)

        states = [t["to_state"] for t in done["transitions"]]
        assert states[:3] == ["pending", "dispatched", "running"] and states[-1] == "completed"
        assert "paused" in states
        # the live view saw the mission move and the mower drive
        tel = [x for x in live.of_type("telemetry") if x["mower_id"] == "m1" and x["telemetry"]["mission_id"]]
        assert len(tel) > 100
        assert any(x["state"] == "paused" for x in live.of_type("mission") if x["mission_id"] == m["id"])
        # covered fraction at the end matches the plan's prediction within one point
        assert abs(done["covered_fraction"] - predicted) <= 0.01, (done["covered_fraction"], predicted)
        coverage = system.ok("GET", f"/missions/{m['id']}/coverage")
        assert coverage["geometry"]["type"] in ("Polygon", "MultiPolygon")
        track = system.ok("GET", f"/missions/{m['id']}/track")
        assert (
            any(f["properties"]["direction"] == "reverse" for f in track["features"])
            or plan["stats"]["reversals"] == 0
        )
    finally:
        live.close()


@ON_SQLITE
def test_rejected_mission_and_offline_mower_get_clear_errors(system):
    system.register("m1")
    system.register("m-offline")
    system.start_agent("m1", "--cut-width", "2.4")  # a wider deck than the plan is for
    plan = field_and_plan(system, 20, 12, NUMBERS)
    system.wait_online("m1")
    # the mower announced its 2.4 m deck when it came online: the mission is refused before it is stored
    r = system.api("POST", "/missions", json={"plan_id": plan["id"], "mower_id": "m1"})
    assert r.status_code == 409
    assert "m1 cannot drive plan" in r.json()["detail"] and "2.4 m" in r.json()["detail"]
    assert system.ok("GET", "/missions", params={"mower_id": "m1"}) == []

    m2 = system.ok("POST", "/missions", json={"plan_id": plan["id"], "mower_id": "m-offline"})
    r = system.api("POST", f"/missions/{m2['id']}/dispatch")
    assert r.status_code == 409 and "m-offline is offline" in r.json()["detail"]
    r = system.api(
        "POST", "/mowers/m-offline/commands", json={"command": "deck_height", "deck_height_cm": 12}
    )
    assert r.status_code == 409 and "offline" in r.json()["detail"]


@ON_SQLITE
def test_boundary_recorded_by_driving_becomes_a_field(system):
    """As the paper collects its working area: record, drive the mower round by hand, stop, get a field."""
    import math
    import time

    system.register("m1")
    system.start_agent("m1")
    system.wait_online("m1")
    r = system.ok("POST", "/mowers/m1/commands", json={"command": "record_boundary_start"})
    assert r["accepted"]
    steer = 25.0
    radius = 1.6 / math.tan(math.radians(steer))
    start = system.ok("GET", "/mowers/m1")["telemetry"]
    # hold the "drive" button: the command is repeated, each one good for 2 s of the mower's time; on a slow
    # machine the polled distance falls behind and the mower drives past its start (the recorder allows it)
    deadline = time.monotonic() + 240
    travelled, last = 0.0, start
    while travelled < 2 * math.pi * radius + 1.0 and time.monotonic() < deadline:
        system.ok(
            "POST",
            "/mowers/m1/commands",
            json={"command": "manual_drive", "speed_mps": 1.0, "steering_deg": steer, "duration_s": 2.0},
        )
        time.sleep(0.1)
        now = system.ok("GET", "/mowers/m1")["telemetry"]
        travelled += math.dist(
            FRAME.to_local(last["lon"], last["lat"]), FRAME.to_local(now["lon"], now["lat"])
        )
        last = now
    wait_for(lambda: system.ok("GET", "/mowers/m1")["telemetry"]["speed_mps"] == 0.0, 60, "dead-man stop")
    field = system.ok("POST", "/mowers/m1/record-boundary/stop", json={"name": "driven loop"})
    assert field["name"] == "driven loop"
    assert abs(field["area_m2"] - math.pi * radius**2) / (math.pi * radius**2) < 0.15
    r = system.api("POST", "/mowers/m1/record-boundary/stop", json={"name": "again"})
    assert r.status_code == 409 and "no boundary recording" in r.json()["detail"]
