"""The real backend as a process (temp SQLite, the built UI) and a real Chromium driven by Playwright.

Every page records the requests it makes; a test fails if any leaves 127.0.0.1 or the page throws.
Screenshots go to test-artifacts/e2e/.
"""

from __future__ import annotations

import os
import re
import secrets
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import pytest

from tests.e2e.browser_env import CHROMIUM, CHROMIUM_ARGS, DIST, REPO, running_backend

ARTIFACTS = REPO / "test-artifacts" / "e2e"
# per run (`mowfleet serve` refuses committed passwords); kept in the environment because this module is
# imported twice, as conftest and as tests.e2e.conftest, and both copies must agree
ADMIN_PASSWORD = os.environ.setdefault("E2E_ADMIN_PASSWORD", secrets.token_urlsafe(18))
PASSWORD = "password-e2e-1"
VIEWPORT = {"width": 1400, "height": 900}
# How long a page may take to show what a test waits for: generous, because a loaded machine (CI, a shared
# developer box) is slower, never wrong. A passing test waits only as long as the page takes.
UI_TIMEOUT_MS = 30_000
API_TIMEOUT_S = 60


@dataclass
class Server:
    base: str
    tokens: dict[str, str] = field(default_factory=dict)
    log: Path | None = None  # everything the server process wrote

    def headers(self, username: str = "admin") -> dict[str, str]:
        return {"Authorization": f"Bearer {self.tokens[username]}"}

    def api(self, method: str, path: str, username: str = "admin", **kw) -> httpx.Response:
        kw.setdefault("timeout", API_TIMEOUT_S)
        return httpx.request(method, f"{self.base}/api/v1{path}", headers=self.headers(username), **kw)

    def add_user(self, role: str) -> None:
        """A user named after its role, logged in."""
        user = {"username": role, "password": PASSWORD, "role": role}
        self.api("POST", "/users", json=user).raise_for_status()
        self.tokens[role] = _login(self.base, role, PASSWORD)


def _login(base: str, username: str, password: str) -> str:
    form = {"username": username, "password": password}
    r = httpx.post(f"{base}/api/v1/auth/token", data=form, timeout=API_TIMEOUT_S)
    r.raise_for_status()
    return r.json()["access_token"]


@contextmanager
def one_sim_mower_server(
    data: Path, home: tuple[float, float], time_scale: int = 10, extra_env: dict[str, str] | None = None
) -> Iterator[Server]:
    """A backend of its own with one simulated mower parked at `home` (lon, lat), faster than real time;
    `extra_env` adds or overrides MOWFLEET_* settings."""
    extra = {
        "MOWFLEET_SIM_MOWERS": "1",
        "MOWFLEET_SIM_TIME_SCALE": str(time_scale),
        "MOWFLEET_SIM_HOME": f"[{home[0]}, {home[1]}]",
        **(extra_env or {}),
    }
    with ExitStack() as stack:
        base = stack.enter_context(running_backend(data, ADMIN_PASSWORD, extra_env=extra))
        srv = Server(base)
        srv.tokens["admin"] = _login(base, "admin", ADMIN_PASSWORD)
        yield srv


@pytest.fixture(scope="session")
def server(tmp_path_factory) -> Iterator[Server]:
    """`mowfleet serve` on a free port with its own SQLite database, serving frontend/dist."""
    if not (DIST / "index.html").exists():
        pytest.fail("the UI is not built: run `make frontend` (npm ci && npm run build in frontend/)")
    data = tmp_path_factory.mktemp("e2e-server")
    with ExitStack() as stack:
        base = stack.enter_context(running_backend(data, ADMIN_PASSWORD))
        srv = Server(base, log=data / "server.log")
        srv.tokens["admin"] = _login(base, "admin", ADMIN_PASSWORD)
        for role in ("operator", "viewer"):
            user = {"username": role, "password": PASSWORD, "role": role}
            srv.api("POST", "/users", json=user).raise_for_status()
            srv.tokens[role] = _login(base, role, PASSWORD)
        yield srv


@pytest.fixture(autouse=True)
def no_fields(server) -> None:
    """Each test starts with no fields."""
    for f in server.api("GET", "/fields").json():
        server.api("DELETE", f"/fields/{f['id']}").raise_for_status()


def pytest_collection_modifyitems(items) -> None:
    for item in items:
        if "/tests/e2e/" in str(item.path):
            item.add_marker(pytest.mark.e2e)


