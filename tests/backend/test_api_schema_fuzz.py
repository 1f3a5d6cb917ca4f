"""Schemathesis against the served OpenAPI schema: no request, valid or not, gets a 5xx.

The server runs as `mowfleet serve` does, on PostgreSQL (which refuses what SQLite lets pass, like an id
beyond 64 bits), with its Zenoh link and one simulated mower, so mower and mission endpoints reach the
fleet. Every operation is fuzzed with schema-valid and schema-violating requests, as an admin.
Set MOWFLEET_FUZZ_EXAMPLES to run more examples per operation than the suite's default.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import schemathesis
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error

from tests.conftest import _pg_database
from tests.support.serve import HTTP_TIMEOUT_S, serve_backend

EXAMPLES = int(os.environ.get("MOWFLEET_FUZZ_EXAMPLES", "15"))
PASSWORD = secrets.token_urlsafe(18)  # per run: `mowfleet serve` refuses committed passwords
# operations that end the session they are called with; the token is renewed after them
SESSION_ENDING = ("/api/v1/auth/logout", "/revoke-tokens")


class Server:
    def __init__(self, base: str, log: Path) -> None:
        self.base = base
        self.log = log
        self._token = ""
        self.cases = 0

    def headers(self) -> dict[str, str]:
        if not self._token:
            r = httpx.post(
                f"{self.base}/api/v1/auth/token",
                data={"username": "admin", "password": PASSWORD},
                timeout=HTTP_TIMEOUT_S,
            )
            assert r.status_code == 200, r.text
            self._token = r.json()["access_token"]
        return {"Authorization": f"Bearer {self._token}"}

    def session_ended(self) -> None:
        self._token = ""


@pytest.fixture(scope="module")
def server(tmp_path_factory) -> Iterator[Server]:
    root = tmp_path_factory.mktemp("fuzz")
    db = _pg_database()
    settings = {
        "admin_password": PASSWORD,
        "sim_mowers": "1",
        "login_attempts_per_minute": "100000",
        "argon2_time_cost": "1",
        "argon2_memory_kib": "1024",
    }
    with serve_backend(root, database_url=next(db), **settings) as base:
        srv = Server(base, root / "server.log")
        _seed(srv)
        yield srv
    db.close()


def _seed(srv: Server) -> None:
    """A field, a plan and a mission, so that small ids reach real rows and not only 404s."""
    h = srv.headers()
    ring = [[8.54, 47.37], [8.5404, 47.37], [8.5404, 47.3703], [8.54, 47.3703], [8.54, 47.37]]
    field = httpx.post(
        f"{srv.base}/api/v1/fields",
        json={"name": "fuzz field", "geometry": {"type": "Polygon", "coordinates": [ring]}},
        headers=h,
        timeout=HTTP_TIMEOUT_S,
    ).json()
    plan = httpx.post(
        f"{srv.base}/api/v1/fields/{field['id']}/plans",
        json={"cut_width_m": 1.2, "min_turn_radius_m": 2.77},
        headers=h,
        timeout=HTTP_TIMEOUT_S,
    ).json()
    assert "id" in plan, plan
    mower = httpx.get(f"{srv.base}/api/v1/mowers", headers=h, timeout=HTTP_TIMEOUT_S).json()[0]["id"]
    httpx.post(
        f"{srv.base}/api/v1/missions",
        json={"plan_id": plan["id"], "mower_id": mower},
        headers=h,
        timeout=HTTP_TIMEOUT_S,
    )


def _schema() -> schemathesis.BaseSchema:
    """The schema the server serves at /openapi.json; the app is built, not started, to read it."""
    from backend.app import create_app
    from backend.config import Settings

    app = create_app(Settings(database_url="sqlite://", fleet_link=False, sim_mowers=0))
    loaded = schemathesis.openapi.from_dict(app.openapi())
    loaded.config.generation.update(
        modes=[GenerationMode.POSITIVE, GenerationMode.NEGATIVE],
        max_examples=EXAMPLES,
        deterministic=True,
    )
    return loaded


schema = _schema()


@schema.parametrize()
def test_no_request_gets_a_server_error(case, server):
    case.call_and_validate(
        base_url=server.base, headers=server.headers(), checks=[not_a_server_error], timeout=30
    )
    if case.operation.path.endswith(SESSION_ENDING):
        server.session_ended()
