"""A schedule made in the browser runs on the real backend's simulated mower when due, and the mission it
starts is driven to completion; its report shows the energy the mower's power model used, the map shows
what was mowed and what was missed, and the report and track are exported."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import pytest
from playwright.sync_api import expect

from protocol.geo import LocalFrame
from tests.e2e.conftest import one_sim_mower_server
from tests.e2e.minutes import DAYS, this_minute_utc
from tests.system.harness import wait_for

HOME_LON, HOME_LAT = 8.5400, 47.3720
FRAME = LocalFrame(HOME_LON, HOME_LAT)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """One simulated mower at twenty times real time; schedules are looked at every second."""
    data = tmp_path_factory.mktemp("e2e-schedule")
    env = {"MOWFLEET_SCHEDULE_CHECK_S": "1"}
    with one_sim_mower_server(data, (HOME_LON, HOME_LAT), time_scale=20, extra_env=env) as srv:
        srv.add_user("operator")
        yield srv


def small_field(server) -> int:
    """A 14 m by 10 m lawn just north of where the mower is parked: headland, swaths and turns in about
    570 s of the mower's time (its plan predicts 11 % missed in the corners the body cannot reach)."""
    ring = FRAME.coords_to_wgs84([(-7, 6), (7, 6), (7, 16), (-7, 16), (-7, 6)])
    body = {
        "name": "Schedule lawn",
        "geometry": {"type": "Polygon", "coordinates": [[list(p) for p in ring]]},
    }
    r = server.api("POST", "/fields", json=body)
    assert r.status_code == 201, r.text
    return r.json()["id"]


# the mission is mown on the wall clock: its own waits (up to 600 s) bound it, not the suite's 300 s default
@pytest.mark.timeout(1200)
def test_a_schedule_due_now_starts_a_mission_that_completes_with_its_report(ui, page, server):
    wait_for(
        lambda: (m := server.api("GET", "/mowers/sim-1").json()).get("online") and m.get("vehicle"),
        120,
        "the simulated mower and its profile",
    )
    field_id = small_field(server)
    r = server.api("POST", f"/fields/{field_id}/plans", json={"mower_id": "sim-1"}, timeout=120)
    assert r.status_code == 201, r.text
    plan_id = r.json()["id"]

    ui.login("operator")
    page.get_by_test_id("tab-schedules").click()
    form = page.get_by_test_id("schedule-form")
    expect(form.get_by_test_id("schedule-field").locator("option")).to_have_text(["Schedule lawn"])
    expect(form.get_by_test_id("schedule-source")).to_have_value(f"plan:{plan_id}")
    now = this_minute_utc()
    form.get_by_test_id("schedule-name").fill("Daily lawn")
    form.get_by_test_id(f"schedule-day-{DAYS[now.weekday()]}").check()
    form.get_by_test_id("schedule-start").fill(now.strftime("%H:%M"))
    form.get_by_test_id("schedule-timezone").fill("UTC")
    form.get_by_test_id("schedule-create").click()

    item = page.get_by_test_id("schedule-list").locator("[data-testid=schedule-item]", has_text="Daily lawn")
    expect(item).to_contain_text(f"at {now.strftime('%H:%M')} (UTC)")
    expect(item.get_by_test_id("schedule-last")).to_contain_text("Started: mission", timeout=30_000)
    [schedule] = server.api("GET", "/schedules").json()
    mission_id = schedule["last_result"]["mission_id"]
    expect(item.get_by_test_id("schedule-last")).to_have_text(
        f"Started: mission {mission_id} started on sim-1"
    )
    mission = server.api("GET", f"/missions/{mission_id}").json()
    assert mission["plan_id"] == plan_id and mission["created_by"] == "scheduler"
    ui.screenshot("real_schedule_started.png")

    done = wait_for(
        lambda: (
            (m := server.api("GET", f"/missions/{mission_id}").json())["state"] in ("completed", "failed")
            and m
        ),
        600,
        "the scheduled mission to end",
        every=1.0,
    )
    assert done["state"] == "completed", done["reason"]
    assert done["covered_fraction"] > 0.8

    page.get_by_test_id("tab-missions").click()
    page.locator(f"[data-mission-id='{mission_id}']").first.click()
    report = page.get_by_test_id("mission-report")
    expect(report).to_contain_text(f"mission {mission_id} (completed)")
    expect(report.get_by_test_id("report-energy")).to_contain_text("fuel", timeout=15_000)
    expect(report.get_by_test_id("report-energy")).to_contain_text("% of the tank")
    figures = settled_report(server, mission_id)
    energy = figures["energy"]
    assert energy["fuel_used_pct"] > 0 and energy["fuel_end_pct"] < energy["fuel_start_pct"]
    # the map: mowed in green, and what of the field the mission left, in its own layer
    expect(page.locator("path[fill='#22c55e']").first).to_be_visible(timeout=15_000)
    missed = server.api("GET", f"/missions/{mission_id}/coverage", params={"part": "missed"}).json()
    assert missed["properties"]["area_m2"] == pytest.approx(figures["missed_area_m2"], rel=0.05, abs=0.5)
    expect(page.locator("path.mf-missed").first).to_be_attached(timeout=15_000)
    ui.screenshot("real_schedule_report.png")

    with page.expect_download() as dl:
        report.get_by_test_id("export-report-csv").click()
    rows = list(csv.reader(io.StringIO(Path(dl.value.path()).read_text())))
    energy_rows = {name: value for section, name, value, _ in rows if section == "energy"}
    # the CSV holds the report's figures: the report as the backend has it once the file is down
    now = server.api("GET", f"/missions/{mission_id}/report").json()["energy"]
    assert float(energy_rows["fuel_used_pct"]) == pytest.approx(now["fuel_used_pct"], abs=0.01)
    with page.expect_download() as dl:
        report.get_by_test_id("export-track-kml").click()
    assert dl.value.suggested_filename == f"mission-{mission_id}-track.kml"
    assert "<LineString>" in Path(dl.value.path()).read_text()


def settled_report(server, mission_id: int) -> dict:
    """The report once the mission's track stops growing: the last samples, and any gap the backend asked
    the mower to replay, are stored a moment after the mission ends; the report holds what is stored."""
    seen: list[dict] = []

    def same_twice() -> dict | None:
        seen.append(server.api("GET", f"/missions/{mission_id}/report").json())
        settled = len(seen) >= 2 and all(
            seen[-1][k] == seen[-2][k] for k in ("track_points", "energy", "mowing_distance_m")
        )
        return seen[-1] if settled else None

    return wait_for(same_twice, 120, "the mission's track to be stored to its end", every=1.0)
