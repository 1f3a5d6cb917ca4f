"""One field, two simulated mowers: the backend and two agents as separate processes over Zenoh TCP. The
field is split between them, each mows its region to the end, and together they mow what the fleet plan
predicted."""

from __future__ import annotations

import math
from datetime import datetime

import numpy as np
import pytest
import shapely

from backend.planning.fleet_schedule import bodies as outline_at
from backend.planning.types import PlanParams
from backend.planning.vehicle import plan_params
from protocol.vehicle import VehicleProfile
from tests.system.harness import wait_for
from tests.system.test_fleet_missions import FRAME, rectangle

ON_SQLITE = pytest.mark.parametrize("database", [None], ids=["sqlite"])
SOUTH, NORTH = (38.0, 8.0), (38.0, 56.0)  # local metres of FRAME: where the two mowers wait


def home(xy: tuple[float, float]) -> str:
    lon, lat = FRAME.to_wgs84(*xy)
    return f"{lon:.7f},{lat:.7f}"


def start_mowers(system, homes: dict[str, tuple[float, float]]) -> None:
    """Registers and starts a simulated agent for each mower, waiting at its home (local metres)."""
    for mower, at in homes.items():
        system.register(mower)
        system.start_agent(mower, "--home", home(at))


def closest_approach(live, bodies: dict[str, PlanParams]) -> tuple[float, int]:
    """The smallest distance between the two mowers' body outlines, placed at their reported poses (the
    cutter centre in the field's frame and the body's heading), each sample against the other mower's
    latest one, in the order the live feed brought them; and how many pairs were compared."""
    last: dict[str, tuple[float, float, float]] = {}
    best, pairs = math.inf, 0
    for msg in live.of_type("telemetry"):
        mower, t = msg["mower_id"], msg["telemetry"]
        if mower not in bodies or not t.get("mission_id") or t.get("x") is None:
            continue
        last[mower] = (t["x"], t["y"], math.radians(90.0 - t["heading_deg"]))  # compass to x east
        if len(last) == 2:
            outlines = [
                outline_at(bodies[m], np.array([last[m][:2]]), np.array([last[m][2]])) for m in bodies
            ]
            best = min(best, float(shapely.distance(outlines[0][0], outlines[1][0])))
            pairs += 1
    return best, pairs


@pytest.mark.timeout(900)  # whole missions of two mowers one after another: minutes on a loaded machine
@ON_SQLITE
def test_two_mowers_share_a_field_and_mow_it_together(system):
    start_mowers(system, {"south": SOUTH, "north": NORTH})
    live = system.live()
    try:
        field = system.ok("POST", "/fields", json={"name": "shared", "geometry": rectangle(36, 24)})
        system.wait_online("south")
        system.wait_online("north")
        fp = system.ok("POST", f"/fields/{field['id']}/fleet-plans", json={"mower_ids": ["north", "south"]})
        assert len(fp["plans"]) == 2
        assert fp["safety_distance_m"] == 5.0
        assert fp["predicted_min_distance_m"] >= fp["safety_distance_m"]
        # each mower got the region on its own side of the field
        by_mower = {p["mower_id"]: p for p in fp["plans"]}
        assert by_mower["south"]["position"] != by_mower["north"]["position"]
        south_lat = max(c[1] for c in by_mower["south"]["region"]["coordinates"][0])
        north_lat = min(c[1] for c in by_mower["north"]["region"]["coordinates"][0])
        assert south_lat < FRAME.to_wgs84(0, 44)[1] and north_lat > FRAME.to_wgs84(0, 20)[1]

        fm = system.ok("POST", "/fleet-missions", json={"fleet_plan_id": fp["id"]})
        assert fm["errors"] == []
        # a mower whose start is delayed (to keep it from meeting the other) waits, the other sets off
        delay = {p["position"]: p["start_delay_s"] for p in fp["plans"]}
        for m in fm["missions"]:
            if delay[m["position"]] > 0:
                assert m["state"] == "pending" and m["dispatch_at"] is not None, m
            else:
                assert m["state"] in ("dispatched", "running") and m["dispatch_at"] is None, m
        for m in fm["missions"]:
            system.wait_state(m["id"], "completed", 600)
        done = wait_for(
            lambda: (f := system.ok("GET", f"/fleet-missions/{fm['id']}"))["finished"] and f, 60, "finished"
        )
        assert [m["state"] for m in done["missions"]] == ["completed", "completed"]
        assert done["makespan_s"] > 0
        # the waiting one was dispatched when its delay (plan seconds, at the agents' 10x) had passed
        started = {m["position"]: datetime.fromisoformat(m["started_at"]) for m in done["missions"]}
        lag = (max(started.values()) - min(started.values())).total_seconds()
        assert lag >= 0.9 * max(delay.values()) / system.time_scale, (lag, delay)
        # together they mowed what the plan predicted, within two points, and more than either alone
        assert done["covered_fraction"] >= done["predicted_covered_fraction"] - 0.02, done
        assert done["covered_fraction"] > max(m["covered_fraction"] for m in done["missions"]) + 0.3
        # they never came closer than the safety distance, body outline to body outline
        profiles = {m: system.ok("GET", f"/mowers/{m}")["vehicle"] for m in ("south", "north")}
        outlines = {m: plan_params(VehicleProfile.model_validate(v)) for m, v in profiles.items()}
        gap, pairs = closest_approach(live, outlines)
        print(f"closest approach of the two mowers: {gap:.2f} m over {pairs} pairs of poses")
        assert pairs > 100
        assert gap >= fp["safety_distance_m"], gap
    finally:
        live.close()
