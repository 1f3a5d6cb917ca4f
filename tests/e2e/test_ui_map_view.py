"""The map opens where the work is, and follows a mower: a real backend with a simulated mower over Zenoh."""

from __future__ import annotations

import math

import pytest
from playwright.sync_api import expect

from protocol.geo import LocalFrame
from tests.e2e.conftest import one_sim_mower_server
from tests.system.harness import wait_for

HOME_LON, HOME_LAT = 8.5400, 47.3700  # where the simulated mower is parked
FRAME = LocalFrame(HOME_LON, HOME_LAT)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """This module's own backend, with one simulated mower running ten times faster than real time."""
    with one_sim_mower_server(tmp_path_factory.mktemp("e2e-map-view"), (HOME_LON, HOME_LAT)) as srv:
        yield srv


def rectangle(x0: float, y0: float, x1: float, y1: float) -> dict:
    ring = FRAME.coords_to_wgs84([(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)])
    return {"type": "Polygon", "coordinates": [[list(p) for p in ring]]}


def inside(box: dict, outer: dict) -> bool:
    return (
        box["x"] >= outer["x"]
        and box["y"] >= outer["y"]
        and box["x"] + box["width"] <= outer["x"] + outer["width"]
        and box["y"] + box["height"] <= outer["y"] + outer["height"]
    )


def test_the_map_opens_on_the_fields_and_the_fleet_and_follows_a_mower(ui, page, server):
    wait_for(lambda: server.api("GET", "/mowers/sim-1").json().get("online"), 120, "the simulated mower")
    # the mower is parked 150 m south of the nearer field: a view of the fields alone leaves it out
    lawn = server.api("POST", "/fields", json={"name": "Lawn", "geometry": rectangle(-20, 150, 100, 210)})
    far = server.api("POST", "/fields", json={"name": "Far", "geometry": rectangle(600, 600, 700, 680)})
    assert lawn.status_code == 201 and far.status_code == 201

    ui.login("admin")
    mapbox = page.get_by_test_id("map").bounding_box()
    marker = page.locator(".mf-mower[data-mower-id=sim-1]")
    labels = page.locator(".mf-field-label")
    expect(labels).to_have_count(2)
    # not the world at zoom 2: both fields and the mower are on screen
    wait_for(
        lambda: (
            all(inside(labels.nth(k).bounding_box(), mapbox) for k in range(2))
            and marker.bounding_box() is not None
            and inside(marker.bounding_box(), mapbox)
        ),
        15,
        "the fields and the mower in view after login",
    )
    zoom = page.evaluate("JSON.parse(localStorage.getItem('mowfleet.view')).zoom")
    assert zoom >= 15
    ui.screenshot("map_opens_on_the_work.png")

    # a mission makes the mower drive; following it keeps it in the middle of the map
    plan = server.api("POST", f"/fields/{lawn.json()['id']}/plans", json={"mower_id": "sim-1"})
    assert plan.status_code == 201, plan.text
    mission = server.api("POST", "/missions", json={"plan_id": plan.json()["id"], "mower_id": "sim-1"})
    assert mission.status_code == 201, mission.text
    mission = mission.json()
    assert server.api("POST", f"/missions/{mission['id']}/dispatch").status_code == 200

    follow = page.get_by_test_id("follow-mower")
    expect(follow).to_be_disabled()  # no mower chosen yet
    page.get_by_test_id("mower-list").locator("[data-mower-id=sim-1]").click()
    expect(follow).to_have_text("Follow Simulated mower 1")
    follow.click()
    expect(follow).to_have_attribute("aria-pressed", "true")
    expect(follow).to_contain_text("Following")

    def position() -> tuple[float, float]:
        t = server.api("GET", "/mowers/sim-1").json()["telemetry"]
        return t["lon"], t["lat"]

    start = position()
    wait_for(lambda: math.dist(FRAME.to_local(*position()), FRAME.to_local(*start)) > 15, 60, "it to drive")
    cx, cy = mapbox["x"] + mapbox["width"] / 2, mapbox["y"] + mapbox["height"] / 2

    def centred() -> bool:
        b = marker.bounding_box()
        return b is not None and math.dist((b["x"] + b["width"] / 2, b["y"] + b["height"] / 2), (cx, cy)) < 25

    wait_for(centred, 60, "the followed mower in the middle of the map")

    # moving the map by hand stops following
    ui.drag((0, 0), (150, 100))
    expect(follow).to_have_attribute("aria-pressed", "false")
    expect(follow).to_have_text("Follow Simulated mower 1")
    server.api("POST", f"/missions/{mission['id']}/abort")