@pytest.fixture(scope="module")
def browser():
    """Chromium for one module's tests. Playwright's sync API keeps an event loop running on the main thread
    while it is open, so it is closed after each module: tests that a worker runs after the browser tests
    call asyncio.run() on that thread."""
    from playwright.sync_api import expect, sync_playwright

    expect.set_options(timeout=UI_TIMEOUT_MS)

    if not CHROMIUM.exists():
        pytest.fail(f"no Chromium at {CHROMIUM}: run `make browser`")
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


@dataclass
class Watch:
    """What a page did that a test may not want: requests leaving 127.0.0.1, uncaught errors."""

    hosts: set[str] = field(default_factory=set)
    foreign: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)


@pytest.fixture
def watch() -> Watch:
    return Watch()


@pytest.fixture
def page(browser, server, watch, request):
    yield from _watched_page(browser, server, watch, request, viewport=VIEWPORT)


PHONE = {"viewport": {"width": 390, "height": 844}, "has_touch": True, "is_mobile": True}


@pytest.fixture
def phone_page(browser, server, watch, request):
    """A page on a 390 x 844 touch screen."""
    yield from _watched_page(browser, server, watch, request, **PHONE)


def _watched_page(browser, server, watch, request, **context_options):
    context = browser.new_context(accept_downloads=True, base_url=server.base, **context_options)
    pg = context.new_page()
    pg.set_default_timeout(UI_TIMEOUT_MS)

    def on_request(req) -> None:
        host = urlsplit(req.url).hostname
        if host is None:  # data:, blob:
            return
        watch.hosts.add(host)
        if host != "127.0.0.1":
            watch.foreign.append(req.url)

    pg.on("request", on_request)
    pg.on("pageerror", lambda exc: watch.errors.append(str(exc)))
    yield pg
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    try:
        pg.screenshot(path=str(ARTIFACTS / f"{re.sub(r'[^A-Za-z0-9_]+', '_', request.node.name)}.png"))
    finally:
        context.close()
    assert not watch.foreign, f"requests left 127.0.0.1: {watch.foreign[:5]}"
    assert not watch.errors, f"uncaught errors in the page: {watch.errors[:5]}"


class UI:
    """The operator's moves on the page."""

    def __init__(self, page, server: Server) -> None:
        self.page = page
        self.server = server

    def login(self, username: str = "admin", password: str | None = None) -> None:
        self.page.goto("/")
        self.page.get_by_test_id("login-user").fill(username)
        self.page.get_by_test_id("login-password").fill(
            password or (ADMIN_PASSWORD if username == "admin" else PASSWORD)
        )
        self.page.get_by_test_id("login-submit").click()
        self.page.get_by_test_id("role-badge").wait_for()

    def logout(self) -> None:
        """Logs out and waits for the reload that follows, so that no later navigation races it."""
        self.page.get_by_test_id("logout").click()
        self.page.get_by_test_id("login-submit").wait_for()
        self.page.wait_for_load_state("load")

    def goto(self, lat: float, lon: float) -> None:
        """Centres the map on a position at zoom 18 with the map's own 'go to' box."""
        self.page.get_by_test_id("goto-input").fill(f"{lat}, {lon}")
        self.page.get_by_test_id("goto-submit").click()

    def map_centre(self) -> tuple[float, float]:
        box = self.page.get_by_test_id("map").bounding_box()
        return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2

    def click_polygon(self, offsets: list[tuple[float, float]]) -> None:
        """Clicks the corners of a polygon (pixel offsets from the map centre), then the first one again."""
        cx, cy = self.map_centre()
        for dx, dy in [*offsets, offsets[0]]:
            self.page.mouse.click(cx + dx, cy + dy)
            self.page.wait_for_timeout(60)

    def fill(self, values: dict[str, str]) -> None:
        """Fills form controls by data-testid: text is typed, a <select> gets the option of that value."""
        for testid, value in values.items():
            control = self.page.get_by_test_id(testid)
            if control.evaluate("el => el.tagName") == "SELECT":
                control.select_option(value)
            else:
                control.fill(value)

    def screenshot(self, name: str) -> None:
        """Keeps a screenshot worth looking at under test-artifacts/e2e/."""
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        self.page.screenshot(path=str(ARTIFACTS / name))

    def drag(self, start: tuple[float, float], end: tuple[float, float]) -> None:
        """Drags with the mouse between two points given as pixel offsets from the map centre."""
        cx, cy = self.map_centre()
        self.page.mouse.move(cx + start[0], cy + start[1])
        self.page.mouse.down()
        self.page.mouse.move(cx + end[0], cy + end[1], steps=6)
        self.page.mouse.up()

    def field_item(self, name: str):
        return self.page.get_by_test_id("field-list").locator("li", has_text=name)


@pytest.fixture
def ui(page, server) -> UI:
    return UI(page, server)
