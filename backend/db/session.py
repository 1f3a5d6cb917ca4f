"""Engine and session factory."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.orm import Session, sessionmaker

POOL = {"pool_size": 10, "max_overflow": 40}
POOL_CONNECTIONS = POOL["pool_size"] + POOL["max_overflow"]  # at most this many connections at once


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
    return create_engine(url, pool_pre_ping=True, **pool)


def make_session_factory(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(engine, expire_on_commit=False)
