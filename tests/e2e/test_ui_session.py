"""Logging in and out, roles, the offline base map."""

import re

from playwright.sync_api import expect


def test_login_shows_the_role_and_a_wrong_password_is_explained(ui, page):
    page.goto("/")
    page.get_by_test_id("login-user").fill("admin")
    page.get_by_test_id("login-password").fill("not the password")
    page.get_by_test_id("login-submit").click()
    expect(page.get_by_test_id("login-error")).to_have_text("wrong username or password")

    ui.login("admin")
    expect(page.get_by_test_id("role-badge")).to_have_text("admin")
    expect(page.get_by_test_id("session-user")).to_have_text("admin")
    token = page.evaluate("JSON.parse(sessionStorage.getItem('mowfleet.session')).token")
    assert token.count(".") == 2  # a JWT, kept for this tab only

    page.reload()  # the session survives a reload of the tab
    expect(page.get_by_test_id("role-badge")).to_have_text("admin")
    ui.logout()
    expect(page.get_by_test_id("login-submit")).to_be_visible()
    assert page.evaluate("sessionStorage.getItem('mowfleet.session')") is None


def test_viewer_gets_a_read_only_ui(ui, page, server):
    ring = [[7.0, 46.0], [7.001, 46.0], [7.001, 46.001], [7.0, 46.001], [7.0, 46.0]]
    geometry = {"type": "Polygon", "coordinates": [ring]}
    server.api("POST", "/fields", json={"name": "Seen only", "geometry": geometry}).raise_for_status()

    ui.login("viewer")
    expect(page.get_by_test_id("role-badge")).to_have_text("viewer")
    ui.field_item("Seen only").click()
    expect(page.get_by_test_id("selected-area")).to_contain_text("ha")
    expect(page.get_by_test_id("export-geojson")).to_be_visible()
    for control in ("draw-field", "import-toggle", "save-field", "edit-field", "draw-hole", "delete-field"):
        expect(page.get_by_test_id(control)).to_have_count(0)
    expect(page.get_by_test_id("tab-users")).to_have_count(0)

    expect(page.get_by_test_id("plan-submit")).to_have_count(0)
    expect(page.get_by_test_id("plan-cut-width")).to_be_disabled()
    expect(page.get_by_test_id("dispatch-submit")).to_have_count(0)


def test_operator_has_no_user_admin_and_admin_manages_users(ui, page):
    ui.login("operator")
    expect(page.get_by_test_id("role-badge")).to_have_text("operator")
    expect(page.get_by_test_id("draw-field")).to_be_visible()
    expect(page.get_by_test_id("tab-users")).to_have_count(0)
    ui.logout()
    expect(page.get_by_test_id("login-submit")).to_be_visible()

    ui.login("admin")
    page.get_by_test_id("tab-users").click()  # jumps to the users panel
    expect(page.get_by_test_id("user-name")).to_be_in_viewport()
    ui.fill({"user-name": "night-shift", "user-password": "short", "user-role": "operator"})
    page.get_by_test_id("user-create").click()
    expect(page.get_by_test_id("user-error")).to_contain_text("password")
    page.get_by_test_id("user-password").fill("long-enough-1")
    page.get_by_test_id("user-create").click()
    row = page.get_by_test_id("user-list").locator("li", has_text="night-shift")
    expect(row).to_contain_text("operator")
    row.get_by_test_id("user-delete").click()
    expect(row).to_have_count(0)


def spacing_m(description: str) -> float:
    value, unit = re.search(r"grid ([\d.]+) (k?m)$", description).groups()
    return float(value) * (1000 if unit == "km" else 1)


def test_metric_grid_base_layer_works_with_no_network(ui, page, watch):
    ui.login("admin")
    ui.goto(46.0, 7.0)
    grid = page.get_by_test_id("grid-layer")
    expect(grid).to_have_attribute("data-grid", re.compile(r"^UTM 32N · grid \d+ k?m$"))
    fine = grid.get_attribute("data-grid")
    drawn = page.evaluate(
        """() => {
            const c = document.querySelector('[data-testid=grid-layer]');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let n = 0;
            for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++;
            return n;
        }"""
    )
    assert drawn > 10_000  # lines and labels are on the canvas
    expect(page.locator(".leaflet-control-scale-line")).to_have_text(re.compile(r"^\d+ (m|km)$"))

    for _ in range(4):
        page.locator(".leaflet-control-zoom-out").click()
        page.wait_for_timeout(300)
    expect(grid).not_to_have_attribute("data-grid", fine)  # the spacing follows the zoom
    coarse = grid.get_attribute("data-grid")
    assert spacing_m(coarse) > spacing_m(fine)

    page.mouse.move(*ui.map_centre())
    expect(page.get_by_test_id("cursor-position")).to_contain_text("UTM 32N")
    expect(page.locator(".leaflet-tile")).to_have_count(0)
    assert watch.hosts == {"127.0.0.1"}
    assert not watch.foreign


def test_configured_tile_layer_is_used_under_the_grid(ui, page, watch):
    """With a tile URL in /ui-config the map loads tiles from it and offers grid or tiles as base."""
    tiles: list[str] = []
    template = "http://127.0.0.1:9/tiles/{z}/{x}/{y}.png"
    page.route(
        "**/api/v1/ui-config", lambda route: route.fulfill(json={"tile_url": template, "version": "test"})
    )

    def tile(route) -> None:
        tiles.append(route.request.url)
        route.fulfill(status=200, content_type="image/png", body=PNG_1X1)

    page.route("http://127.0.0.1:9/tiles/**", tile)
    ui.login("viewer")
    ui.goto(46.0, 7.0)
    expect(page.locator(".leaflet-tile-loaded").first).to_be_attached()
    assert tiles and all(re.search(r"/tiles/18/\d+/\d+\.png$", t) for t in tiles[-4:])
    expect(page.locator(".leaflet-control-layers")).to_be_attached()
    expect(page.get_by_test_id("grid-layer")).to_have_attribute("data-grid", re.compile("^UTM 32N"))
    assert watch.hosts == {"127.0.0.1"}


# a transparent 1x1 PNG
PNG_1X1 = bytes.fromhex(
    "89504e470d0a1a0a0000000d4948445200000001000000010806000000"
    "1f15c4890000000d49444154789c6360000002000001e221bc330000000049454e44ae426082"
)
