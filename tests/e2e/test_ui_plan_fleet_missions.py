"""Planning, the fleet and a mission's life in the browser, with the contract's JSON answered by a stub
(fleet_stub.py) so that each step (planner answer, mower position, state change, alert) is under the
test's control."""

import json
import re
from pathlib import Path

import pytest
from fleet_stub import FleetStub, lonlat
from playwright.sync_api import expect

LON0, LAT0 = 7.0, 46.0  # south-west corner of a 200 m x 150 m field


@pytest.fixture
def stub(page, server) -> FleetStub:
    ring = [lonlat(LON0, LAT0, x, y) for x, y in [(0, 0), (200, 0), (200, 150), (0, 150), (0, 0)]]
    server.api(
        "POST",
        "/fields",
        json={"name": "Airfield strip", "geometry": {"type": "Polygon", "coordinates": [ring]}},
    ).raise_for_status()
    s = FleetStub(LON0, LAT0)
    s.mowers = [
        {
            "id": "m1",
            "name": "Mower 1",
            "online": True,
            "approved": True,
            "last_seen": "2026-12-13T06:00:00+00:00",
            "telemetry": {
                **dict(zip(("lon", "lat"), lonlat(LON0, LAT0, -10, -10), strict=True)),
                "heading_deg": 90.0,
                "speed_mps": 0.0,
                "fix_quality": 4,
                "power": {"battery_pct": 87.0, "fuel_pct": 64.0},
            },
            "mission_id": None,
        },
        {
            "id": "m2",
            "name": "Mower 2",
            "online": False,
            "approved": False,
            "last_seen": None,
            "telemetry": None,
            "mission_id": None,
        },
    ]
    s.install(page)
    return s


def plan_the_field(ui, page) -> None:
    ui.field_item("Airfield strip").click()
    page.get_by_test_id("plan-field").click()
    ui.fill({"plan-cut-width": "2.4", "plan-turn-radius": "2.77"})
    page.get_by_test_id("plan-submit").click()
    expect(page.get_by_test_id("plan-stats")).to_contain_text("Path length")


def test_plan_form_preview_and_figures(ui, page, stub):
    ui.login("operator")
    ui.field_item("Airfield strip").click()
    page.get_by_test_id("plan-field").click()
    ui.fill(
        {
            "plan-cut-width": "2.4",
            "plan-turn-radius": "60",
            "plan-pattern": "boustrophedon",
            "plan-headland": "1",
            "plan-angle": "90",
        }
    )
    page.get_by_test_id("plan-submit").click()
    expect(page.get_by_test_id("plan-error")).to_contain_text("turning radius does not fit")

    page.get_by_test_id("plan-turn-radius").fill("2.77")
    page.get_by_test_id("plan-submit").click()
    stats = page.get_by_test_id("plan-stats")
    for text in ("12.35 km", "2 h 17 min", "1.23 %", "Swaths", "Reversals", "1 piece, 1.4 m²"):
        expect(stats).to_contain_text(text)
    expect(page.get_by_test_id("plan-error")).to_be_hidden()
    expect(page.get_by_test_id("plan-list")).to_contain_text("Plan 100")
    assert [p["params"] for p in stub.plans.values()] == [
        {
            "cut_width_m": 2.4,
            "min_turn_radius_m": 2.77,
            "pattern": "boustrophedon",
            "headland_passes": 1,
            "angle_deg": 90,
        }
    ]
    # the preview is drawn on one canvas, with every kind of segment in its own colour
    colours = page.evaluate(
        """() => {
            const c = document.querySelector('.leaflet-overlay-pane canvas');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            const seen = new Set();
            for (let i = 0; i < d.length; i += 4) {
                if (d[i + 3] === 255) seen.add(`${d[i]},${d[i + 1]},${d[i + 2]}`);
            }
            return [...seen];
        }"""
    )
    # swath, headland, turn, reversing, and the marker of the piece left uncut
    for rgb in ("21,128,61", "109,40,217", "234,88,12", "220,38,38", "185,28,28"):
        assert rgb in colours, f"no pixel of {rgb} in the plan preview"
    expect(page.get_by_test_id("plan-legend")).to_contain_text("Reversing")
    ui.screenshot("plan_preview.png")


