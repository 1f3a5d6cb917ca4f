"""Remote control from the browser against the real backend and a simulated mower over Zenoh: the emergency
stop (one mower, and all), its reset after a confirmation, the deck height; each command audited; a viewer
sees none of the buttons."""

from __future__ import annotations

import math
import sqlite3

import pytest
from playwright.sync_api import expect

from tests.e2e.conftest import PASSWORD, _login, one_sim_mower_server
from tests.e2e.driving import CameRound
from tests.system.harness import wait_for

HOME_LON, HOME_LAT = 8.5400, 47.3700


@pytest.fixture(scope="module")
def backend(tmp_path_factory):
    data = tmp_path_factory.mktemp("e2e-remote-control")
    with one_sim_mower_server(data, (HOME_LON, HOME_LAT)) as srv:
        user = {"username": "viewer", "password": PASSWORD, "role": "viewer"}
        srv.api("POST", "/users", json=user).raise_for_status()
        srv.tokens["viewer"] = _login(srv.base, "viewer", PASSWORD)
        yield srv, data / "mowfleet.db"


@pytest.fixture(scope="module")
def server(backend):
    return backend[0]


def audited(db_path, action: str) -> list[tuple[str, str, str]]:
    with sqlite3.connect(db_path) as db:
        return db.execute(
            "SELECT username, target, result FROM audit_log WHERE action = ? ORDER BY id", (action,)
        ).fetchall()


def safety(server) -> str:
    return server.api("GET", "/mowers/sim-1").json()["telemetry"].get("safety") or ""


def test_emergency_stop_of_the_chosen_mower_and_of_all_then_reset(ui, page, server, backend):
    db_path = backend[1]
    wait_for(lambda: server.api("GET", "/mowers/sim-1").json().get("online"), 120, "the simulated mower")
    ui.login("admin")
    expect(page.get_by_test_id("estop-all")).to_be_visible()  # always in the top bar
    page.get_by_test_id("mower-list").locator("[data-mower-id=sim-1]").click()
    control = page.get_by_test_id("control-panel")
    expect(control).to_contain_text("Simulated mower 1")

    control.get_by_test_id("estop-mower").click()
    expect(page.get_by_test_id("control-notice")).to_contain_text("Emergency stop sent")
    wait_for(lambda: "e-stop" in safety(server), 60, "the mower to report its emergency stop")
    assert audited(db_path, "command.estop") == [("admin", "sim-1", "accepted")]

    # the reset asks first; keeping it stopped sends nothing
    control.get_by_test_id("estop-reset").click()
    confirm = page.get_by_test_id("estop-reset-confirm")
    expect(confirm).to_be_visible()
    confirm.get_by_role("button", name="Keep stopped").click()
    expect(confirm).to_be_hidden()
    assert audited(db_path, "command.estop_reset") == []
    control.get_by_test_id("estop-reset").click()
    page.get_by_test_id("estop-reset-yes").click()
    expect(page.get_by_test_id("control-notice")).to_contain_text("Emergency stop reset")
    wait_for(lambda: "e-stop" not in safety(server), 60, "the stop to be cleared")
    assert audited(db_path, "command.estop_reset") == [("admin", "sim-1", "accepted")]

    # the deck: a height out of range is refused in the form, one in range is sent
    control.get_by_test_id("deck-height").fill("40")
    control.get_by_test_id("deck-set").click()
    expect(page.get_by_test_id("control-error")).to_contain_text("between 8 and 30 cm")
    control.get_by_test_id("deck-height").fill("14")
    control.get_by_test_id("deck-set").click()
    expect(page.get_by_test_id("control-notice")).to_contain_text("Deck set to 14 cm")
    assert audited(db_path, "command.deck_height") == [("admin", "sim-1", "accepted")]

    # on the map, beside the follow button, the chosen mower's stop is one click away too
    on_map = page.get_by_test_id("estop-chosen")
    expect(on_map).to_have_text("Stop Simulated mower 1")
    on_map.click()
    wait_for(lambda: "e-stop" in safety(server), 60, "the stop from the map to reach the mower")
    assert audited(db_path, "command.estop") == [("admin", "sim-1", "accepted")] * 2
    server.api("POST", "/mowers/sim-1/commands", json={"command": "estop_reset"}).raise_for_status()
    wait_for(lambda: "e-stop" not in safety(server), 60, "the stop to be cleared")

    # one click stops the whole fleet
    page.get_by_test_id("estop-all").click()
    expect(page.get_by_test_id("estop-all-result")).to_have_text("1 mower stopped")
    wait_for(lambda: "e-stop" in safety(server), 60, "the fleet stop to reach the mower")
    assert audited(db_path, "command.estop") == [("admin", "sim-1", "accepted")] * 3
    ui.screenshot("remote_control_estop.png")
    server.api("POST", "/mowers/sim-1/commands", json={"command": "estop_reset"})


