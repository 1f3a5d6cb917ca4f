"""An open live WebSocket ends (code 4401) when its token stops being good, wherever that happened."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select
from starlette.websockets import WebSocketDisconnect

from backend.api.live_auth import PROTOCOL
from backend.auth import Role, create_token
from backend.db.models import User
from tests.conftest import login

# How long a test waits for a socket to be closed before calling it still open. Far above the guard's
# one-second check: this bounds a failing test, it does not measure the server.
PATIENCE_S = 15.0


@pytest.fixture
def settings(settings):
    """The live route needs the fleet service, so these tests run its Zenoh session."""
    return settings.model_copy(update={"fleet_link": True})


def bearer(headers: dict[str, str]) -> str:
    return headers["Authorization"].removeprefix("Bearer ")


class CloseWatch:
    """Reads a socket on a thread until the server closes it, keeping the close code."""

    def __init__(self, ws) -> None:
        self.codes: list[int] = []
        self._thread = threading.Thread(target=self._read, args=(ws,), daemon=True)
        self._thread.start()

    def _read(self, ws) -> None:
        try:
            while True:
                ws.receive_text()
        except WebSocketDisconnect as exc:
            self.codes.append(exc.code)
        except Exception:  # the test ended and closed the client under this reader
            pass

    def code(self, patience_s: float = PATIENCE_S) -> int | None:
        """The close code, once the server has closed the socket; None if it is still open after
        ``patience_s``."""
        self._thread.join(patience_s)
        return self.codes[0] if self.codes else None


def close_code(ws, patience_s: float = PATIENCE_S) -> int | None:
    """Reads the socket until the server closes it; its close code, or None if it stayed open."""
    return CloseWatch(ws).code(patience_s)


def open_live(client: TestClient, token: str):
    ws = client.websocket_connect("/api/v1/live", subprotocols=[PROTOCOL, f"bearer.{token}"])
    session = ws.__enter__()
    hello = session.receive_json()
    assert hello["type"] == "hello"
    return ws, session


@pytest.fixture
def live(client):
    opened = []

    def _open(token: str):
        ws, session = open_live(client, token)
        opened.append(ws)
        return session

    yield _open
    for ws in opened:
        with contextlib.suppress(Exception):
            ws.__exit__(None, None, None)


def test_the_token_may_come_in_the_subprotocol_header_and_is_not_echoed(client, make_user):
    token = bearer(make_user("vera", "viewer"))
    with client.websocket_connect("/api/v1/live", subprotocols=[PROTOCOL, f"bearer.{token}"]) as ws:
        assert ws.accepted_subprotocol == PROTOCOL
        assert ws.receive_json() == {"type": "hello", "user": "vera", "role": "viewer"}
    with client.websocket_connect(f"/api/v1/live?token={token}") as ws:  # scripts keep working
        assert ws.receive_json()["user"] == "vera"


def test_a_refused_token_gets_4401_not_a_failed_handshake(client):
    with client.websocket_connect("/api/v1/live", subprotocols=[PROTOCOL, "bearer.garbage"]) as ws:
        assert close_code(ws) == 4401


Revoke = Callable[[TestClient, dict[str, str], dict[str, str]], None]


def _logout(c: TestClient, admin: dict[str, str], user: dict[str, str]) -> None:
    assert c.post("/api/v1/auth/logout", headers=user).status_code == 204


def _revoke(c: TestClient, admin: dict[str, str], user: dict[str, str]) -> None:
    assert c.post("/api/v1/users/vera/revoke-tokens", headers=admin).status_code == 204


def _delete(c: TestClient, admin: dict[str, str], user: dict[str, str]) -> None:
    assert c.delete("/api/v1/users/vera", headers=admin).status_code == 204


def _promote(c: TestClient, admin: dict[str, str], user: dict[str, str]) -> None:
    r = c.patch("/api/v1/users/vera", json={"role": "operator"}, headers=admin)
    assert r.status_code == 200 and r.json()["role"] == "operator"


ENDINGS = {"logout": _logout, "revoke": _revoke, "delete": _delete, "role change": _promote}


@pytest.mark.parametrize("ending", list(ENDINGS))
def test_an_open_socket_is_closed_when_its_token_ends(ending, client, admin_headers, make_user, live):
    vera = make_user("vera", "viewer")
    bystander = live(bearer(admin_headers))
    ws = live(bearer(vera))
    ENDINGS[ending](client, admin_headers, vera)
    assert close_code(ws) == 4401
    assert close_code(bystander, patience_s=2.5) is None  # the admin's own socket stays open


@pytest.mark.parametrize("ending", list(ENDINGS))
def test_an_ending_made_by_another_backend_process_closes_the_socket(
    ending, client, admin_headers, make_user, live, settings
):
    """A second server on the same database: it shares nothing with the first but the database."""
    from backend.app import create_app

    vera = make_user("vera", "viewer")
    ws = live(bearer(vera))
    other = create_app(settings.model_copy(update={"fleet_link": False}))
    with TestClient(other) as second:
        ENDINGS[ending](second, login(second), vera)
        assert close_code(ws) == 4401


def test_a_socket_is_closed_when_its_token_expires(client, app, make_user, live):
    """The token is good for an hour when the socket opens (however slow the machine); then the guard's
    clock is moved past its expiry, as if the hour had gone by: the socket is closed at the next check."""
    make_user("vera", "viewer")
    with app.state.session_factory() as db:
        uid, generation = db.execute(
            select(User.uid, User.token_generation).where(User.username == "vera")
        ).one()
    token, expires = create_token(app.state.secret_key, uid, "vera", Role.viewer, generation, minutes=60)
    ws = live(token)
    watch = CloseWatch(ws)
    assert watch.code(patience_s=2.5) is None  # good until it expires (the guard checks every second)
    app.state.live_guard.clock = lambda: expires.timestamp() + 1.0
    assert watch.code() == 4401


def test_one_check_serves_every_open_socket(client, app, admin_headers, make_user, live):
    """The guard asks the database once per round for all sockets, not once per socket."""
    tokens = [bearer(make_user(f"user{i}", "viewer")) for i in range(3)]
    sockets = [live(t) for t in tokens * 2]
    guard = app.state.live_guard
    statements: list[int] = []
    check = guard.check

    def counting(db, subjects, jtis):
        statements.append(len(jtis))
        return check(db, subjects, jtis)

    guard.check = counting
    assert close_code(sockets[0], patience_s=2.5) is None
    # each round: one call covering the three tokens of all six sockets
    assert statements and set(statements) == {3}
