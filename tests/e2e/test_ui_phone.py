"""The operator's screen on a phone (390 x 844, touch) against the real backend and a simulated mower: the
map fills the screen and the panels are a sheet pulled up by touch; the emergency stop and the selected
mower's state stay in view; hold-to-drive and boundary recording work with a finger; and axe-core finds no
violations on the login page and the operator's screen, on a phone and on a desktop."""

from __future__ import annotations

import math

import pytest
from playwright.sync_api import expect

from tests.e2e.axe import violations
from tests.e2e.conftest import UI, one_sim_mower_server
from tests.e2e.driving import CameRound
from tests.system.harness import wait_for

HOME_LON, HOME_LAT = 8.5400, 47.3740


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with one_sim_mower_server(tmp_path_factory.mktemp("e2e-phone"), (HOME_LON, HOME_LAT)) as srv:
        srv.add_user("operator")
        wait_for(lambda: srv.api("GET", "/mowers/sim-1").json().get("online"), 120, "the simulated mower")
        yield srv


@pytest.fixture
def phone(phone_page, server) -> UI:
    return UI(phone_page, server)


class Finger:
    """Touches through Chromium's input pipeline (touch events, and the pointer events made of them)."""

    def __init__(self, page) -> None:
        self.page = page
        self.cdp = page.context.new_cdp_session(page)

    def _send(self, kind: str, x: float | None = None, y: float | None = None) -> None:
        points = [] if x is None else [{"x": x, "y": y}]
        self.cdp.send("Input.dispatchTouchEvent", {"type": kind, "touchPoints": points})

    def down(self, x: float, y: float) -> None:
        self._send("touchStart", x, y)

    def move(self, x: float, y: float) -> None:
        self._send("touchMove", x, y)

    def up(self) -> None:
        self._send("touchEnd")

    def drag(self, start: tuple[float, float], end: tuple[float, float], steps: int = 8) -> None:
        self.down(*start)
        for k in range(1, steps + 1):
            self.move(start[0] + (end[0] - start[0]) * k / steps, start[1] + (end[1] - start[1]) * k / steps)
        self.up()

    def hold_on(self, locator) -> None:
        box = locator.bounding_box()
        self.down(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)


def centre(locator) -> tuple[float, float]:
    box = locator.bounding_box()
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2


def settled_centre(locator) -> tuple[float, float]:
    """The centre of an element that may still be moving (the sheet's height eases in 0.18 s, longer on
    a busy machine): read once two reads 0.1 s apart agree, so a drag starts where the element will be."""
    last = None
    for _ in range(100):
        here = centre(locator)
        if here == last:
            return here
        last = here
        locator.page.wait_for_timeout(100)
    raise AssertionError(f"{locator} never stood still: last at {last}")


def on_top(page, locator) -> bool:
    """Whether the element is what a tap at its centre reaches (nothing covers it)."""
    x, y = centre(locator)
    return locator.evaluate(
        "(el, [x, y]) => { const t = document.elementFromPoint(x, y); return t === el || el.contains(t); }",
        [x, y],
    )


def assert_no_violations(page, where: str) -> None:
    found = violations(page)
    assert found == [], f"axe on {where}: " + "; ".join(
        f"{v['id']} ({v['impact']}): {v['help']} at {v['nodes']}" for v in found
    )


def test_axe_finds_no_violations_on_the_login_page_and_the_operators_screen(ui, page, phone, phone_page):
    for pg, name in ((page, "desktop"), (phone_page, "phone")):
        pg.goto("/")
        pg.get_by_test_id("login-user").wait_for()
        assert_no_violations(pg, f"the login page ({name})")
    ui.login("admin")
    expect(page.get_by_test_id("mower-list").locator("[data-mower-id=sim-1]")).to_be_visible()
    assert_no_violations(page, "the operator's screen (desktop)")
    phone.login("admin")
    expect(phone_page.get_by_test_id("mower-strip")).to_contain_text("online")
    assert_no_violations(phone_page, "the operator's screen (phone, sheet lowered)")
    phone_page.get_by_test_id("tab-control").tap()
    expect(phone_page.get_by_test_id("control-panel")).to_be_visible()
    assert_no_violations(phone_page, "the operator's screen (phone, sheet pulled up)")


def test_on_a_phone_the_map_fills_the_screen_and_the_sheet_is_pulled_up_by_touch(phone, phone_page):
    pg = phone_page
    phone.login("operator")
    map_box = pg.get_by_test_id("map").bounding_box()
    assert map_box["width"] >= 385 and map_box["height"] >= 0.85 * (844 - 48)
    sheet = pg.locator("aside.sidebar")
    expect(sheet).to_have_attribute("data-sheet", "peek")
    lowered = sheet.bounding_box()
    assert lowered["height"] < 0.2 * 844
    strip = pg.get_by_test_id("mower-strip")
    expect(strip).to_contain_text("Simulated mower 1")
    expect(strip.get_by_test_id("strip-online")).to_have_text("online")
    expect(strip.get_by_test_id("mower-fix")).to_be_visible()
    for testid in ("estop-all", "estop-chosen", "mower-strip"):
        assert on_top(pg, pg.get_by_test_id(testid)), f"{testid} is covered"

    finger = Finger(pg)
    handle = pg.get_by_test_id("sheet-handle")
    x, y = settled_centre(handle)
    finger.drag((x, y), (x, 844 * 0.25))
    expect(sheet).to_have_attribute("data-sheet", "full")
    x, y = settled_centre(handle)
    assert sheet.bounding_box()["height"] > 0.7 * 844
    expect(pg.get_by_test_id("fleet-panel")).to_be_visible()
    # the emergency stop and the mower's state stay where a thumb finds them
    assert on_top(pg, pg.get_by_test_id("estop-all"))
    finger.drag((x, y), (x, 800))
    expect(sheet).to_have_attribute("data-sheet", "peek")
    # a tap on the handle opens it half way; choosing a mower there names it in the strip
    handle.tap()
    expect(sheet).to_have_attribute("data-sheet", "half")
    pg.get_by_test_id("tab-fleet").tap()
    pg.get_by_test_id("mower-list").locator("[data-mower-id=sim-1]").tap()
    expect(pg.get_by_test_id("estop-chosen")).to_have_text("Stop Simulated mower 1")
    for testid in ("estop-all", "estop-chosen", "mower-strip"):
        assert on_top(pg, pg.get_by_test_id(testid)), f"{testid} is covered with the sheet half up"
    phone.screenshot("phone_sheet_half.png")


