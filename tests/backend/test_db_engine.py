"""PostgreSQL connections give up on a database that stops answering instead of waiting for ever, and a
pooled connection the server closed is replaced before a request gets it."""

import pytest
from sqlalchemy import text

from backend.db import session as db_session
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


def _server_closes(pid: int) -> None:
    other = make_engine(PG_ADMIN_URL)
    try:
        with other.connect() as conn:
            conn.execute(text("SELECT pg_terminate_backend(:pid)"), {"pid": pid})
    finally:
        other.dispose()


def test_a_connection_the_server_closed_while_idle_is_replaced(monkeypatch):
    monkeypatch.setattr(db_session, "PING_IDLE_S", 0.0)  # every checkout counts as after a long idle
    engine = make_engine(PG_ADMIN_URL, {"pool_size": 1, "max_overflow": 1})
    try:
        with engine.connect() as conn:
            pid = conn.execute(text("SELECT pg_backend_pid()")).scalar_one()
        _server_closes(pid)
        with engine.connect() as conn:  # no error: the dead one was found by its ping and replaced
            assert conn.execute(text("SELECT pg_backend_pid()")).scalar_one() != pid
    finally:
        engine.dispose()


def test_a_connection_back_from_a_request_moments_ago_is_not_pinged_again():
    engine = make_engine(PG_ADMIN_URL, {"pool_size": 1, "max_overflow": 0})
    try:
        with engine.connect() as conn:
            conn.execute(text("SELECT 1"))
        pings = []
        ping = engine.dialect.do_ping
        engine.dialect.do_ping = lambda c: pings.append(c) or ping(c)  # type: ignore[method-assign]
        for _ in range(5):
            with engine.connect() as conn:
                conn.execute(text("SELECT 2"))
        assert pings == []
    finally:
        engine.dispose()
