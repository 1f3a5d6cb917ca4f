"""A browser session leaves no bearer token in the server's log, and a revoked session ends in the UI."""

from __future__ import annotations

import json

from playwright.sync_api import expect
from websockets.sync.client import connect

from tests.e2e.conftest import PASSWORD


def test_no_token_in_the_server_log_after_a_browser_session(ui, page, server):
    r = server.api("POST", "/users", json={"username": "log-reader", "password": PASSWORD, "role": "viewer"})
    r.raise_for_status()
    ui.login("log-reader", PASSWORD)
    expect(page.get_by_test_id("live-status")).to_have_text("live")
    token = page.evaluate("JSON.parse(sessionStorage.getItem('mowfleet.session')).token")

    # a script's socket with ?token= still works; its URL is logged with the token taken out
    url = server.base.replace("http://", "ws://") + f"/api/v1/live?batch=1&token={token}"
    with connect(url) as ws:
        assert json.loads(ws.recv(timeout=10))["user"] == "log-reader"

    # revoking the user's tokens ends the browser's session: its live socket is closed with 4401
    server.api("POST", "/users/log-reader/revoke-tokens").raise_for_status()
    expect(page.get_by_test_id("login-submit")).to_be_visible(timeout=15_000)

    log = server.log.read_text()
    assert "WebSocket /api/v1/live?batch=1" in log  # the log does record the sockets ...
    assert "token=[redacted]" in log  # ... and the script's, without its token
    for secret in [token, *server.tokens.values()]:
        assert secret not in log
        assert secret.split(".")[2] not in log  # not even the signature alone
    assert "eyJ" not in log  # nothing shaped like a JWT at all