def test_fleet_list_markers_and_a_mission_from_dispatch_to_report(ui, page, stub):
    ui.login("operator")
    plan_the_field(ui, page)
    assert "angle_deg" not in stub.plans[100]["params"]  # an empty angle leaves it to the planner

    m1 = page.get_by_test_id("mower-list").locator("[data-mower-id=m1]")
    expect(m1).to_contain_text("RTK fixed")
    expect(m1).to_contain_text("battery 87 %")
    expect(m1).to_contain_text("fuel 64 %")
    expect(m1).to_contain_text("idle")
    m2 = page.get_by_test_id("mower-list").locator("[data-mower-id=m2]")
    expect(m2).to_contain_text("offline")
    expect(m2).to_contain_text("not approved")
    expect(m2.get_by_test_id("approve-mower")).to_be_hidden()  # admins approve
    marker = page.locator(".mf-mower[data-mower-id=m1] svg")
    expect(marker).to_have_attribute("style", re.compile(r"rotate\(90deg\)"))
    m1.click()
    expect(m1).to_have_class(re.compile("selected"))

    expect(page.get_by_test_id("dispatch-plan")).to_have_value("100")
    page.get_by_test_id("dispatch-mower").select_option("m1")
    page.get_by_test_id("dispatch-submit").click()
    state = page.get_by_test_id("mission-state")
    expect(state).to_have_text("dispatched")
    assert "POST /missions" in stub.requests and "POST /missions/7/dispatch" in stub.requests
    expect(state).to_be_in_viewport()  # the card stays in view
    expect(page.locator(".mf-mower[data-mower-id=m1]")).to_have_class(re.compile("focused"))

    stub.mission_state(7, "running", 0.25, 0.25)
    for k in range(6):
        stub.telemetry("m1", 3.6, 10.0 + 20 * k, 0.0, mission_id=7, progress=0.25, cutting=True)
    expect(state).to_have_text("running")
    progress = page.get_by_test_id("mission-progress")
    expect(progress).to_have_attribute("aria-valuenow", "25")
    expect(page.locator(".mf-mower[data-mower-id=m1] svg")).to_have_attribute(
        "style", re.compile(r"rotate\(0deg\)")
    )
    expect(page.locator("path[fill='#22c55e']")).to_have_count(1)  # the mowed area so far

    page.get_by_test_id("mission-pause").click()
    expect(state).to_have_text("paused")
    expect(page.get_by_test_id("mission-pause")).to_be_disabled()
    page.get_by_test_id("mission-resume").click()
    expect(state).to_have_text("running")

    stub.alert("m1", "obstacle", "person ahead at 4 m; halted")
    banner = page.get_by_test_id("alert-banner")
    expect(banner).to_contain_text("Obstacle")
    expect(banner).to_contain_text("Mower 1 — Something is in the mower's way and it has stopped")
    expect(banner.get_by_test_id("alert-detail")).to_have_text(" (person ahead at 4 m; halted)")
    expect(page.get_by_test_id("alert-count")).to_have_text("1 alert")
    ui.screenshot("mission_running_with_alert.png")
    banner.get_by_test_id("alert-ack").click()
    expect(banner).to_be_hidden()
    assert stub.acknowledged == [1]

    stub.mission_state(7, "running", 0.5, 0.48)
    expect(progress).to_have_attribute("aria-valuenow", "50")
    page.get_by_test_id("mission-abort").click()
    expect(state).to_have_text("aborted")
    for control in ("mission-pause", "mission-resume", "mission-abort"):
        expect(page.get_by_test_id(control)).to_be_disabled()

    page.get_by_test_id("mission-history").locator("[data-mission-id='7']").click()
    report = page.get_by_test_id("mission-report")
    expect(report.get_by_test_id("report-area")).to_have_text("1.44 ha (14,400 m²)")
    expect(report.get_by_test_id("report-duration")).to_have_text("42 min 30 s")
    expect(report.get_by_test_id("report-missed")).to_have_text("1.56 ha (15,600 m²) · 52.00 %")
    with page.expect_download() as dl:
        report.get_by_test_id("export-track").click()
    track = json.loads(Path(dl.value.path()).read_text())
    assert track["features"][0]["properties"]["kind"] == "swath"
    with page.expect_download() as dl:
        report.get_by_test_id("export-coverage").click()
    assert json.loads(Path(dl.value.path()).read_text())["geometry"]["type"] == "Polygon"
    ui.screenshot("mission_report.png")


def test_admin_approves_a_new_mower(ui, page, stub):
    ui.login("admin")
    m2 = page.get_by_test_id("mower-list").locator("[data-mower-id=m2]")
    expect(m2).to_contain_text("not approved")
    m2.get_by_test_id("approve-mower").click()
    expect(m2).not_to_contain_text("not approved")
    assert "POST /mowers/m2/approve" in stub.requests


def test_live_feed_reconnects_after_a_drop_and_a_refused_token_ends_the_session(ui, page, stub):
    ui.login("operator")
    live = page.get_by_test_id("live-status")
    expect(live).to_have_text("live")
    stub.sockets[0].close(code=1011, reason="server restart")
    expect(live).not_to_have_text("live")
    expect(live).to_have_text("live")  # back after the first backoff step (1 s)
    assert len(stub.sockets) == 2

    stub.telemetry("m1", 50.0, 50.0, 180.0)  # the new connection delivers
    expect(page.locator(".mf-mower[data-mower-id=m1] svg")).to_have_attribute(
        "style", re.compile(r"rotate\(180deg\)")
    )

    stub.sockets[1].close(code=4401, reason="token has been revoked; log in again")
    expect(page.get_by_test_id("login-submit")).to_be_visible()


def test_a_corner_can_be_placed_on_top_of_a_mower(ui, page, stub):
    ui.login("operator")
    ui.goto(*reversed(lonlat(LON0, LAT0, -10, -10)))  # the map centred on mower m1
    marker = page.locator(".mf-mower[data-mower-id=m1]")
    expect(marker).to_be_visible()
    page.get_by_test_id("draw-field").click()
    ui.click_polygon([(0, 0), (200, 0), (200, 150), (0, 150)])  # the first corner right on the marker
    page.get_by_test_id("field-name").fill("Around the mower")
    page.get_by_test_id("save-field").click()
    expect(ui.field_item("Around the mower")).to_be_visible()
    expect(ui.field_item("Around the mower")).to_be_in_viewport()  # no jump to the fleet
    marker.click()  # once drawing is over, a click on a mower shows it in the fleet list
    expect(page.get_by_test_id("tab-fleet")).to_have_class(re.compile("active"))
    expect(page.get_by_test_id("mower-list")).to_be_in_viewport()
    expect(page.get_by_test_id("mower-list").locator("[data-mower-id=m1]")).to_have_class(
        re.compile("selected")
    )
