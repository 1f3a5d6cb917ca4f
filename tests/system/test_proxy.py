"""The fault tests' proxy drops a connection the way a network does: both ends see it go.

A proxy that closed its side towards PostgreSQL only when its other thread happened to wake kept the
server's session open after the backend's end was gone. Such a session, left in a transaction, holds its
row locks for ever: after a database outage every later write of the backend waited on them.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator

import psycopg
import pytest

from tests.conftest import _pg_database
from tests.system.harness import wait_for
from tests.system.proxy import CuttableProxy


@pytest.fixture
def pg() -> Iterator[str]:
    """A PostgreSQL database of the test's own (a libpq URL)."""
    gen = _pg_database()
    yield next(gen).replace("postgresql+psycopg://", "postgresql://")
    gen.close()


@pytest.fixture
def locked_row(pg):
    """A one-row table in it, and a direct connection to it."""
    with psycopg.connect(pg, autocommit=True) as direct:
        direct.execute("CREATE TABLE held (id int PRIMARY KEY)")
        direct.execute("INSERT INTO held VALUES (1)")
        yield direct


def row_is_free(direct: psycopg.Connection) -> bool:
    try:
        with direct.transaction():
            direct.execute("SELECT id FROM held WHERE id = 1 FOR UPDATE NOWAIT")
        return True
    except psycopg.errors.LockNotAvailable:
        return False


@pytest.mark.parametrize("how", ["client_gone", "cut"])
def test_a_dropped_connection_ends_the_servers_session_and_its_locks(pg, locked_row, how):
    proxy = CuttableProxy(5432)
    try:
        through = psycopg.connect(pg.replace("127.0.0.1:5432", f"127.0.0.1:{proxy.port}"), connect_timeout=30)
        through.execute("SELECT id FROM held WHERE id = 1 FOR UPDATE")  # in a transaction: the row is locked
        assert not row_is_free(locked_row)
        if how == "client_gone":  # the backend's end vanishes without a word (a killed process, a lost host)
            with socket.fromfd(through.fileno(), socket.AF_INET, socket.SOCK_STREAM) as end:
                end.shutdown(socket.SHUT_RDWR)
        else:
            proxy.cut()
        wait_for(lambda: row_is_free(locked_row), 30, "the server to end the dropped session")
    finally:
        proxy.close()
