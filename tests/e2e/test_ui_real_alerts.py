"""Alerts, the low battery and a new mower, in the browser against the real backend and simulated mowers
over Zenoh: the mower's power model (started with a low battery) raises the alert, which an operator reads
and acknowledges; the battery shows in the fleet list and the selected mower's state, and a schedule due now
waits, saying why; an admin approves a mower the backend has just heard of."""

from __future__ import annotations

import subprocess
import sys

import pytest
from playwright.sync_api import expect

from tests.e2e.conftest import one_sim_mower_server
from tests.e2e.minutes import DAYS, this_minute_utc
from tests.support.ports import free_port
from tests.system.harness import wait_for

HOME_LON, HOME_LAT = 8.5400, 47.3760


@pytest.fixture(scope="module")
def backend(tmp_path_factory):
    """One simulated mower whose battery is at 15 % when it starts, in real time (the generator charges it
    slowly: it stays low for the module's tests); schedules are looked at every second."""
    data = tmp_path_factory.mktemp("e2e-alerts")
    link = f"tcp/127.0.0.1:{free_port()}"
    env = {"MOWFLEET_SIM_BATTERY_PCT": "15", "MOWFLEET_SCHEDULE_CHECK_S": "1", "MOWFLEET_ZENOH_LISTEN": link}
    with one_sim_mower_server(data, (HOME_LON, HOME_LAT), time_scale=1, extra_env=env) as srv:
        srv.add_user("operator")
        wait_for(lambda: srv.api("GET", "/mowers/sim-1").json().get("online"), 120, "the simulated mower")
        yield srv, link, data


@pytest.fixture(scope="module")
def server(backend):
    return backend[0]


def test_a_low_battery_alert_from_the_power_model_is_read_and_acknowledged(ui, page, server):
    def low_battery_alerts():
        return [a for a in server.api("GET", "/alerts").json() if a["code"] == "low_battery"]

    [raised] = wait_for(low_battery_alerts, 120, "the mower's low-battery alert")
    assert raised["mower_id"] == "sim-1" and raised["acknowledged_by"] is None
    ui.login("operator")
    item = page.get_by_test_id("alert-banner").locator("[data-alert-kind=low_battery]")
    expect(item).to_contain_text("Low battery")
    expect(item).to_contain_text("Simulated mower 1")
    expect(item).to_contain_text("The battery is getting low")
    # the level itself, from the same telemetry, in the fleet list and the selected mower's state
    row = page.get_by_test_id("mower-list").locator("[data-mower-id=sim-1]")
    battery = row.get_by_test_id("mower-battery")
    expect(battery).to_contain_text("battery 1")  # 15 % and charging slowly: in the teens
    expect(battery).to_have_class("chip bad")
    ui.screenshot("real_low_battery_alert.png")

    item.get_by_test_id("alert-ack").click()
    expect(item).to_have_count(0)
    [acked] = [a for a in server.api("GET", "/alerts").json() if a["id"] == raised["id"]]
    assert acked["acknowledged_by"] == "operator" and acked["acknowledged_at"]
    page.reload()
    page.get_by_test_id("role-badge").wait_for()
    expect(page.get_by_test_id("mower-list").locator("[data-mower-id=sim-1]")).to_be_visible()
    expect(page.get_by_test_id("alert-banner").locator("[data-alert-kind=low_battery]")).to_have_count(0)


def test_a_schedule_due_while_the_battery_is_low_waits_and_says_why(ui, page, server):
    ring = [[HOME_LON, HOME_LAT + 0.0001], [HOME_LON + 0.0002, HOME_LAT + 0.0001]]
    ring += [[HOME_LON + 0.0002, HOME_LAT + 0.0002], [HOME_LON, HOME_LAT + 0.0002], ring[0]]
    body = {"name": "Low battery lawn", "geometry": {"type": "Polygon", "coordinates": [ring]}}
    field = server.api("POST", "/fields", json=body).json()
    plan = server.api("POST", f"/fields/{field['id']}/plans", json={"mower_id": "sim-1"}, timeout=120)
    assert plan.status_code == 201, plan.text
    now = this_minute_utc()
    schedule = {
        "name": "Now",
        "field_id": field["id"],
        "plan_id": plan.json()["id"],
        "days": [DAYS[now.weekday()]],
        "start_time": "00:00",  # saved later in the day: today's run does not count ...
        "timezone": "UTC",
    }
    r = server.api("POST", "/schedules", json=schedule)
    assert r.status_code == 201, r.text
    # ... so it is moved to start now
    r = server.api(
        "PUT", f"/schedules/{r.json()['id']}", json={**schedule, "start_time": now.strftime("%H:%M")}
    )
    assert r.status_code == 200, r.text
    ui.login("operator")
    page.get_by_test_id("tab-schedules").click()
    last = (
        page.get_by_test_id("schedule-list")
        .locator("[data-testid=schedule-item]")
        .get_by_test_id("schedule-last")
    )
    expect(last).to_contain_text("Waiting: no approved idle mower with ≥ 50 % battery", timeout=30_000)
    expect(last).to_contain_text("sim-1 has 1")  # its battery, in the teens
    assert server.api("GET", "/missions").json() == []


def test_an_admin_approves_a_mower_the_backend_has_just_heard_of(ui, page, backend, tmp_path):
    server, link, _data = backend
    home = f"{HOME_LON + 0.0003:.6f},{HOME_LAT:.6f}"
    agent = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "onboard_agent.cli",
            "run",
            "--id",
            "new-1",
            "--sim",
            "--zenoh",
            link,
            "--state-dir",
            str(tmp_path / "agent"),
            "--home",
            home,
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        heard = wait_for(
            lambda: [m for m in server.api("GET", "/mowers").json() if m["id"] == "new-1"],
            60,
            "the new mower",
        )
        assert heard[0]["approved"] is False
        ui.login("operator")
        row = page.get_by_test_id("mower-list").locator("[data-mower-id=new-1]")
        expect(row).to_contain_text("not approved")
        expect(row.get_by_test_id("approve-mower")).to_be_hidden()  # an operator cannot approve
        ui.logout()
        ui.login("admin")
        row = page.get_by_test_id("mower-list").locator("[data-mower-id=new-1]")
        expect(row).to_contain_text("not approved")
        row.get_by_test_id("approve-mower").click()
        expect(row).not_to_contain_text("not approved")
        assert server.api("GET", "/mowers/new-1").json()["approved"] is True
        # approved, its telemetry is taken: it shows online with its fix
        expect(row.get_by_test_id("mower-online")).to_have_text("online", timeout=30_000)
        expect(row.get_by_test_id("mower-fix")).to_be_visible()
    finally:
        agent.terminate()
        agent.wait(15)
