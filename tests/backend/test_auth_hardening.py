"""Tokens die with their user; logins give nothing away and cannot lock anyone out; the key file is private;
the audit log is readable by admins; revoked tokens are purged; /health waits a bounded time."""

from __future__ import annotations

import asyncio
import os
import stat
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError
from sqlalchemy import func, select

from backend import auth
from backend.app import create_app
from backend.auth import load_or_create_secret
from backend.config import Settings
from backend.db.models import LoginFailure, RevokedToken
from backend.login_limit import LoginRateLimiter
from tests.conftest import login


def test_a_deleted_and_recreated_user_does_not_inherit_the_old_tokens(client, admin_headers, make_user):
    old = make_user("otto", "viewer")
    assert client.get("/api/v1/fields", headers=old).status_code == 200
    assert client.delete("/api/v1/users/otto", headers=admin_headers).status_code == 204
    r = client.post(
        "/api/v1/users",
        json={"username": "otto", "password": "password-456", "role": "admin"},
        headers=admin_headers,
    )
    assert r.status_code == 201
    assert client.get("/api/v1/users", headers=old).status_code == 401  # not the new otto's admin role
    assert client.get("/api/v1/fields", headers=old).status_code == 401
    new = login(client, "otto", "password-456")
    assert client.get("/api/v1/users", headers=new).status_code == 200


def test_a_role_change_ends_the_old_tokens(client, admin_headers, make_user):
    old = make_user("otto", "viewer")
    r = client.patch("/api/v1/users/otto", json={"role": "operator"}, headers=admin_headers)
    assert r.status_code == 200
    assert client.get("/api/v1/fields", headers=old).status_code == 401
    assert (
        client.patch("/api/v1/users/admin", json={"role": "viewer"}, headers=admin_headers).status_code == 409
    )


def test_an_unknown_username_costs_a_password_hash_like_a_known_one(client, monkeypatch):
    """So the time a refused login takes does not tell which usernames exist."""
    verified: list[str] = []
    real = auth.verify_password

    def counting(password: str, password_hash: str) -> bool:
        verified.append(password)
        return real(password, password_hash)

    monkeypatch.setattr(auth, "verify_password", counting)
    monkeypatch.setattr("backend.api.routes.auth.verify_password", counting)
    for name in ("admin", "nobody-by-this-name"):
        verified.clear()
        r = client.post("/api/v1/auth/token", data={"username": name, "password": "wrong-guess"})
        assert r.status_code == 401
        assert verified == ["wrong-guess"], name


def test_successful_logins_do_not_count_against_the_limit(client):
    for _ in range(15):
        assert (
            client.post(
                "/api/v1/auth/token", data={"username": "admin", "password": "admin-pass-1"}
            ).status_code
            == 200
        )


def test_guessing_from_one_client_does_not_lock_the_user_out_elsewhere(app):
    with TestClient(app, client=("203.0.113.9", 4000)) as attacker:
        codes = [
            attacker.post(
                "/api/v1/auth/token", data={"username": "admin", "password": f"guess{i}"}
            ).status_code
            for i in range(12)
        ]
        assert codes[-1] == 429
        with TestClient(app, client=("198.51.100.7", 4000)) as admin:
            r = admin.post("/api/v1/auth/token", data={"username": "admin", "password": "admin-pass-1"})
            assert r.status_code == 200


def test_one_client_is_limited_across_usernames_too(client, app):
    now = [1000.0]
    limiter = LoginRateLimiter(per_minute=3, per_client=5, clock=lambda: now[0])
    with app.state.session_factory() as db:
        for i in range(5):
            assert limiter.allow(db, f"user{i}", "10.0.0.1")
            limiter.failed(db, f"user{i}", "10.0.0.1")
        db.commit()
        assert not limiter.allow(db, "someone-else", "10.0.0.1")
        assert limiter.allow(db, "someone-else", "10.0.0.2")
        now[0] += 61.0  # a minute later the client may try again
        assert limiter.allow(db, "someone-else", "10.0.0.1")
        limiter.failed(db, "someone-else", "10.0.0.1")  # and what left the window is dropped
        db.commit()
        assert db.scalar(select(func.count()).select_from(LoginFailure)) == 1


def test_the_limit_holds_across_backend_replicas_on_one_database(settings):
    """Two backends on one database, as behind a reverse proxy that alternates between them: the guesses
    sent to either count against one limit, and a backend started afterwards still knows them."""
    replicas = [create_app(settings), create_app(settings)]
    with (
        TestClient(replicas[0], client=("203.0.113.9", 4000)) as a,
        TestClient(replicas[1], client=("203.0.113.9", 4000)) as b,
    ):
        codes = [
            (a, b)[i % 2]
            .post("/api/v1/auth/token", data={"username": "admin", "password": f"guess{i}"})
            .status_code
            for i in range(12)
        ]
    assert codes[:10] == [401] * 10 and codes[10:] == [429, 429], codes
    with TestClient(create_app(settings), client=("203.0.113.9", 4000)) as restarted:
        r = restarted.post("/api/v1/auth/token", data={"username": "admin", "password": "admin-pass-1"})
        assert r.status_code == 429


