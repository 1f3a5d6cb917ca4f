"""Sending a mower back: the backend plans the way round the pond inside the field, the simulated mower
drives it over the real Zenoh link with its cutter off and ends standing at its mission's start; a running,
an e-stopped or a mission-less mower is refused with the reason."""

from __future__ import annotations

import math

from shapely.geometry import LineString, Point, Polygon

from tests.system.harness import wait_for
from tests.system.test_fleet_missions import AUTO, FRAME, ON_SQLITE

CUTTER_OFFSET_M = 0.8  # the default profile's cutter, ahead of the rear axle (the antenna's place)
TOLERANCE_M = 0.5


def lawn_with_pond() -> dict:
    """A 30 x 20 m lawn 20 m from the mowers' home, with a 4 x 4 m pond in its middle."""
    outer = [(20, 20), (50, 20), (50, 40), (20, 40), (20, 20)]
    pond = [(33, 28), (37, 28), (37, 32), (33, 32), (33, 28)]
    return {
        "type": "Polygon",
        "coordinates": [[list(p) for p in FRAME.coords_to_wgs84(r)] for r in (outer, pond)],
    }


def cutter_of(tel: dict) -> tuple[float, float]:
    """The cutter centre of a standing mower in FRAME: an idle mower reports its antenna (rear axle) and
    its heading."""
    x, y = FRAME.to_local(tel["lon"], tel["lat"])
    h = math.radians(tel["heading_deg"])
    return x + CUTTER_OFFSET_M * math.sin(h), y + CUTTER_OFFSET_M * math.cos(h)


POND = Polygon([(33, 28), (37, 28), (37, 32), (33, 32)])


def in_pond(x: float, y: float) -> bool:
    return bool(POND.contains(Point(x, y)))


def standing(system) -> bool:
    tel = system.ok("GET", "/mowers/m1")["telemetry"]
    return abs(tel["speed_mps"]) < 0.01


@ON_SQLITE
def test_a_paused_mower_drives_back_round_the_pond_to_its_mission_start(system):
    system.register("m1")
    system.start_agent("m1")
    live = system.live()
    try:
        field = system.ok("POST", "/fields", json={"name": "lawn", "geometry": lawn_with_pond()})
        system.wait_online("m1")
        plan = system.ok("POST", f"/fields/{field['id']}/plans", json={**AUTO, "mower_id": "m1"})
        start = plan["geojson"]["features"][0]["geometry"]["coordinates"][0]  # lon, lat of the cutter
        m = system.ok("POST", "/missions", json={"plan_id": plan["id"], "mower_id": "m1"})
        system.ok("POST", f"/missions/{m['id']}/dispatch")
        system.wait_state(m["id"], "running", 60)
        # paused a tenth of the way in: the way back is driven from wherever the mission left the mower
        wait_for(lambda: system.mission(m["id"])["progress"] > 0.1, 300, "progress")

        r = system.api("POST", "/mowers/m1/commands", json={"command": "return_to_start"})
        assert r.status_code == 409 and "pause it first" in r.json()["detail"], r.text

        system.ok("POST", f"/missions/{m['id']}/pause")
        wait_for(lambda: standing(system), 60, "standstill")
        out = system.ok("POST", "/mowers/m1/commands", json={"command": "return_to_start"})
        assert out["accepted"] and f"the start of mission {m['id']}" in out["reason"]
        back_id = out["data"]["mission_id"]
        assert math.dist(out["data"]["target"], start) < 1e-6
        assert system.mission(m["id"])["state"] == "aborted"  # the paused mission ends as the mower leaves

        back = system.wait_state(back_id, "completed", 300)
        assert back["purpose"] == "way_back" and back["way_back_to"] == f"the start of mission {m['id']}"
        assert back["transitions"][-1]["reason"].startswith("arrived: standing")
        wait_for(lambda: standing(system), 60, "standstill at the start")
        x, y = cutter_of(system.ok("GET", "/mowers/m1")["telemetry"])
        tx, ty = FRAME.to_local(*start)
        miss = math.hypot(x - tx, y - ty)
        print(
            f"way back: {out['data']['length_m']} m planned in {out['data']['planning_seconds']} s; "
            f"stands {miss:.2f} m from the start"
        )
        assert miss < TOLERANCE_M

        # it drove the way (not carried there), its cutter off all the way
        driven = [
            x["telemetry"] for x in live.of_type("telemetry") if x["telemetry"]["mission_id"] == back_id
        ]
        assert len(driven) > 20
        assert not any(t["cutting"] or t["blade_on"] for t in driven)
        assert max(t["speed_mps"] for t in driven) > 0.3
        assert not any(in_pond(*FRAME.to_local(t["lon"], t["lat"])) for t in driven)
        audit = system.ok("GET", "/audit", params={"action": "mower.way_back"})["entries"]
        assert audit and audit[0]["result"] == "arrived" and f"mission {back_id}" in audit[0]["detail"]
        sent = system.ok("GET", "/audit", params={"action": "command.return_to_start"})["entries"]
        assert [e["result"] for e in sent] == ["accepted", "refused"]
        # the way back is no plan to mow the field with
        assert [p["id"] for p in system.ok("GET", f"/fields/{field['id']}/plans")] == [plan["id"]]

        send_across_the_pond(system, live, (tx, ty))
    finally:
        live.close()


