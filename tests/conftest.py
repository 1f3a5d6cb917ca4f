"""Shared fixtures: a migrated database on SQLite and on PostgreSQL, and an app client per test."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from _pytest.nodeid import NodeId
from hypothesis import settings
from sqlalchemy import Engine, create_engine, text

from backend.db.models import Base
from tests.support.ports import free_port
from tests.support.schedule import longest_first

# The suite's fuzzers draw the same examples every run, so a red run is one anyone can repeat;
# HYPOTHESIS_PROFILE=explore draws fresh ones (and the planner's own HYPOTHESIS_PROFILE=wide a thousand).
settings.register_profile("suite", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile("explore" if os.environ.get("HYPOTHESIS_PROFILE") in ("explore", "wide") else "suite")

PG_ADMIN_URL = os.environ.get("MOWFLEET_TEST_PG_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test")
BACKENDS = [b for b in os.environ.get("MOWFLEET_TEST_DATABASES", "sqlite,postgresql").split(",") if b]
SHARED = Path(__file__).resolve().parent.parent.parent / "shared"


# Under pytest-xdist (`-n 3`, as pyproject.toml sets) the longest work goes out first (tests/support/
# schedule.py), so that no worker is left with a long test at the end while the others have finished; the
# tests that share a module's or the browser session's server stay together on one worker, so that the
# server starts once.
def _shares_a_server(item: pytest.Item) -> str | None:
    """The xdist group of a test whose module or session fixture is worth starting once."""
    path = item.nodeid.split("::", 1)[0]
    if path.startswith("tests/e2e/") and _fixture_scope(item, "server") == "session":
        return "e2e-browser"  # the browser tests' session server (tests/e2e/conftest.py)
    if any(d.scope == "module" for d in _fixture_defs(item)):
        return path  # a module's own server (a browser module's) or other module fixture
    return None


def _fixture_defs(item: pytest.Item) -> list:
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return []
    return [d for name in info.names_closure for d in info.name2fixturedefs.get(name, ())]


def _fixture_scope(item: pytest.Item, name: str) -> str | None:
    """The scope of the fixture ``name`` as the test sees it (a module's own overrides the conftest's)."""
    info = getattr(item, "_fixtureinfo", None)
    defs = info.name2fixturedefs.get(name, ()) if info is not None and name in info.names_closure else ()
    return defs[-1].scope if defs else None


def _name_the_group(item: pytest.Item, group: str) -> None:
    """The group in the node id, as `--dist loadgroup`'s scheduler reads it (`path::test@group`).

    pytest-xdist 3.8 writes it to `item._nodeid`, which pytest 9.2 no longer reads (the node id is made from
    `item._id`): without this every test would be a work unit of its own, and a module's server would start
    on every worker that runs one of its tests."""
    if not item.nodeid.endswith(f"@{group}"):
        item._id = NodeId.parse(f"{item.nodeid}@{group}")


# first: the groups are in the node ids before any other hook of the worker reads them (pytest-xdist's own
# hook, registered after this conftest, would otherwise run before it)
@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return  # one process: the tests run in the order they are written
    groups = {id(item): _shares_a_server(item) for item in items}
    units = {id(item): groups[id(item)] or item.nodeid for item in items}
    for item in items:
        if group := groups[id(item)]:
            item.add_marker(pytest.mark.xdist_group(group))
            _name_the_group(item, group)
    items[:] = longest_first(items, lambda i: i.nodeid.split("@", 1)[0], lambda i: units[id(i)])


def _pg_database() -> Iterator[str]:
    name = f"mowfleet_test_{uuid.uuid4().hex[:10]}"
    admin = create_engine(PG_ADMIN_URL, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield PG_ADMIN_URL.rsplit("/", 1)[0] + f"/{name}"
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


@pytest.fixture(params=BACKENDS)
def empty_database_url(request, tmp_path) -> Iterator[str]:
    """A database with nothing in it, not even migrated, on each backend: one per test."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'empty.db'}"
    else:
        yield from _pg_database()


# The engine that empties a session database's tables after each test, one per database for the session: a
# new engine for each test made a new connection (and on PostgreSQL its start-up) every time, several times
# the cost of the DELETEs themselves.
_EMPTYING: dict[str, Engine] = {}


@pytest.fixture(scope="session", params=BACKENDS)
def database_url(request, tmp_path_factory) -> Iterator[str]:
    """One migrated database per backend for the session; tables are emptied after every test."""
    from backend.db.migrate import upgrade

    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path_factory.mktemp('db') / 'mowfleet.db'}"
        upgrade(url)
        _EMPTYING[url] = create_engine(url)
        yield url
        _EMPTYING.pop(url).dispose()
    else:
        gen = _pg_database()
        url = next(gen)
        upgrade(url)
        _EMPTYING[url] = create_engine(url)
        yield url
        _EMPTYING.pop(url).dispose()  # before the database is dropped
        gen.close()


def _empty_all_tables(url: str) -> None:
    engine = _EMPTYING.get(url)
    own = engine is None
    engine = create_engine(url) if engine is None else engine
    with engine.begin() as conn:
        for table in reversed(Base.metadata.sorted_tables):
            conn.execute(table.delete())
    if own:
        engine.dispose()


@pytest.fixture
def settings(database_url, tmp_path):
    from backend.config import Settings

    s = Settings(
        database_url=database_url,
        data_dir=tmp_path,
        admin_password="admin-pass-1",
        secret_key="test-secret-key-that-is-long-enough-for-hs256",
        static_dir=tmp_path / "no-ui",
        zenoh_listen=f"tcp/127.0.0.1:{free_port()}",
        sim_mowers=0,
        fleet_link=False,  # REST tests need no Zenoh session; tests of the fleet turn it on
        argon2_time_cost=1,  # cheap hashes keep the suite fast; production keeps the strong default
        argon2_memory_kib=1024,
    )
    yield s
    _empty_all_tables(database_url)


@pytest.fixture
def app(settings):
    from backend.app import create_app

    return create_app(settings)


@pytest.fixture
def client(app):
    from fastapi.testclient import TestClient

    with TestClient(app) as c:
        yield c


def login(client, username: str = "admin", password: str = "admin-pass-1") -> dict[str, str]:
    r = client.post("/api/v1/auth/token", data={"username": username, "password": password})
    assert r.status_code == 200, r.text
    return {"Authorization": f"Bearer {r.json()['access_token']}"}


@pytest.fixture
def admin_headers(client) -> dict[str, str]:
    return login(client)


@pytest.fixture
def make_user(client, admin_headers):
    def _make(username: str, role: str, password: str = "password-123") -> dict[str, str]:
        r = client.post(
            "/api/v1/users",
            json={"username": username, "password": password, "role": role},
            headers=admin_headers,
        )
        assert r.status_code == 201, r.text
        return login(client, username, password)

    return _make
