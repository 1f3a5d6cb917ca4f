"""Alembic, driven from code: `mowfleet db upgrade` and the app's start both call `upgrade`.

Replicas that start together on one PostgreSQL database would each run the migrations at once (two
`CREATE TABLE`s of one table, two rows in `alembic_version`): on PostgreSQL an upgrade first takes a
transaction-level advisory lock (:data:`SCHEMA_LOCK`), so the second waits for the first's commit and then
finds the schema at head. SQLite is one file of one process: nothing to take."""

from __future__ import annotations

from functools import cache

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import Connection, Engine, text

from backend.config import REPO_ROOT, get_settings
from backend.db.session import make_engine


def alembic_config(url: str) -> Config:
    cfg = Config()
    cfg.set_main_option("script_location", str(REPO_ROOT / "migrations"))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return cfg


# pg_advisory_xact_lock's key for schema changes and the first admin: one bigint, "mowfleet" in ASCII
SCHEMA_LOCK = int.from_bytes(b"mowfleet", "big") & 0x7FFF_FFFF_FFFF_FFFF


def take_schema_lock(conn: Connection) -> None:
    """Waits for, then holds until this transaction ends, the lock of schema changes (PostgreSQL only)."""
    if conn.dialect.name == "postgresql":
        conn.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": SCHEMA_LOCK})


@cache
def head_revision() -> str | None:
    """The newest migration's revision, read from the scripts once per process (they do not change
    while it runs)."""
    return ScriptDirectory.from_config(alembic_config("sqlite://")).get_current_head()


def upgrade(url: str | None = None, engine: Engine | None = None) -> None:
    """Migrates the database to the newest revision; a database already there is left as it is without
    loading Alembic's environment and every migration script again (each start of the app calls this)."""
    url = url or get_settings().resolved_database_url()
    cfg = alembic_config(url)
    engine = engine or make_engine(url)
    with engine.begin() as conn:
        take_schema_lock(conn)  # the first statement: what it reads next is what the previous holder left
        if MigrationContext.configure(conn).get_current_revision() == head_revision():
            return
        cfg.attributes["connection"] = conn
        command.upgrade(cfg, "head")


def current(url: str | None = None) -> str | None:
    url = url or get_settings().resolved_database_url()
    with make_engine(url).connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()
