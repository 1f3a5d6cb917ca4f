"""The real server process as `make run` starts it: UI at /, OpenAPI at /docs, a field read back."""

import os
import secrets
import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from tests.conftest import _empty_all_tables
from tests.support.serve import serve_backend

BIN = Path(sys.executable).parent


@pytest.fixture
def server(tmp_path, database_url):
    with serve_backend(tmp_path, database_url=database_url, admin_password="", sim_mowers="0") as base:
        yield base, tmp_path / "server.log"
    _empty_all_tables(database_url)


def test_served_system_with_a_generated_admin_password(server):
    base, log_path = server
    assert "mowfleet" in httpx.get(f"{base}/").text
    assert httpx.get(f"{base}/docs").status_code == 200
    assert "/api/v1/fields" in httpx.get(f"{base}/openapi.json").json()["paths"]

    line = next(li for li in log_path.read_text().splitlines() if "created user 'admin' with password" in li)
    password = line.rsplit(": ", 1)[1].strip()
    token = httpx.post(f"{base}/api/v1/auth/token", data={"username": "admin", "password": password}).json()
    headers = {"Authorization": f"Bearer {token['access_token']}"}
    ring = [[7.0, 46.0], [7.001, 46.0], [7.001, 46.001], [7.0, 46.001], [7.0, 46.0]]
    created = httpx.post(
        f"{base}/api/v1/fields",
        json={"name": "curl field", "geometry": {"type": "Polygon", "coordinates": [ring]}},
        headers=headers,
    )
    assert created.status_code == 201
    got = httpx.get(f"{base}/api/v1/fields/{created.json()['id']}", headers=headers).json()
    assert got["geometry"]["coordinates"][0] == ring


def test_db_upgrade_command_migrates_a_fresh_database(empty_database_url):
    env = {**os.environ, "MOWFLEET_DATABASE_URL": empty_database_url}
    out = subprocess.run(
        [BIN / "mowfleet", "db", "upgrade"], env=env, capture_output=True, text=True, check=True
    )
    assert "latest revision" in out.stdout
    cur = subprocess.run(
        [BIN / "mowfleet", "db", "current"], env=env, capture_output=True, text=True, check=True
    )
    assert cur.stdout.strip() != "empty"


def test_a_crowd_of_concurrent_requests_is_served(tmp_path, database_url):
    """More requests at once than the database pool has connections: they queue, none is refused."""
    import asyncio

    password = secrets.token_urlsafe(18)
    with serve_backend(tmp_path, database_url=database_url, admin_password=password, sim_mowers="0") as base:
        token = httpx.post(
            f"{base}/api/v1/auth/token", data={"username": "admin", "password": password}
        ).json()["access_token"]

        async def crowd() -> list[int]:
            limits = httpx.Limits(max_connections=200)
            headers = {"Authorization": f"Bearer {token}"}
            async with httpx.AsyncClient(base_url=base, headers=headers, timeout=25, limits=limits) as c:
                paths = ["/api/v1/fields", "/api/v1/missions", "/api/v1/mowers", "/api/v1/alerts"] * 50
                return [r.status_code for r in await asyncio.gather(*(c.get(p) for p in paths))]

        codes = asyncio.run(crowd())
    _empty_all_tables(database_url)
    assert codes == [200] * 200


def test_the_live_socket_is_compressed_when_the_client_asks(tmp_path):
    """A browser offers permessage-deflate; the served live socket takes it and its messages arrive whole."""
    import asyncio
    import json

    import websockets
    from websockets.extensions.permessage_deflate import PerMessageDeflate

    password = secrets.token_urlsafe(18)
    db = f"sqlite:///{tmp_path / 'mowfleet.db'}"
    with serve_backend(tmp_path, database_url=db, admin_password=password, sim_mowers="0") as base:
        token = httpx.post(
            f"{base}/api/v1/auth/token", data={"username": "admin", "password": password}
        ).json()["access_token"]

        async def first_message() -> tuple[dict, list]:
            url = f"{base.replace('http', 'ws', 1)}/api/v1/live?token={token}"
            async with websockets.connect(url, compression="deflate") as ws:
                return json.loads(await asyncio.wait_for(ws.recv(), 60)), ws.protocol.extensions

        hello, extensions = asyncio.run(first_message())
    assert hello["type"] == "hello" and hello["user"] == "admin"
    assert any(isinstance(e, PerMessageDeflate) for e in extensions)
