"""A field in two parts, driven to the end: backend and a simulated agent as separate processes over Zenoh.

The planner joins the parts with a forward transit marked ``"leaves_field": true`` where no way inside the
field exists; the mower is sent that mark with the plan and its geofence allows exactly that corridor, so the
hop is driven without an ``outside_field`` halt.
"""

from __future__ import annotations

import pytest
from shapely.geometry import LineString, MultiPolygon, Point, Polygon

from tests.system.test_fleet_missions import FRAME

PLAN = {"pattern": "round_trip", "headland_passes": 0, "angle_deg": 0}


def two_parts(w: float, h: float, gap: float, x0: float = 20.0, y0: float = 20.0) -> MultiPolygon:
    """Two w x h m lawns side by side, ``gap`` m of something else between them (local metres)."""
    return MultiPolygon(
        [Polygon([(x, y0), (x + w, y0), (x + w, y0 + h), (x, y0 + h)]) for x in (x0, x0 + w + gap)]
    )


def to_wgs84(field: MultiPolygon) -> dict:
    rings = [[[list(p) for p in FRAME.coords_to_wgs84(list(part.exterior.coords))]] for part in field.geoms]
    return {"type": "MultiPolygon", "coordinates": rings}


def local(coords) -> list[tuple[float, float]]:
    return [FRAME.to_local(lon, lat) for lon, lat in coords]


# bounded by its own waits (600 s for the mission), not the suite's 300 s default: at a load of 48 on two
# cores the simulated mower was still mowing when the default ended the test
@pytest.mark.timeout(900)
def test_a_two_part_field_is_mown_to_the_end_through_the_marked_hop(sqlite_system):
    system = sqlite_system  # the hop is the mower's business: one database is enough
    system.register("m1")
    system.start_agent("m1")
    system.wait_online("m1")
    # two 12 x 8 m lawns 6 m apart: swaths and turns on each and the hop between them, in half the driving of
    # two 16 x 12 m ones (two 10 x 6 m lawns are too narrow for the mower's body to turn in)
    lawns = two_parts(12.0, 8.0, 6.0)
    field = system.ok("POST", "/fields", json={"name": "two lawns", "geometry": to_wgs84(lawns)})
    plan = system.ok("POST", f"/fields/{field['id']}/plans", json={**PLAN, "mower_id": "m1"})
    hops = [f for f in plan["geojson"]["features"] if f["properties"].get("leaves_field")]
    assert len(hops) == 1, [f["properties"] for f in plan["geojson"]["features"]]
    assert (hops[0]["properties"]["kind"], hops[0]["properties"]["direction"]) == ("transit", "forward")
    hop = LineString(local(hops[0]["geometry"]["coordinates"]))
    assert not lawns.contains(hop)  # the hop does leave the field

    m = system.ok("POST", "/missions", json={"plan_id": plan["id"], "mower_id": "m1"})
    system.ok("POST", f"/missions/{m['id']}/dispatch")
    done = system.wait_state(m["id"], "completed", 600)

    states = [t["to_state"] for t in done["transitions"]]
    assert states == ["pending", "dispatched", "running", "completed"], states
    alerts = {a["code"] for a in system.ok("GET", "/alerts") if a["mission_id"] == m["id"]}
    assert not alerts & {"outside_field", "off_path"}, alerts
    # the stored track is on both lawns and on the hop between them, off the field
    track = system.ok("GET", f"/missions/{m['id']}/track")
    points = [Point(p) for f in track["features"] for p in local(f["geometry"]["coordinates"])]
    assert all(any(part.contains(p) for p in points) for part in lawns.geoms)
    assert any(hop.distance(p) < 0.5 and lawns.distance(p) > 1.0 for p in points)
    # both lawns mown as planned: the covered fraction is the plan's prediction
    predicted = 1.0 - plan["stats"]["predicted_missed_fraction"]
    # at least what the plan predicts (the live raster counts the cells the deck touches, so on two small
    # lawns it reads a few points more)
    assert predicted - 0.02 <= done["covered_fraction"] <= 1.0, (done["covered_fraction"], predicted)
