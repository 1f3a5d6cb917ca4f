import uuid
from dataclasses import dataclass

import pytest
from sqlalchemy import create_engine, make_url, text

from tests.conftest import BACKENDS, PG_ADMIN_URL, _pg_database
from tests.system.harness import System, stored_track
from tests.system.proxy import CuttableProxy


@pytest.fixture(params=BACKENDS)
def database(request):
    """The backend's database for one system test: its own SQLite file, or its own PostgreSQL database."""
    if request.param == "sqlite":
        yield None
        return
    gen = _pg_database()
    yield next(gen)
    gen.close()


@dataclass
class ProxiedDatabase:
    proxy: CuttableProxy  # between the backend and PostgreSQL: cut or stall it
    url: str  # the database through the proxy, without connection options
    direct_url: str  # the database itself, for the test's own reads

    def stored_track(self, mission_id: int) -> list[tuple[str, int]]:
        """(boot, seq) of every track point of a mission, read straight from the database."""
        return stored_track(self.direct_url, mission_id)


@pytest.fixture
def proxied_pg():
    """A PostgreSQL database of its own, reached through a proxy that can cut or stall it."""
    name = f"mowfleet_proxied_{uuid.uuid4().hex[:8]}"
    admin = create_engine(PG_ADMIN_URL, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    proxy = CuttableProxy(5432)
    direct = make_url(PG_ADMIN_URL).set(database=name)
    proxied = direct.set(host="127.0.0.1", port=proxy.port)
    try:
        yield ProxiedDatabase(proxy, *(u.render_as_string(hide_password=False) for u in (proxied, direct)))
    finally:
        proxy.close()
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


@pytest.fixture
def system(tmp_path, database):
    s = System(tmp_path, database_url=database)
    s.start_backend()
    try:
        yield s
    finally:
        s.stop()


@pytest.fixture
def sqlite_system(tmp_path):
    """The backend on SQLite alone, for a test about the mowers rather than the database."""
    s = System(tmp_path)
    s.start_backend()
    try:
        yield s
    finally:
        s.stop()


@pytest.fixture(autouse=True)
def _print_logs_on_failure(request, tmp_path):
    yield
    rep = getattr(request.node, "rep_call", None)
    if rep is not None and rep.failed:
        for f in sorted(tmp_path.glob("*.log")):
            print(f"==== {f.name}\n" + f.read_text(errors="replace")[-12000:])


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)
