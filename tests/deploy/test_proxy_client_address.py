"""Behind the deployment's nginx the client is the address the proxy names, so the login limit counts per
client and not all clients as one; without a configured proxy a client cannot name itself."""

from __future__ import annotations

import secrets

import httpx
from sqlalchemy import create_engine, text

from backend.launch import serve_backend
from tests.system.harness import wait_for
from tests.system.replicas import Nginx

ADMIN_PASSWORD = secrets.token_urlsafe(16)  # a fixed one would be a known value: the backend refuses it
ATTEMPTS = 3  # MOWFLEET_LOGIN_ATTEMPTS_PER_MINUTE of these backends


def _settings(tmp_path, **extra: str) -> dict[str, str]:
    return {
        "MOWFLEET_DATABASE_URL": f"sqlite:///{tmp_path / 'mowfleet.db'}",
        "MOWFLEET_ADMIN_PASSWORD": ADMIN_PASSWORD,
        "MOWFLEET_SIM_MOWERS": "0",
        "MOWFLEET_FLEET_LINK": "false",
        "MOWFLEET_LOGIN_ATTEMPTS_PER_MINUTE": str(ATTEMPTS),
        **extra,
    }


def _login(base: str, password: str, forwarded_for: str | None = None) -> int:
    headers = {"X-Forwarded-For": forwarded_for} if forwarded_for else {}
    r = httpx.post(
        f"{base}/api/v1/auth/token",
        data={"username": "admin", "password": password},
        headers=headers,
        timeout=30,
    )
    return r.status_code


def _audited_clients(tmp_path) -> list[str]:
    engine = create_engine(f"sqlite:///{tmp_path / 'mowfleet.db'}")
    with engine.connect() as c:
        rows = c.execute(text("SELECT detail FROM audit_log WHERE action = 'login' ORDER BY id")).all()
    engine.dispose()
    return [r[0] for r in rows]


def test_behind_the_proxy_each_client_has_its_own_login_limit(tmp_path):
    # the clients of this test all connect from 127.0.0.1; each names the address it stands for in the
    # header a load balancer in front of nginx would set, and nginx appends the address it saw
    settings = _settings(tmp_path, MOWFLEET_FORWARDED_ALLOW_IPS="127.0.0.1")
    with serve_backend(tmp_path, settings) as backend:
        port = int(backend.base.rsplit(":", 1)[1])
        nginx = Nginx(tmp_path / "nginx", [port])
        try:
            base = f"http://127.0.0.1:{nginx.port}"
            wait_for(lambda: httpx.get(f"{base}/api/v1/health", timeout=2).status_code == 200, 60, "nginx")
            attacker = [_login(base, f"guess{i}", "203.0.113.9") for i in range(ATTEMPTS + 1)]
            assert attacker == [401] * ATTEMPTS + [429]
            # the operator at another address is not locked out by the attacker's guesses
            assert _login(base, ADMIN_PASSWORD, "198.51.100.7") == 200
        finally:
            nginx.stop()
    clients = _audited_clients(tmp_path)
    assert clients[:ATTEMPTS] == ["from 203.0.113.9"] * ATTEMPTS and clients[-1] == "from 198.51.100.7"


def test_without_a_configured_proxy_a_client_cannot_choose_its_address(tmp_path):
    with serve_backend(tmp_path, _settings(tmp_path)) as backend:
        # a new forged address on every guess does not buy more guesses
        codes = [_login(backend.base, f"guess{i}", f"192.0.2.{i}") for i in range(ATTEMPTS + 1)]
        assert codes == [401] * ATTEMPTS + [429]
    assert set(_audited_clients(tmp_path)) == {"from 127.0.0.1"}
