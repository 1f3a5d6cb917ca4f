"""Engine and session factory."""

from __future__ import annotations

import time
from pathlib import Path

from sqlalchemy import Engine, create_engine, event, make_url
from sqlalchemy.exc import DisconnectionError
from sqlalchemy.orm import Session, sessionmaker

POOL = {"pool_size": 10, "max_overflow": 40}
POOL_CONNECTIONS = POOL["pool_size"] + POOL["max_overflow"]  # at most this many connections at once
POOL_TIMEOUT_S = 10  # a request waits at most this long for a free connection, then gets a 503
# A pooled PostgreSQL connection idle this long is pinged before it is handed out (one round trip): one the
# server closed meanwhile (a restart, an idle timeout) is replaced, not failed in a request. A connection
# back in the pool more recently than that was just working; pinging it too (SQLAlchemy's pool_pre_ping)
# cost every request an extra round trip, with two waits for the GIL, on a busy server.
PING_IDLE_S = 2.0

# A database server that vanishes without closing its connections (a pulled cable, a crashed host) must
# not leave requests and ingest waiting on a socket for ever: libpq gives up on a connection attempt after
# connect_timeout, and on an established connection when sent data stays unacknowledged (tcp_user_timeout)
# or an idle link stops answering keepalives. A URL's own values for these win.
POSTGRES_CONNECT_ARGS = {
    "connect_timeout": 5,
    "tcp_user_timeout": 10_000,  # ms
    "keepalives": 1,
    "keepalives_idle": 10,
    "keepalives_interval": 5,
    "keepalives_count": 3,
}


def is_memory_sqlite(url: str) -> bool:
    return url.startswith("sqlite") and url.split("///", 1)[-1] in ("", ":memory:", url)


def make_engine(url: str, pool: dict[str, int] | None = None) -> Engine:
    pool = POOL if pool is None else pool
    if url.startswith("sqlite"):
        path = url.split("///", 1)[-1]
        file_db = not is_memory_sqlite(url)
        if file_db:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        engine = create_engine(
            url, connect_args={"check_same_thread": False, "timeout": 30}, **(pool if file_db else {})
        )

        @event.listens_for(engine, "connect")
        def _sqlite_pragmas(dbapi_conn, _record) -> None:
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute("PRAGMA synchronous=NORMAL")
            cur.close()

        return engine
    parsed = make_url(url)
    connect_args = (
        {k: v for k, v in POSTGRES_CONNECT_ARGS.items() if k not in parsed.query}
        if parsed.get_backend_name() == "postgresql"
        else {}
    )
    engine = create_engine(url, pool_timeout=POOL_TIMEOUT_S, connect_args=connect_args, **pool)
    ping_when_idle(engine, PING_IDLE_S)
    return engine


def ping_when_idle(engine: Engine, idle_s: float) -> None:
    """Pool checkouts ping a connection that sat idle `idle_s` or more; a dead one is replaced (the pool
    tries again with a new connection, as pool_pre_ping does). A failure in use still invalidates the
    pool's older connections, so a restarted server costs the requests in flight at most."""
    dbapi_error = engine.dialect.loaded_dbapi.Error

    @event.listens_for(engine, "connect")
    def _connected(_dbapi_conn, record) -> None:
        record.info["idle_since"] = time.monotonic()

    @event.listens_for(engine, "checkin")
    def _checked_in(_dbapi_conn, record) -> None:
        if record is not None:
            record.info["idle_since"] = time.monotonic()

    @event.listens_for(engine, "checkout")
    def _checked_out(dbapi_conn, record, _proxy) -> None:
        since = record.info.get("idle_since")
        if since is not None and time.monotonic() - since < idle_s:
            return
        try:
            alive = engine.dialect.do_ping(dbapi_conn)
        except dbapi_error as exc:
            raise DisconnectionError(f"a pooled connection is gone: {exc}") from exc
        if not alive:
            raise DisconnectionError("a pooled connection does not answer")


def make_session_factory(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(engine, expire_on_commit=False)
