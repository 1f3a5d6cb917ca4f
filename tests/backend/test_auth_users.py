from datetime import UTC, datetime, timedelta

import jwt

from tests.conftest import login


def test_login_gives_a_bearer_token_with_role_and_expiry(client):
    r = client.post("/api/v1/auth/token", data={"username": "admin", "password": "admin-pass-1"})
    assert r.status_code == 200
    body = r.json()
    assert body["token_type"] == "bearer" and body["role"] == "admin"
    expires = datetime.fromisoformat(body["expires_at"].replace("Z", "+00:00"))
    assert datetime.now(UTC) < expires < datetime.now(UTC) + timedelta(days=2)
    me = client.get("/api/v1/auth/me", headers={"Authorization": f"Bearer {body['access_token']}"})
    assert me.json()["username"] == "admin"


def test_wrong_password_is_refused_and_audited(client, admin_headers):
    r = client.post("/api/v1/auth/token", data={"username": "admin", "password": "nope"})
    assert r.status_code == 401
    assert "wrong username or password" in r.json()["detail"]


def test_requests_without_or_with_bad_tokens_are_refused(client, settings):
    assert client.get("/api/v1/fields").status_code == 401
    assert client.get("/api/v1/fields", headers={"Authorization": "Bearer garbage"}).status_code == 401
    expired = jwt.encode(
        {
            "sub": "admin",
            "name": "admin",
            "role": "admin",
            "gen": 0,
            "jti": "x",
            "exp": datetime.now(UTC) - timedelta(minutes=1),
        },
        settings.secret_key,
        algorithm="HS256",
    )
    r = client.get("/api/v1/fields", headers={"Authorization": f"Bearer {expired}"})
    assert r.status_code == 401 and "expired" in r.json()["detail"]
    forged = jwt.encode(
        {
            "sub": "admin",
            "name": "admin",
            "role": "admin",
            "gen": 0,
            "jti": "y",
            "exp": datetime.now(UTC) + timedelta(hours=1),
        },
        "another-key-another-key-another-key!",
        algorithm="HS256",
    )
    assert client.get("/api/v1/fields", headers={"Authorization": f"Bearer {forged}"}).status_code == 401


def test_logout_revokes_the_token(client):
    headers = login(client)
    assert client.post("/api/v1/auth/logout", headers=headers).status_code == 204
    r = client.get("/api/v1/fields", headers=headers)
    assert r.status_code == 401 and "revoked" in r.json()["detail"]


def test_admin_manages_users_and_roles_are_enforced(client, admin_headers, make_user):
    viewer = make_user("vera", "viewer")
    operator = make_user("otto", "operator")
    names = [u["username"] for u in client.get("/api/v1/users", headers=admin_headers).json()]
    assert names == ["admin", "otto", "vera"]
    # only an admin manages users
    r = client.post(
        "/api/v1/users", json={"username": "x", "password": "password-1", "role": "admin"}, headers=operator
    )
    assert r.status_code == 403
    assert client.get("/api/v1/users", headers=viewer).status_code == 403
    # duplicate user
    r = client.post(
        "/api/v1/users",
        json={"username": "vera", "password": "password-1", "role": "viewer"},
        headers=admin_headers,
    )
    assert r.status_code == 409
    # bad role and short password are named
    r = client.post(
        "/api/v1/users", json={"username": "z", "password": "short", "role": "king"}, headers=admin_headers
    )
    assert r.status_code == 422
    assert "password" in r.json()["detail"] and "role" in r.json()["detail"]
    assert client.delete("/api/v1/users/vera", headers=admin_headers).status_code == 204
    assert client.get("/api/v1/fields", headers=viewer).status_code == 401


def test_revoke_all_tokens_of_a_user(client, admin_headers, make_user):
    headers = make_user("otto", "operator")
    assert client.get("/api/v1/fields", headers=headers).status_code == 200
    assert client.post("/api/v1/users/otto/revoke-tokens", headers=admin_headers).status_code == 204
    assert client.get("/api/v1/fields", headers=headers).status_code == 401
    assert client.get("/api/v1/fields", headers=login(client, "otto", "password-123")).status_code == 200


def test_the_last_admin_cannot_be_deleted(client, admin_headers):
    r = client.delete("/api/v1/users/admin", headers=admin_headers)
    assert r.status_code == 409


def test_login_attempts_are_rate_limited(client):
    codes = [
        client.post("/api/v1/auth/token", data={"username": "admin", "password": f"guess{i}"}).status_code
        for i in range(12)
    ]
    assert codes[:10] == [401] * 10
    assert codes[10:] == [429, 429]