def test_hold_to_drive_and_boundary_recording_with_a_finger(phone, phone_page, server):
    from protocol.geo import LocalFrame

    pg = phone_page
    frame = LocalFrame(HOME_LON, HOME_LAT)

    def where() -> tuple[float, float]:
        t = server.api("GET", "/mowers/sim-1").json()["telemetry"]
        return frame.to_local(t["lon"], t["lat"])

    phone.login("operator")
    finger = Finger(pg)
    pg.get_by_test_id("tab-fleet").tap()
    pg.get_by_test_id("mower-list").locator("[data-mower-id=sim-1]").tap()
    pg.get_by_test_id("tab-control").tap()
    pg.get_by_test_id("record-start").tap()
    expect(pg.get_by_test_id("control-notice")).to_contain_text("Recording")
    pg.get_by_test_id("manual-speed").fill("1")
    pg.get_by_test_id("manual-steer").fill("30")
    deadman = pg.get_by_test_id("deadman")
    deadman.scroll_into_view_if_needed()
    came_round = CameRound(where)
    finger.hold_on(deadman)
    try:
        expect(deadman).to_have_class("deadman held")
        wait_for(came_round, 90, "the mower to drive a full circle while the finger holds the button")
    finally:
        finger.up()
    expect(deadman).not_to_have_class("deadman held")
    pg.wait_for_timeout(1500)  # the last command's hold runs out
    stopped = where()
    pg.wait_for_timeout(2000)
    assert math.dist(where(), stopped) < 0.3  # finger lifted: the mower stays where it stopped
    pg.get_by_test_id("record-name").fill("Phone loop")
    pg.get_by_test_id("record-stop").tap()
    expect(pg.get_by_test_id("control-notice")).to_contain_text("Field “Phone loop” made")
    assert [f for f in server.api("GET", "/fields").json() if f["name"] == "Phone loop"]
    phone.screenshot("phone_boundary_recorded.png")


def test_on_a_phone_a_schedule_is_made_and_deleted_in_the_sheet(phone, phone_page, server):
    pg = phone_page
    ring = [[HOME_LON, HOME_LAT + 0.0001], [HOME_LON + 0.0002, HOME_LAT + 0.0001]]
    ring += [[HOME_LON + 0.0002, HOME_LAT + 0.0002], [HOME_LON, HOME_LAT + 0.0002], ring[0]]
    body = {"name": "Phone lawn", "geometry": {"type": "Polygon", "coordinates": [ring]}}
    field = server.api("POST", "/fields", json=body).json()
    plan = server.api("POST", f"/fields/{field['id']}/plans", json={"mower_id": "sim-1"}, timeout=120)
    assert plan.status_code == 201, plan.text
    phone.login("operator")
    pg.get_by_test_id("tab-schedules").tap()
    expect(pg.locator("aside.sidebar")).to_have_attribute("data-sheet", "half")
    form = pg.get_by_test_id("schedule-form")
    expect(form.get_by_test_id("schedule-source")).to_have_value(f"plan:{plan.json()['id']}")
    form.get_by_test_id("schedule-name").fill("Weekend mornings")
    form.get_by_test_id("schedule-day-sat").tap()
    form.get_by_test_id("schedule-day-sun").tap()
    form.get_by_test_id("schedule-start").fill("07:30")
    form.get_by_test_id("schedule-not-after").fill("12:00")
    form.get_by_test_id("schedule-timezone").fill("Europe/Zurich")
    form.get_by_test_id("schedule-create").tap()
    item = pg.get_by_test_id("schedule-list").locator(
        "[data-testid=schedule-item]", has_text="Weekend mornings"
    )
    expect(item).to_contain_text("Sat Sun at 07:30 (Europe/Zurich)")
    expect(item).to_contain_text("done by 12:00")
    expect(item.get_by_test_id("schedule-last")).to_have_text("Not run yet")
    [made] = server.api("GET", "/schedules").json()
    assert made["days"] == ["sat", "sun"] and made["not_after"] == "12:00"
    assert made["created_by"] == "operator" and made["next_start"]
    assert on_top(pg, pg.get_by_test_id("estop-all"))
    item.get_by_test_id("schedule-delete").tap()
    expect(item).to_have_count(0)
    assert server.api("GET", "/schedules").json() == []