def test_the_secret_key_file_is_created_owner_only(tmp_path: Path, monkeypatch):
    """Even with a permissive umask and no chmod afterwards, the key is never readable by others."""
    monkeypatch.setattr(os, "chmod", lambda *a, **k: None)
    monkeypatch.setattr(Path, "chmod", lambda *a, **k: None)
    old = os.umask(0)
    try:
        key = load_or_create_secret("", tmp_path)
    finally:
        os.umask(old)
    path = tmp_path / "secret_key"
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert len(key) >= 32 and load_or_create_secret("", tmp_path) == key


def test_admins_read_the_audit_log_a_page_at_a_time(client, admin_headers, make_user):
    viewer = make_user("vera", "viewer")
    for i in range(5):
        client.post("/api/v1/auth/token", data={"username": "vera", "password": f"wrong{i}"})
    assert client.get("/api/v1/audit", headers=viewer).status_code == 403
    assert client.get("/api/v1/audit").status_code == 401
    page = client.get("/api/v1/audit", params={"limit": 3}, headers=admin_headers).json()
    assert len(page["entries"]) == 3 and page["next_before"] is not None
    ids = [e["id"] for e in page["entries"]]
    assert ids == sorted(ids, reverse=True)  # newest first
    assert page["entries"][0]["action"] == "login" and page["entries"][0]["result"] == "refused"
    seen = list(ids)
    while page["next_before"] is not None:
        page = client.get(
            "/api/v1/audit", params={"limit": 3, "before": page["next_before"]}, headers=admin_headers
        ).json()
        seen += [e["id"] for e in page["entries"]]
    assert len(seen) == len(set(seen)) and seen == sorted(seen, reverse=True)
    actions = {e["action"] for e in client.get("/api/v1/audit", headers=admin_headers).json()["entries"]}
    assert {"user.create", "login"} <= actions
    refused = client.get(
        "/api/v1/audit", params={"username": "vera", "action": "login"}, headers=admin_headers
    ).json()["entries"]
    assert len(refused) == 6  # five refused, one successful (make_user logged in)
    assert client.get("/api/v1/audit", params={"limit": 0}, headers=admin_headers).status_code == 422


def test_revoked_tokens_are_purged_once_expired(client, app):
    with app.state.session_factory() as db:
        db.add(RevokedToken(jti="long-gone", expires_at=datetime.now(UTC) - timedelta(minutes=1)))
        db.add(RevokedToken(jti="still-alive", expires_at=datetime.now(UTC) + timedelta(hours=1)))
        db.commit()
    assert client.post("/api/v1/auth/logout", headers=login(client)).status_code == 204
    with app.state.session_factory() as db:
        left = set(db.scalars(select(RevokedToken.jti)))
    assert "long-gone" not in left and "still-alive" in left and len(left) == 2


@contextmanager
def every_slot_taken(client, app) -> Iterator[None]:
    """Every database connection slot of the app taken (as by as many busy requests) while inside."""
    slots: asyncio.Semaphore = app.state.db_slots
    taken = 0
    while not slots.locked():
        client.portal.call(slots.acquire)  # on the app's own event loop
        taken += 1
    try:
        yield
    finally:
        for _ in range(taken):
            slots.release()


def test_health_waits_for_a_free_connection_a_bounded_time(client, app):
    """With every connection slot taken, /health answers 503 instead of opening one more or queueing."""
    with every_slot_taken(client, app):
        before = app.state.engine.pool.checkedout()
        r = client.get("/api/v1/health")
        assert r.status_code == 503 and "busy" in r.json()["detail"]
        assert app.state.engine.pool.checkedout() == before
    assert client.get("/api/v1/health").status_code == 200


def test_a_request_without_a_good_token_is_refused_while_every_connection_slot_is_taken(client, app):
    """Checking a token takes no database connection slot: with the slots all busy, a request with no
    token or a bad one is answered 401 at once instead of queueing behind the busy requests."""
    with every_slot_taken(client, app):
        for headers in ({}, {"Authorization": "Bearer not-a-token"}):
            answer: dict[str, int] = {}
            # in a thread of its own: were the request to wait for a slot, the test fails, it does not hang
            asker = threading.Thread(
                target=lambda h=headers, a=answer: a.update(
                    code=client.get("/api/v1/fields", headers=h).status_code
                ),
                daemon=True,
            )
            asker.start()
            asker.join(60)
            assert answer.get("code") == 401


def test_a_proxy_address_that_is_not_an_address_is_refused_with_its_name():
    with pytest.raises(ValidationError, match=r"'proxy\.local' is not an IP address or network"):
        Settings(forwarded_allow_ips="10.0.0.1, proxy.local")
    assert Settings(forwarded_allow_ips="10.0.0.1, 172.30.0.0/24").forwarded_allow_ips
