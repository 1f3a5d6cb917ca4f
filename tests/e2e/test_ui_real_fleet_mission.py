"""One field, two mowers, in a real Chromium against the real backend and simulated mowers over Zenoh:
the operator splits the field between them in the plan panel, sees each region in its own colour with each
mower's time and the makespan, dispatches both at once, watches both missions progress and the field mowed
by both together grow, pauses one mower while the other goes on and resumes it; hands a paused mower's
remainder to an idle third mower; a viewer sees the same card without a button; the card works on a phone."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import expect

from protocol.geo import LocalFrame
from tests.e2e.axe import violations
from tests.e2e.conftest import UI, one_sim_mower_server
from tests.system.harness import wait_for

HOME_LON, HOME_LAT = 8.5450, 47.3760  # where the simulated mowers are parked, 5 m apart
FRAME = LocalFrame(HOME_LON, HOME_LAT)
MOWERS = ("sim-1", "sim-2")  # the fleet; a third stands idle
IDLE = "sim-3"


def ring(x0: float, y0: float, w: float, h: float) -> list[list[float]]:
    corners = [(x0, y0), (x0 + w, y0), (x0 + w, y0 + h), (x0, y0 + h), (x0, y0)]
    return [list(FRAME.to_wgs84(x, y)) for x, y in corners]


@pytest.fixture(autouse=True)
def no_fields() -> None:
    """The fields stay: a field whose plans missions drove cannot be deleted (each test makes its own)."""


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """This module's own backend with three simulated mowers running ten times faster than real time."""
    data = tmp_path_factory.mktemp("e2e-real-fleet-mission")
    with one_sim_mower_server(data, (HOME_LON, HOME_LAT), extra_env={"MOWFLEET_SIM_MOWERS": "3"}) as srv:
        srv.add_user("viewer")
        for mower in (*MOWERS, IDLE):
            wait_for(
                lambda m=mower: (
                    (r := srv.api("GET", f"/mowers/{m}").json()).get("online") and r.get("vehicle")
                ),
                120,
                f"the simulated mower {mower} and its profile",
            )
        yield srv


def progress_of(card, mower: str) -> int:
    bar = card.locator(f"[data-mower-id={mower}]").get_by_test_id("fleet-member-progress")
    return int(bar.get_attribute("aria-valuenow") or 0)


