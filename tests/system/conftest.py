import uuid

import pytest
from sqlalchemy import create_engine, text

from tests.conftest import BACKENDS, PG_ADMIN_URL
from tests.system.harness import System


@pytest.fixture(params=BACKENDS)
def database(request):
    """The backend's database for one system test: its own SQLite file, or its own PostgreSQL database."""
    if request.param == "sqlite":
        yield None
        return
    name = f"mowfleet_sys_{uuid.uuid4().hex[:10]}"
    admin = create_engine(PG_ADMIN_URL, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield PG_ADMIN_URL.rsplit("/", 1)[0] + f"/{name}"
    finally:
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


@pytest.fixture(autouse=True)
def _print_logs_on_failure(request, tmp_path):
    yield
    rep = getattr(request.node, "rep_call", None)
    if rep is not None and rep.failed:
        for f in sorted(tmp_path.glob("*.log")):
            print(f"==== {f.name}\n" + f.read_text(errors="replace")[-3000:])


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)
