"""PostgreSQL connections give up on a database that stops answering instead of waiting for ever."""

import pytest

from backend.db.session import POSTGRES_CONNECT_ARGS, make_engine
from tests.conftest import BACKENDS, PG_ADMIN_URL

pytestmark = pytest.mark.skipif("postgresql" not in BACKENDS, reason="PostgreSQL is not a test database")


def _connection_parameters(url: str) -> dict[str, str]:
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            return conn.connection.driver_connection.info.get_parameters()
    finally:
        engine.dispose()


def test_connections_carry_timeouts_and_keepalives():
    params = _connection_parameters(PG_ADMIN_URL)
    for name, value in POSTGRES_CONNECT_ARGS.items():
        assert params[name] == str(value), name


def test_a_urls_own_timeout_wins():
    params = _connection_parameters(PG_ADMIN_URL + "?connect_timeout=2&tcp_user_timeout=3000")
    assert params["connect_timeout"] == "2"
    assert params["tcp_user_timeout"] == "3000"
    assert params["keepalives_idle"] == str(POSTGRES_CONNECT_ARGS["keepalives_idle"])
