import pytest

from tests.conftest import BACKENDS, _pg_database
from tests.system.harness import System


@pytest.fixture(params=BACKENDS)
def database(request):
    """The backend's database for one system test: its own SQLite file, or its own PostgreSQL database."""
    if request.param == "sqlite":
        yield None
        return
    gen = _pg_database()
    yield next(gen)
    gen.close()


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
            print(f"==== {f.name}\n" + f.read_text(errors="replace")[-12000:])


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)
