"""One field, two simulated mowers: the backend and two agents as separate processes over Zenoh TCP. The
field is split between them, each mows its region to the end, and together they mow what the fleet plan
predicted."""

from __future__ import annotations

import math

import pytest

from protocol.geo import LocalFrame
from tests.system.harness import wait_for
from tests.system.test_fleet_missions import FRAME, rectangle

ON_SQLITE = pytest.mark.parametrize("database", [None], ids=["sqlite"])
SOUTH, NORTH = (38.0, 8.0), (38.0, 56.0)  # local metres of FRAME: where the two mowers wait


def home(xy: tuple[float, float]) -> str:
    lon, lat = FRAME.to_wgs84(*xy)
    return f"{lon:.7f},{lat:.7f}"


def closest_approach(live, a: str, b: str, frame: LocalFrame) -> float:
    """The smallest distance between the two mowers' reported positions, each sample against the other
    mower's latest one, in the order the live feed brought them."""
    last: dict[str, tuple[float, float]] = {}
    best = math.inf
    for msg in live.of_type("telemetry"):
        mower = msg["mower_id"]
        if mower not in (a, b) or not msg["telemetry"].get("mission_id"):
            continue
        t = msg["telemetry"]
        last[mower] = frame.to_local(t["lon"], t["lat"])
        if len(last) == 2:
            best = min(best, math.dist(last[a], last[b]))
    return best


@ON_SQLITE
def test_two_mowers_share_a_field_and_mow_it_together(system):
    for mower, at in (("south", SOUTH), ("north", NORTH)):
        system.register(mower)
        system.start_agent(mower, "--home", home(at))
    live = system.live()
    try:
        field = system.ok("POST", "/fields", json={"name": "shared", "geometry": rectangle(36, 24)})
        system.wait_online("south")
        system.wait_online("north")
        fp = system.ok("POST", f"/fields/{field['id']}/fleet-plans", json={"mower_ids": ["north", "south"]})
        assert len(fp["plans"]) == 2
        # each mower got the region on its own side of the field
        by_mower = {p["mower_id"]: p for p in fp["plans"]}
        assert by_mower["south"]["position"] != by_mower["north"]["position"]
        south_lat = max(c[1] for c in by_mower["south"]["region"]["coordinates"][0])
        north_lat = min(c[1] for c in by_mower["north"]["region"]["coordinates"][0])
        assert south_lat < FRAME.to_wgs84(0, 44)[1] and north_lat > FRAME.to_wgs84(0, 20)[1]

        fm = system.ok("POST", "/fleet-missions", json={"fleet_plan_id": fp["id"]})
        assert fm["errors"] == []
        assert {m["state"] for m in fm["missions"]} <= {"dispatched", "running"}
        for m in fm["missions"]:
            system.wait_state(m["id"], "completed", 600)
        done = wait_for(
            lambda: (f := system.ok("GET", f"/fleet-missions/{fm['id']}"))["finished"] and f, 60, "finished"
        )
        assert [m["state"] for m in done["missions"]] == ["completed", "completed"]
        assert done["makespan_s"] > 0
        # together they mowed what the plan predicted, within two points, and more than either alone
        assert done["covered_fraction"] >= done["predicted_covered_fraction"] - 0.02, done
        assert done["covered_fraction"] > max(m["covered_fraction"] for m in done["missions"]) + 0.3
        frame = LocalFrame(*field["origin"])
        print(f"closest approach of the two mowers: {closest_approach(live, 'south', 'north', frame):.2f} m")
    finally:
        live.close()
