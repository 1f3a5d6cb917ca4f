"""Engine and session factory."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy import Engine, create_engine, event, make_url
from sqlalchemy.orm import Session, sessionmaker

POOL = {"pool_size": 10, "max_overflow": 40}
POOL_CONNECTIONS = POOL["pool_size"] + POOL["max_overflow"]  # at most this many connections at once
POOL_TIMEOUT_S = 10  # a request waits at most this long for a free connection, then gets a 503

# A database server that vanishes without closing its connections (a pulled cable, a crashed host) must
# not leave requests and ingest waiting on a socket for ever: libpq gives up on a connection attempt after
# connect_timeout, and on an established connection when sent data stays unacknowledged (tcp_user_timeout)
# or an idle link stops answering keepalives. A URL's own values for these win.
#
# The server needs the same care for the backend's end: a session whose client vanished in the middle of a
# transaction keeps that transaction's row locks until the server notices, and every later write of those
# rows (the track writer's mission progress) waits behind it. The server probes an idle client with
# keepalives like the client's, and ends a session left in an open transaction for longer than any the
# backend keeps open (the longest waits on a mower: dispatch_attempts x dispatch_timeout_s, seconds).
IDLE_IN_TRANSACTION_TIMEOUT_S = 300
POSTGRES_CONNECT_ARGS = {
    "connect_timeout": 5,
    "tcp_user_timeout": 10_000,  # ms
    "keepalives": 1,
    "keepalives_idle": 10,
    "keepalives_interval": 5,
    "keepalives_count": 3,
    "options": " ".join(
        f"-c {k}={v}"
        for k, v in {
            "idle_in_transaction_session_timeout": f"{IDLE_IN_TRANSACTION_TIMEOUT_S}s",
            "tcp_keepalives_idle": 10,
            "tcp_keepalives_interval": 5,
            "tcp_keepalives_count": 3,
        }.items()
    ),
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
    return create_engine(
        url, pool_pre_ping=True, pool_timeout=POOL_TIMEOUT_S, connect_args=connect_args, **pool
    )


def make_session_factory(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(engine, expire_on_commit=False)
