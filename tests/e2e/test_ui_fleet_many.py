"""A fleet of many mowers streaming telemetry: the mower list and the map show every one of them with its
latest state, and a fleet list fetched afterwards (older than the live feed) does not undo it."""

from __future__ import annotations

import math
import random
import re

from fleet_stub import FleetStub
from playwright.sync_api import expect

LON0, LAT0 = 7.0, 46.0  # the map's centre
ZOOM = 18
MOWERS = 40
ROUNDS = 4
SCALE = 256 * 2**ZOOM  # Web Mercator pixels around the world at ZOOM


def mercator_y(lat: float) -> float:
    return math.log(math.tan(math.pi / 4 + math.radians(lat) / 2))


def at_pixel(dx: float, dy: float) -> tuple[float, float]:
    """lon/lat of the point dx, dy pixels (east, south) of the map's centre at ZOOM."""
    lon = LON0 + dx * 360.0 / SCALE
    y = mercator_y(LAT0) - dy * 2 * math.pi / SCALE
    return lon, math.degrees(2 * math.atan(math.exp(y)) - math.pi / 2)


def final_state(i: int) -> dict:
    """Where mower i ends: on an 8 x 5 grid of 90 px around the centre, each with its own heading, battery
    and fix."""
    lon, lat = at_pixel(90.0 * (i % 8 - 3.5), 90.0 * (i // 8 - 2))
    return {
        "lon": lon,
        "lat": lat,
        "heading_deg": (37 * i) % 360,
        "battery": 95 - i,
        "fix_quality": 5 if i % 3 == 0 else 4,
    }


def test_every_mower_shows_its_latest_telemetry_in_the_list_and_on_the_map(ui, page):
    ids = [f"m{i:02d}" for i in range(MOWERS)]
    stub = FleetStub(LON0, LAT0)
    parked = dict(zip(("lon", "lat"), at_pixel(-3000, 3000), strict=True))
    stub.mowers = [
        {
            "id": mid,
            "name": f"Mower {mid}",
            "online": True,
            "approved": True,
            "last_seen": "2026-12-13T06:00:00+00:00",
            "telemetry": {**parked, "heading_deg": 0.0, "fix_quality": 1, "power": {"battery_pct": 50.0}},
            "mission_id": None,
        }
        for mid in ids
    ]
    stub.install(page)
    ui.login("operator")
    ui.goto(LAT0, LON0)
    expect(page.get_by_test_id("live-status")).to_have_text("live")
    expect(page.locator(".mf-mower")).to_have_count(MOWERS)

    # several samples per mower, the mowers interleaved in a different order each round; only the last
    # round's sample of each mower is its latest state (the list on the server still has the old one)
    rng = random.Random(6)
    for r in range(ROUNDS):
        for i in rng.sample(range(MOWERS), MOWERS):
            end = final_state(i)
            last = r == ROUNDS - 1
            lon, lat = (
                (end["lon"], end["lat"]) if last else at_pixel(rng.uniform(-500, 500), rng.uniform(-400, 400))
            )
            stub.clock += 0.01
            telemetry = {
                "t": stub.clock,
                "lon": lon,
                "lat": lat,
                "heading_deg": end["heading_deg"] if last else rng.randrange(360),
                "speed_mps": 1.5,
                "fix_quality": end["fix_quality"] if last else 2,
                "power": {"battery_pct": end["battery"] + (0 if last else ROUNDS - r)},
            }
            stub.push({"type": "telemetry", "mower_id": ids[i], "telemetry": telemetry})

    rows = page.get_by_test_id("mower-list").locator("li.mower")
    expect(rows).to_have_count(MOWERS)
    cx, cy = ui.map_centre()

    def check() -> None:
        for i, mid in enumerate(ids):
            end = final_state(i)
            row = page.get_by_test_id("mower-list").locator(f"[data-mower-id={mid}]")
            expect(row.get_by_test_id("mower-battery")).to_have_text(f"battery {end['battery']} %")
            fix = "RTK float" if end["fix_quality"] == 5 else "RTK fixed"
            expect(row.get_by_test_id("mower-fix")).to_have_text(fix)
            expect(row.get_by_test_id("mower-online")).to_have_text("online")
            marker = page.locator(f".mf-mower[data-mower-id={mid}]")
            expect(marker.locator("svg")).to_have_attribute(
                "style", re.compile(rf"rotate\({end['heading_deg']}deg\)")
            )
            box = marker.bounding_box()
            dx = (end["lon"] - LON0) * SCALE / 360.0
            dy = -(mercator_y(end["lat"]) - mercator_y(LAT0)) * SCALE / (2 * math.pi)
            centre = (box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
            assert math.dist(centre, (cx + dx, cy + dy)) < 2.0, f"{mid} at {centre}, not at its latest fix"

    check()
    polls = stub.requests.count("GET /mowers")
    for _ in range(150):  # the stub answers while Playwright waits, so wait in the page
        if stub.requests.count("GET /mowers") > polls:
            break
        page.wait_for_timeout(100)
    assert stub.requests.count("GET /mowers") > polls, "no fleet list poll"
    page.wait_for_timeout(300)  # the answer is applied
    check()
    ui.screenshot("fleet_many_mowers.png")
