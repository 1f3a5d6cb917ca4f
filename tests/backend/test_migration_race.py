"""Replicas that start together on a fresh PostgreSQL database: both run the migrations and make the first
admin at the same moment; both succeed, the schema is at head once, and there is one admin."""

from __future__ import annotations

import multiprocessing
from typing import Any

import pytest
from alembic.script import ScriptDirectory
from sqlalchemy import create_engine, text

from backend.app import ensure_first_admin
from backend.config import Settings
from backend.db.migrate import alembic_config, current, upgrade
from backend.db.session import make_session_factory
from tests.conftest import _pg_database

STARTS = 3  # replicas starting at once


@pytest.fixture
def fresh_pg():
    gen = _pg_database()
    yield next(gen)
    gen.close()


def _start(url: str, barrier: Any, results: Any) -> None:
    """One replica's start (a process of its own): upgrade, then the first admin."""
    engine = create_engine(url)
    try:
        with engine.connect():
            pass  # connected before the start: the race is the migrations', not the connections'
        barrier.wait(60)
        upgrade(url, engine=engine)
        with make_session_factory(engine)() as db:
            results.put(("ok", ensure_first_admin(db, Settings(database_url=url, admin_password=""))))
    except BaseException as exc:
        results.put(("error", repr(exc)))
    finally:
        engine.dispose()


def _start_together(url: str, n: int) -> tuple[list[str], list[str | None]]:
    """n processes released at once; their errors, and the passwords they generated."""
    ctx = multiprocessing.get_context("spawn")
    barrier, results = ctx.Barrier(n), ctx.Queue()
    procs = [ctx.Process(target=_start, args=(url, barrier, results)) for _ in range(n)]
    for p in procs:
        p.start()
    outcomes = [results.get(timeout=180) for _ in procs]
    for p in procs:
        p.join(30)
    errors = [str(v) for kind, v in outcomes if kind == "error"]
    return errors, [v for kind, v in outcomes if kind == "ok"]


def test_replicas_starting_together_migrate_a_fresh_database_once(fresh_pg):
    errors, passwords = _start_together(fresh_pg, STARTS)
    assert not errors, errors
    assert len(passwords) == STARTS
    head = ScriptDirectory.from_config(alembic_config(fresh_pg)).get_current_head()
    assert current(fresh_pg) == head
    engine = create_engine(fresh_pg)
    try:
        with engine.connect() as conn:
            versions = conn.execute(text("SELECT version_num FROM alembic_version")).scalars().all()
            admins = conn.execute(text("SELECT username FROM users WHERE role = 'admin'")).scalars().all()
    finally:
        engine.dispose()
    assert versions == [head]
    assert admins == ["admin"]
    # one of them made the admin, and printed its generated password; the others found it made
    assert len([p for p in passwords if p]) == 1