# two missions run on the wall clock: their own waits bound the test, not the suite's default
@pytest.mark.timeout(600)
def test_two_mowers_share_a_field_from_the_ui(ui, page, server):
    # a strip north of where the mowers stand, 70 m x 36 m, made by the API: drawing is tested elsewhere
    geometry = {"type": "Polygon", "coordinates": [ring(-30, 20, 70, 36)]}
    field = server.api("POST", "/fields", json={"name": "Runway strip", "geometry": geometry}).json()
    ui.login("admin")
    ui.field_item("Runway strip").click()
    page.get_by_test_id("plan-field").click()

    section = page.get_by_test_id("fleet-plan-section")
    submit = section.get_by_test_id("fleet-plan-submit")
    expect(submit).to_be_disabled()  # one mower is not a fleet
    for mower in MOWERS:
        section.get_by_test_id("fleet-mowers").locator(f"input[data-mower-id={mower}]").check()
    expect(submit).to_have_text("Split among 2 mowers")
    submit.click()

    # the figures: each mower's estimated time, the makespan and the predicted missed share
    result = section.get_by_test_id("fleet-plan-result")
    expect(result).to_contain_text("Fleet plan", timeout=120_000)
    fp = server.api("GET", f"/fields/{field['id']}/fleet-plans").json()[-1]
    for part in fp["plans"]:
        row = result.get_by_test_id("fleet-plan-parts").locator(f"[data-mower-id={part['mower_id']}]")
        expect(row).to_contain_text(f"region {part['position'] + 1}")
        expect(row.get_by_test_id("fleet-part-time")).to_have_text(re.compile(r"\d+ (min|s)"))
    makespan = result.get_by_test_id("fleet-makespan")
    expect(makespan).to_have_text(re.compile(r"\d+ (min|s)"))
    missed = f"{fp['predicted_missed_fraction'] * 100:.2f} %"
    expect(result.get_by_test_id("fleet-missed")).to_have_text(missed)

    # two regions on the map, each in its own colour, each owned by its mower
    regions = page.locator("path.mf-fleet-region")
    expect(regions).to_have_count(2)
    strokes = {regions.nth(i).get_attribute("stroke") for i in range(2)}
    owners = {regions.nth(i).get_attribute("data-mower-id") for i in range(2)}
    assert len(strokes) == 2 and owners == set(MOWERS)
    swatches = {
        result.locator(f"[data-mower-id={m}] .fleet-swatch").evaluate(
            "el => getComputedStyle(el).backgroundColor"
        )
        for m in MOWERS
    }
    assert len(swatches) == 2
    ui.screenshot("real_fleet_plan.png")
    assert server.api("GET", "/missions").json() == []

    # dispatch all: one mission per mower, followed on one card
    result.get_by_test_id("fleet-dispatch").click()
    card = page.get_by_test_id("fleet-mission-card")
    expect(card).to_be_visible()
    for mower in MOWERS:
        expect(card.locator(f"[data-mower-id={mower}]").get_by_test_id("fleet-member-state")).to_have_text(
            "running", timeout=60_000
        )
    wait_for(
        lambda: all(progress_of(card, m) >= 2 for m in MOWERS), 120, "both mowers' progress in the browser"
    )
    union = card.get_by_test_id("fleet-covered")
    wait_for(
        lambda: int(union.get_attribute("aria-valuenow") or 0) >= 2, 60, "the field mowed by both together"
    )
    expect(card.get_by_test_id("fleet-mission-makespan")).to_contain_text("Running for")
    expect(page.locator("path.mf-fleet-mowed").first).to_be_visible(timeout=60_000)  # mowed areas drawn
    fm_id = server.api("GET", "/fleet-missions").json()[0]["id"]
    both_together = server.api("GET", f"/fleet-missions/{fm_id}").json()
    assert both_together["covered_fraction"] > max(m["covered_fraction"] for m in both_together["missions"])
    ui.screenshot("real_fleet_mission_running.png")

    # pause one mower: it stops, the other goes on; then it goes on too
    first, second = MOWERS
    row = card.locator(f"[data-mower-id={first}]")
    row.get_by_test_id("fleet-member-pause").click()
    expect(row.get_by_test_id("fleet-member-state")).to_have_text("paused", timeout=60_000)
    expect(row.get_by_test_id("fleet-handover")).to_be_visible()  # its remainder could go to the idle mower
    expect(row.get_by_test_id("fleet-handover-to")).to_have_value(IDLE)
    paused_at, other_at = progress_of(card, first), progress_of(card, second)
    wait_for(lambda: progress_of(card, second) > other_at + 1, 120, "the other mower goes on")
    assert progress_of(card, first) <= paused_at + 1
    states = {
        m["mower_id"]: m["state"] for m in server.api("GET", f"/fleet-missions/{fm_id}").json()["missions"]
    }
    assert states == {first: "paused", second: "running"}
    ui.screenshot("real_fleet_mission_one_paused.png")
    row.get_by_test_id("fleet-member-resume").click()
    expect(row.get_by_test_id("fleet-member-state")).to_have_text("running", timeout=60_000)
    expect(row.get_by_test_id("fleet-handover")).to_be_hidden()
    wait_for(lambda: progress_of(card, first) > paused_at + 1, 120, "the paused mower goes on again")

    # after a reload the card finds the fleet mission again, its regions back on the map
    page.reload()
    page.get_by_test_id("role-badge").wait_for()
    page.get_by_test_id("tab-missions").click()
    expect(card).to_be_visible()
    expect(card).to_contain_text(f"Fleet mission {fm_id}")
    expect(regions).to_have_count(2)

    # pause all, then abort all: the card says finished
    card.get_by_test_id("fleet-pause-all").click()
    for mower in MOWERS:
        expect(card.locator(f"[data-mower-id={mower}]").get_by_test_id("fleet-member-state")).to_have_text(
            "paused", timeout=60_000
        )
    card.get_by_test_id("fleet-abort-all").click()
    expect(card.get_by_test_id("fleet-mission-state")).to_have_text("finished", timeout=60_000)
    assert server.api("GET", f"/fleet-missions/{fm_id}").json()["finished"]


def test_a_viewer_follows_the_fleet_mission_without_buttons_and_the_card_fits_a_phone(
    browser, server, phone_page
):
    geometry = {"type": "Polygon", "coordinates": [ring(-30, 20, 70, 36)]}
    fld = server.api("POST", "/fields", json={"name": "Apron", "geometry": geometry}).json()
    r = server.api("POST", f"/fields/{fld['id']}/fleet-plans", json={"mower_ids": list(MOWERS)})
    assert r.status_code == 201, r.text
    r = server.api("POST", "/fleet-missions", json={"fleet_plan_id": r.json()["id"]})
    assert r.status_code == 201, r.text
    fm = r.json()
    context = browser.new_context(base_url=server.base, viewport={"width": 1400, "height": 900})
    try:
        page = context.new_page()
        UI(page, server).login("viewer")
        card = page.get_by_test_id("fleet-mission-card")
        expect(card).to_contain_text(f"Fleet mission {fm['id']}")
        expect(card.get_by_test_id("fleet-members").locator("li")).to_have_count(2)
        for mower in MOWERS:
            expect(card.locator(f"[data-mower-id={mower}]")).to_contain_text("Mowed")
        expect(card.locator("button:visible")).to_have_count(0)
        expect(card.locator("select")).to_have_count(0)
        expect(page.locator("path.mf-fleet-region")).to_have_count(2)
        page.get_by_test_id("field-list").locator("li", has_text="Apron").click()
        expect(page.get_by_test_id("fleet-plan-section")).to_contain_text("Fleet plan")
        expect(page.get_by_test_id("fleet-plan-form")).to_have_count(0)
        expect(page.get_by_test_id("fleet-dispatch")).to_have_count(0)
    finally:
        context.close()

    # an operator on a phone: the card is in the sheet, nothing wider than the screen, no axe violations
    phone = UI(phone_page, server)
    phone.login("admin")
    phone_page.get_by_test_id("tab-missions").click()
    card = phone_page.get_by_test_id("fleet-mission-card")
    expect(card).to_contain_text(f"Fleet mission {fm['id']}")
    card.get_by_test_id("fleet-pause-all").scroll_into_view_if_needed()
    expect(card.get_by_test_id("fleet-pause-all")).to_be_visible()
    width = phone_page.evaluate("() => document.documentElement.clientWidth")
    for box in [card.bounding_box(), *(b.bounding_box() for b in card.locator("button:visible").all())]:
        assert box["x"] >= 0 and box["x"] + box["width"] <= width + 1, box
    found = violations(phone_page)
    assert not found, found
    phone.screenshot("real_fleet_mission_phone.png")
    card.get_by_test_id("fleet-abort-all").click()
    expect(card.get_by_test_id("fleet-mission-state")).to_have_text("finished")


