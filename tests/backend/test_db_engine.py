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


def test_the_server_ends_a_session_whose_client_left_it_in_a_transaction():
    """A backend that vanished mid-transaction (a lost host, a cut link) does not hold its row locks
    for ever: the server probes the client and ends a session idle in its transaction."""
    from sqlalchemy import text

    from backend.db.session import IDLE_IN_TRANSACTION_TIMEOUT_S

    engine = make_engine(PG_ADMIN_URL)
    try:
        with engine.connect() as conn:
            show = {
                n: conn.execute(text(f"SHOW {n}")).scalar()
                for n in ("idle_in_transaction_session_timeout", "tcp_keepalives_idle")
            }
    finally:
        engine.dispose()
    assert show == {
        "idle_in_transaction_session_timeout": f"{IDLE_IN_TRANSACTION_TIMEOUT_S // 60}min",
        "tcp_keepalives_idle": "10",
    }