@ON_SQLITE
def test_a_way_back_is_refused_with_the_reason(system):
    system.register("m1")
    system.start_agent("m1")
    system.wait_online("m1")

    r = system.api("POST", "/mowers/m1/commands", json={"command": "return_to_start"})
    assert r.status_code == 409 and "no mission whose start" in r.json()["detail"], r.text
    # the mower waits at its home, 20 m outside the only field: no way inside a field leads there
    system.ok("POST", "/fields", json={"name": "lawn", "geometry": lawn_with_pond()})
    r = system.api("POST", "/mowers/m1/commands", json={"command": "return_home"})
    assert r.status_code == 409 and "not in one field" in r.json()["detail"], r.text
    r = system.api("POST", "/mowers/m1/commands", json={"command": "return_to_start", "point": [8.54, 47.37]})
    assert r.status_code == 422 and "return_home only" in r.text

    system.ok("POST", "/mowers/m1/commands", json={"command": "estop"})
    wait_for(lambda: system.ok("GET", "/mowers/m1")["telemetry"]["safety"], 30, "e-stop in telemetry")
    r = system.api("POST", "/mowers/m1/commands", json={"command": "return_home", "point": [8.5403, 47.3703]})
    assert r.status_code == 409 and "emergency-stopped; reset the stop first" in r.json()["detail"], r.text
    refused = system.ok("GET", "/audit", params={"action": "command.return_home"})["entries"]
    assert [e["result"] for e in refused] == ["refused", "refused"]
    assert "emergency-stopped" in refused[0]["detail"]


def send_across_the_pond(system, live, start: tuple[float, float]) -> None:
    """From the start to a point given with return_home, across the pond: the straight way crosses it."""
    tx, ty = start
    ux, uy = 35 - tx, 30 - ty
    far = math.hypot(ux, uy)
    px = min(46.0, max(24.0, 35 + 8 * ux / far))
    py = min(36.0, max(24.0, 30 + 8 * uy / far))
    assert LineString([start, (px, py)]).intersects(POND)
    point = list(FRAME.to_wgs84(px, py))
    out = system.ok("POST", "/mowers/m1/commands", json={"command": "return_home", "point": point})
    across = system.wait_state(out["data"]["mission_id"], "completed", 300)
    assert across["way_back_to"] == "home"
    wait_for(lambda: standing(system), 60, "standstill across the pond")
    tel = system.ok("GET", "/mowers/m1")["telemetry"]
    miss = math.dist(FRAME.to_local(tel["lon"], tel["lat"]), (px, py))  # its rear axle on the point
    print(
        f"across the pond: {out['data']['length_m']} m planned in {out['data']['planning_seconds']} s; "
        f"stands {miss:.2f} m from the point"
    )
    assert miss < TOLERANCE_M
    driven = [
        x["telemetry"]
        for x in live.of_type("telemetry")
        if x["telemetry"]["mission_id"] == out["data"]["mission_id"]
    ]
    assert not any(in_pond(*FRAME.to_local(t["lon"], t["lat"])) for t in driven)
