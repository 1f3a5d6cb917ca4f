"""The operator's whole workflow in a real Chromium against the real backend and a simulated mower over Zenoh:
log in, draw a field with mouse clicks, plan with the form's defaults, dispatch, watch the mower move and the
mowed area grow, pause, resume, abort, and read the mission's report."""

from __future__ import annotations

import re
import time

import pytest
from playwright.sync_api import expect

from tests.e2e.conftest import one_sim_mower_server
from tests.system.harness import wait_for

HOME_LON, HOME_LAT = 8.5400, 47.3700  # where the simulated mower is parked
# pixels from the map centre at zoom 18: a 65 x 40 m lawn whose south edge is a few metres north of the
# parked mower (the planner and the percentages of progress the test waits for are quicker on it than on a
# 130 x 80 m one)
FIELD = [(-80, 0), (80, 0), (80, 100), (-80, 100)]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """This module's own backend, with one simulated mower running ten times faster than real time."""
    with one_sim_mower_server(tmp_path_factory.mktemp("e2e-real-fleet"), (HOME_LON, HOME_LAT)) as srv:
        yield srv


def _field_id(server) -> int:
    return server.api("GET", "/fields").json()[0]["id"]


# the mission runs on the wall clock: its own waits bound it, not the suite's 300 s default
@pytest.mark.timeout(900)
def test_a_new_users_first_mission_with_the_form_defaults_runs_then_pause_resume_abort(ui, page, server):
    """The new user's path: draw, plan with the form's defaults, dispatch to the simulated mower, and the
    mission runs (the form's defaults once planned a 2.4 m cut for a 1.2 m deck, and the mission failed)."""
    wait_for(
        lambda: (m := server.api("GET", "/mowers/sim-1").json()).get("online") and m.get("vehicle"),
        120,
        "the simulated mower and its profile",
    )
    ui.login("admin")
    ui.goto(HOME_LAT + 0.0004, HOME_LON)
    page.get_by_test_id("draw-field").click()
    ui.click_polygon(FIELD)
    page.get_by_test_id("field-name").fill("Browser lawn")
    page.get_by_test_id("save-field").click()
    item = ui.field_item("Browser lawn")
    expect(item).to_be_visible()
    item.click()

    page.get_by_test_id("plan-field").click()
    # a new user changes nothing: the form starts from the simulated mower's announced profile
    expect(page.get_by_test_id("plan-vehicle")).to_have_value("mower:sim-1")
    expect(page.get_by_test_id("plan-vehicle-info")).to_contain_text("1.2 m deck")
    expect(page.get_by_test_id("plan-cut-width")).to_have_value("1.2")
    page.get_by_test_id("plan-submit").click()
    stats = page.get_by_test_id("plan-stats")
    expect(stats).to_contain_text("Swaths", timeout=120_000)
    expect(stats).to_contain_text("Body clearance")
    expect(stats).to_contain_text("Reversals")
    # the field is wider east-west than north-south: the planner runs its swaths east-west, and the figures
    # and the compass on the map say so in the same words (a bearing clockwise from north)
    compass = page.get_by_test_id("swath-compass")
    expect(compass).to_contain_text(re.compile(r"Swaths \d+\.\d° from north \(E–W\)"))
    bearing = compass.locator(".mf-compass-text").inner_text().removeprefix("Swaths ")
    expect(stats).to_contain_text(bearing)
    ui.screenshot("real_plan_preview.png")
    assert server.api("GET", "/missions").json() == []
    plan = max(server.api("GET", f"/fields/{_field_id(server)}/plans").json(), key=lambda p: p["id"])
    assert plan["params"]["mower_id"] == "sim-1" and plan["params"]["vehicle"]["cut_width_m"] == 1.2
    assert plan["stats"]["cut_width_m"] == 1.2 and plan["stats"]["violations"] == 0

    mower = page.get_by_test_id("mower-list").locator("[data-mower-id=sim-1]")
    expect(mower).to_contain_text("RTK fixed")
    page.get_by_test_id("plan-to-mission").click()
    option = page.get_by_test_id("dispatch-mower").locator("option[value=sim-1]")
    expect(option).to_contain_text("fits this plan")
    expect(page.get_by_test_id("dispatch-mower")).to_have_value("sim-1")
    page.get_by_test_id("dispatch-submit").click()
    state = page.get_by_test_id("mission-state")
    expect(state).to_have_text(re.compile("dispatched|running"), timeout=60_000)
    expect(state).to_have_text("running", timeout=60_000)

    # the mower drives the plan: its marker moves and the progress bar and mowed area grow
    marker = page.locator(".mf-mower[data-mower-id=sim-1]")
    first = marker.bounding_box()
    progress = page.get_by_test_id("mission-progress")
    wait_for(lambda: int(progress.get_attribute("aria-valuenow") or 0) >= 2, 120, "progress in the browser")
    moved = marker.bounding_box()
    assert abs(moved["x"] - first["x"]) + abs(moved["y"] - first["y"]) > 10
    expect(page.locator("path[fill='#22c55e']").first).to_be_visible(timeout=60_000)  # mowed area drawn
    ui.screenshot("real_mission_running.png")

    page.get_by_test_id("mission-pause").click()
    expect(state).to_have_text("paused", timeout=60_000)
    paused_at = int(progress.get_attribute("aria-valuenow"))
    time.sleep(2.0)
    assert int(progress.get_attribute("aria-valuenow")) <= paused_at + 1
    page.get_by_test_id("mission-resume").click()
    expect(state).to_have_text("running", timeout=60_000)
    wait_for(lambda: int(progress.get_attribute("aria-valuenow") or 0) > paused_at + 2, 180, "progress again")

    page.get_by_test_id("mission-abort").click()
    expect(state).to_have_text("aborted", timeout=60_000)
    mission = server.api("GET", "/missions").json()[0]
    assert mission["state"] == "aborted" and mission["covered_fraction"] > 0.01
    states = [t["to_state"] for t in server.api("GET", f"/missions/{mission['id']}").json()["transitions"]]
    assert states == ["pending", "dispatched", "running", "paused", "running", "aborted"]
    ui.screenshot("real_mission_aborted.png")

    # the report of the finished mission, from the track and transitions the backend stored
    page.get_by_test_id("mission-close").click()
    report = page.get_by_test_id("mission-report")
    expect(report).to_contain_text(f"mission {mission['id']} (aborted)")
    expect(report.get_by_test_id("report-mowing")).to_contain_text(re.compile(r"· [\d.,]+ k?m$"))
    stops = report.get_by_test_id("report-stops")
    expect(stops).to_contain_text("paused for")
    expect(stops).to_contain_text("aborted")
    figures = server.api("GET", f"/missions/{mission['id']}/report").json()
    assert figures["mowing_distance_m"] > 1.0 and figures["mowed_area_m2"] > 0
    with page.expect_download() as dl:
        report.get_by_test_id("export-report-csv").click()
    assert dl.value.suggested_filename == f"mission-{mission['id']}-report.csv"
    ui.screenshot("real_mission_report.png")