def test_a_viewer_sees_no_remote_control(ui, page, server):
    ui.login("viewer")
    expect(page.get_by_test_id("mower-list").locator("[data-mower-id=sim-1]")).to_be_visible()
    page.get_by_test_id("mower-list").locator("[data-mower-id=sim-1]").click()
    controls = ("estop-all", "estop-chosen", "control-panel", "estop-mower", "deadman", "record-start")
    for testid in (*controls, "return-start", "return-home"):
        expect(page.get_by_test_id(testid)).to_have_count(0)


def test_manual_drive_moves_the_mower_only_while_the_dead_man_button_is_held(ui, page, server, backend):
    from protocol.geo import LocalFrame

    frame = LocalFrame(HOME_LON, HOME_LAT)

    def where() -> tuple[float, float]:
        t = server.api("GET", "/mowers/sim-1").json()["telemetry"]
        return frame.to_local(t["lon"], t["lat"])

    wait_for(lambda: "e-stop" not in safety(server), 60, "no emergency stop latched")
    ui.login("admin")
    page.get_by_test_id("mower-list").locator("[data-mower-id=sim-1]").click()
    deadman = page.get_by_test_id("deadman")
    deadman.scroll_into_view_if_needed()
    start = where()
    box = deadman.bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    wait_for(lambda: math.dist(where(), start) > 1.0, 60, "the mower to drive while the button is held")
    page.mouse.up()

    def standing() -> tuple[float, float] | None:  # two reports a second apart in the same place
        before = where()
        page.wait_for_timeout(1000)
        now = where()
        return now if math.dist(now, before) < 0.05 else None

    # let go: the mower stops once the last command's hold runs out (however late a loaded machine reports
    # it; a mower that drives on never stands) and stays where it stopped
    stopped = wait_for(standing, 60, "the mower to stop when the button is let go")
    page.wait_for_timeout(2000)
    assert math.dist(where(), stopped) < 0.3
    assert ("admin", "sim-1", "accepted") in audited(backend[1], "command.manual_drive")


def test_a_boundary_recorded_by_driving_a_loop_by_hand_becomes_a_field(ui, page, server, backend):
    from protocol.geo import LocalFrame

    frame = LocalFrame(HOME_LON, HOME_LAT)

    def where() -> tuple[float, float]:
        t = server.api("GET", "/mowers/sim-1").json()["telemetry"]
        return frame.to_local(t["lon"], t["lat"])

    ui.login("admin")
    page.get_by_test_id("mower-list").locator("[data-mower-id=sim-1]").click()
    page.get_by_test_id("record-start").click()
    expect(page.get_by_test_id("control-notice")).to_contain_text("Recording")
    page.get_by_test_id("manual-speed").fill("1")
    page.get_by_test_id("manual-steer").fill("30")  # full lock: a circle of about the turning radius
    came_round = CameRound(where)

    deadman = page.get_by_test_id("deadman")
    deadman.scroll_into_view_if_needed()
    box = deadman.bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    try:
        wait_for(came_round, 90, "the mower to drive a full circle while the button is held")
    finally:
        page.mouse.up()
    page.get_by_test_id("record-name").fill("Driven loop")
    page.get_by_test_id("record-stop").click()
    expect(page.get_by_test_id("control-notice")).to_contain_text("Field “Driven loop” made")
    expect(ui.field_item("Driven loop")).to_be_visible()
    [field] = [f for f in server.api("GET", "/fields").json() if f["name"] == "Driven loop"]
    # a circle of diameter about the farthest the mower got from where it started
    far = came_round.far
    assert 0.5 * math.pi * (far / 2) ** 2 < field["area_m2"] < 1.5 * math.pi * (far / 2) ** 2
    assert ("admin", "sim-1", "accepted") in audited(backend[1], "command.record_boundary_start")
