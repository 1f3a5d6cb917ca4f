"""Two `mowfleet serve` processes on one database: a revocation made through one closes the live
socket open on the other (code 4401), with nothing shared between them but the database."""

from __future__ import annotations

import secrets
from contextlib import ExitStack

import httpx
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from tests.conftest import _empty_all_tables
from tests.support.serve import HTTP_TIMEOUT_S, serve_backend


def test_a_revocation_on_one_process_closes_a_socket_on_the_other(tmp_path, database_url):
    shared = {
        "admin_password": secrets.token_urlsafe(18),
        "secret_key": secrets.token_urlsafe(48),  # both processes verify the same tokens
        "sim_mowers": "0",
        "argon2_time_cost": "1",
        "argon2_memory_kib": "1024",
    }
    with ExitStack() as stack:
        (tmp_path / "a").mkdir()
        (tmp_path / "b").mkdir()
        first = stack.enter_context(serve_backend(tmp_path / "a", database_url=database_url, **shared))
        second = stack.enter_context(serve_backend(tmp_path / "b", database_url=database_url, **shared))

        def token(base: str, username: str, password: str) -> str:
            r = httpx.post(
                f"{base}/api/v1/auth/token",
                data={"username": username, "password": password},
                timeout=HTTP_TIMEOUT_S,
            )
            r.raise_for_status()
            return r.json()["access_token"]

        admin = {"Authorization": f"Bearer {token(first, 'admin', shared['admin_password'])}"}
        user = {"username": "vera", "password": "password-vera-1", "role": "viewer"}
        httpx.post(
            f"{first}/api/v1/users", json=user, headers=admin, timeout=HTTP_TIMEOUT_S
        ).raise_for_status()
        vera = token(first, "vera", "password-vera-1")

        url = first.replace("http://", "ws://") + "/api/v1/live"
        with connect(url, subprotocols=["mowfleet.v1", f"bearer.{vera}"]) as ws:
            assert ws.subprotocol == "mowfleet.v1"
            assert '"hello"' in ws.recv(timeout=HTTP_TIMEOUT_S)
            r = httpx.post(f"{second}/api/v1/users/vera/revoke-tokens", headers=admin, timeout=HTTP_TIMEOUT_S)
            assert r.status_code == 204
            code = None
            try:
                while True:
                    ws.recv(timeout=20)  # generous: a bound on a failing test, not a measurement
            except ConnectionClosed as exc:
                code = exc.rcvd.code if exc.rcvd else None
            except TimeoutError:
                code = None
            assert code == 4401
    _empty_all_tables(database_url)
