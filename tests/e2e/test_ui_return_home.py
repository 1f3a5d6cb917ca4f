"""Sending a mower home from the browser, against the real backend and a simulated mower over Zenoh: the
mower, driven a few metres from its home inside a field, is sent back with *Return home* after a
confirmation, drives the way the backend planned and stands at its home; *Return to start* without a
mission says why not."""

from __future__ import annotations

import math
import time

import pytest
from playwright.sync_api import expect

from protocol.geo import LocalFrame
from tests.e2e.conftest import one_sim_mower_server
from tests.system.harness import wait_for

HOME_LON, HOME_LAT = 8.5400, 47.3780  # where the simulated mower is parked (its --home)
FRAME = LocalFrame(HOME_LON, HOME_LAT)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with one_sim_mower_server(tmp_path_factory.mktemp("e2e-return-home"), (HOME_LON, HOME_LAT)) as srv:
        yield srv


def where(server) -> tuple[float, float]:
    """Where the idle mower stands in FRAME (its antenna, at the rear axle)."""
    t = server.api("GET", "/mowers/sim-1").json()["telemetry"]
    return FRAME.to_local(t["lon"], t["lat"])


def speed(server) -> float:
    return abs(server.api("GET", "/mowers/sim-1").json()["telemetry"]["speed_mps"])


@pytest.mark.timeout(600)
def test_return_home_from_the_control_panel(ui, page, server):
    wait_for(
        lambda: (m := server.api("GET", "/mowers/sim-1").json()).get("online") and m.get("home"),
        120,
        "the simulated mower and its home point",
    )
    ring = FRAME.coords_to_wgs84([(-30, -30), (30, -30), (30, 30), (-30, 30), (-30, -30)])
    geometry = {"type": "Polygon", "coordinates": [[list(p) for p in ring]]}
    server.api("POST", "/fields", json={"name": "Home lawn", "geometry": geometry}).raise_for_status()
    home = FRAME.to_local(*server.api("GET", "/mowers/sim-1").json()["home"])
    assert math.dist(where(server), home) < 0.1  # it waits there
    # driven 6 m away by hand (each command good for 2 s of the mower's time)
    deadline = time.monotonic() + 120
    while math.dist(where(server), home) < 6.0 and time.monotonic() < deadline:
        drive = {"command": "manual_drive", "speed_mps": 1.0, "steering_deg": 0, "duration_s": 2.0}
        server.api("POST", "/mowers/sim-1/commands", json=drive).raise_for_status()
        time.sleep(0.1)
    wait_for(lambda: speed(server) < 0.01, 60, "the mower to stand")
    assert math.dist(where(server), home) > 5.0

    ui.login("admin")
    page.get_by_test_id("mower-list").locator("[data-mower-id=sim-1]").click()
    control = page.get_by_test_id("control-panel")
    control.get_by_test_id("return-start").click()
    page.get_by_test_id("return-yes").click()
    expect(page.get_by_test_id("control-error")).to_contain_text("no mission whose start it could return to")

    control.get_by_test_id("return-home").click()
    confirm = page.get_by_test_id("return-confirm")
    expect(confirm).to_contain_text("to its home point, cutter off")
    confirm.get_by_role("button", name="Stay").click()
    expect(confirm).to_be_hidden()
    control.get_by_test_id("return-home").click()
    page.get_by_test_id("return-yes").click()
    expect(page.get_by_test_id("control-notice")).to_contain_text("Driving back to home")

    [way] = server.api("GET", "/missions", params={"mower_id": "sim-1"}).json()
    assert way["purpose"] == "way_back" and way["way_back_to"] == "home"
    wait_for(lambda: server.api("GET", f"/missions/{way['id']}").json()["state"] == "completed", 240, "home")
    wait_for(lambda: speed(server) < 0.01, 60, "the mower to stand at home")
    miss = math.dist(where(server), home)
    print(f"return home: stands {miss:.2f} m from its home")
    assert miss < 0.5
    ui.screenshot("return_home.png")