def test_a_paused_mowers_part_is_handed_over_to_an_idle_mower_from_the_card(ui, page, server):
    """The third simulated mower stands idle: the paused mower's remainder goes to it, which starts where the
    first stopped; the other member, still on its own region, is offered but cannot take it."""
    geometry = {"type": "Polygon", "coordinates": [ring(-30, 20, 70, 36)]}
    fld = server.api("POST", "/fields", json={"name": "Taxiway", "geometry": geometry}).json()
    fp = server.api("POST", f"/fields/{fld['id']}/fleet-plans", json={"mower_ids": list(MOWERS)}).json()
    fm = server.api("POST", "/fleet-missions", json={"fleet_plan_id": fp["id"]}).json()
    first, second = MOWERS
    try:
        ui.login("admin")
        page.get_by_test_id("tab-missions").click()
        card = page.get_by_test_id("fleet-mission-card")
        expect(card).to_contain_text(f"Fleet mission {fm['id']}")
        row = card.locator(f"[data-mower-id={first}]")
        expect(row.get_by_test_id("fleet-member-state")).to_have_text("running", timeout=60_000)
        expect(row.get_by_test_id("fleet-handover")).to_be_hidden()  # a mower at work keeps its part
        wait_for(lambda: progress_of(card, first) >= 2, 120, "the first mower's progress")
        row.get_by_test_id("fleet-member-pause").click()
        expect(row.get_by_test_id("fleet-member-state")).to_have_text("paused", timeout=60_000)
        target = row.get_by_test_id("fleet-handover-to")
        expect(target.locator("option")).to_have_text(
            ["Simulated mower 2 (its own region is not done)", "Simulated mower 3"]
        )
        expect(target.locator("option[value=sim-2]")).to_be_disabled()
        expect(target).to_have_value(IDLE)
        ui.screenshot("real_fleet_handover_offered.png")
        with page.expect_request(lambda r: r.url.endswith(f"/fleet-missions/{fm['id']}/reassign")) as sent:
            row.get_by_test_id("fleet-handover-submit").click()
        assert sent.value.post_data_json == {"from_mower_id": first, "to_mower_id": IDLE}

        # the idle mower's row joins the card in the same colour, and it mows on from where the first stopped
        taker = card.locator(f"[data-mower-id={IDLE}]")
        expect(taker).to_contain_text("Takes over from Simulated mower 1")
        expect(taker.get_by_test_id("fleet-member-state")).to_have_text("running", timeout=60_000)
        expect(row.get_by_test_id("fleet-member-state")).to_have_text("aborted")
        expect(row).to_contain_text("Handed over to Simulated mower 3")
        expect(row.get_by_test_id("fleet-handover")).to_be_hidden()
        assert row.evaluate("el => getComputedStyle(el).borderLeftColor") == taker.evaluate(
            "el => getComputedStyle(el).borderLeftColor"
        )
        wait_for(lambda: progress_of(card, IDLE) > 0, 120, "the idle mower mows the rest")
        expect(card.get_by_test_id("fleet-mission-error")).to_be_hidden()
        got = server.api("GET", f"/fleet-missions/{fm['id']}").json()["missions"]
        handed = next(m for m in got if m["mower_id"] == first)
        took = next(m for m in got if m["mower_id"] == IDLE)
        assert took["takes_over_mission_id"] == handed["id"] and took["plan_id"] == handed["plan_id"]
        ui.screenshot("real_fleet_handover_done.png")

        # the other member stopped too (aborted: it may still wait for its delayed start, when only abort
        # applies): nobody is free to take its part, so the card does not ask
        other = card.locator(f"[data-mower-id={second}]")
        other.get_by_test_id("fleet-member-abort").click()
        expect(other.get_by_test_id("fleet-member-state")).to_have_text("aborted", timeout=60_000)
        expect(other.get_by_test_id("fleet-handover-to").locator("option:not([disabled])")).to_have_count(0)
        expect(other.get_by_test_id("fleet-handover-submit")).to_be_disabled()
    finally:
        server.api("POST", f"/fleet-missions/{fm['id']}/abort")
