"""Mower leases between backend replicas (PostgreSQL), and track points written once."""

from __future__ import annotations

import time

import pytest
from sqlalchemy import create_engine, select
from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session, sessionmaker

from backend.db.models import TrackPoint
from backend.fleet.lease import LeaseManager
from backend.fleet.replica import replica_problems
from backend.fleet.track_store import _insert_track_points

# A lease lasts 5 s: longer than any pause a loaded machine makes between two ticks of a test (a 1 s one
# could run out between a replica's tick and the assert on what it owns); the expiry tests wait it out.
TTL, RENEW = 5.0, 0.1
FLEET = [f"m{i}" for i in range(5)]


@pytest.fixture
def sf(settings):
    engine = create_engine(settings.database_url)
    yield sessionmaker(engine)
    engine.dispose()


@pytest.fixture
def pg_sf(sf, settings):
    assert settings.database_url.startswith("postgresql"), "leases are kept in PostgreSQL"
    return sf


# Leases are kept in PostgreSQL only (a replica refuses SQLite): these run on it alone.
on_postgresql = pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)


def settle(*replicas: LeaseManager, rounds: int = 4) -> None:
    for _ in range(rounds):
        for r in replicas:
            r.tick(FLEET)


@on_postgresql
def test_two_replicas_share_the_fleet_each_mower_owned_once(pg_sf):
    a, b = LeaseManager("a", pg_sf, TTL, RENEW), LeaseManager("b", pg_sf, TTL, RENEW)
    a.tick(FLEET)
    assert a.owned() == set(FLEET)  # alone, a replica owns every mower
    settle(a, b)
    assert not a.owned() & b.owned()
    assert a.owned() | b.owned() == set(FLEET)
    assert {len(a.owned()), len(b.owned())} == {2, 3}
    assert all(b.owner_of(m) == ("a" if m in a.owned() else "b") for m in FLEET)


@on_postgresql
def test_a_dead_replicas_mowers_are_taken_over_once_its_leases_expire(pg_sf):
    a, b = LeaseManager("a", pg_sf, TTL, RENEW), LeaseManager("b", pg_sf, TTL, RENEW)
    settle(a, b)
    theirs = set(b.owned())
    # b stops renewing (killed): a takes its mowers only after b's leases ran out
    assert not a.tick(FLEET).gained
    deadline = time.monotonic() + 30
    gained: set[str] = set()
    while gained != theirs and time.monotonic() < deadline:
        time.sleep(RENEW)
        gained |= a.tick(FLEET).gained
    assert gained == theirs
    assert a.owned() == set(FLEET)


@on_postgresql
def test_a_replica_cut_off_from_the_database_stops_owning_at_its_expiry(pg_sf):
    a = LeaseManager("a", pg_sf, TTL, RENEW)
    a.tick(FLEET)
    assert a.owned() == set(FLEET)

    def unreachable() -> Session:
        raise OperationalError("connect", {}, Exception("connection refused"))

    a.sf = unreachable  # type: ignore[assignment]
    a.tick(FLEET)  # fails: nothing renewed
    time.sleep(TTL + 0.1)
    assert a.owned() == frozenset()
    assert a.tick(FLEET).lost == set()  # nothing left to lose; no error escapes


@on_postgresql
def test_a_clean_stop_hands_the_mowers_over_at_once(pg_sf):
    a, b = LeaseManager("a", pg_sf, TTL, RENEW), LeaseManager("b", pg_sf, TTL, RENEW)
    settle(a, b)
    theirs = set(a.owned())
    a.release_all()
    assert a.owned() == frozenset()
    assert b.tick(FLEET).gained == theirs  # no wait for an expiry


def test_replica_settings_are_checked(settings):
    assert replica_problems(settings) == []  # a single backend
    bad = settings.model_copy(update={"replica_id": "r/1"})
    assert "MOWFLEET_REPLICA_ID" in replica_problems(bad)[0]
    sqlite = settings.model_copy(update={"replica_id": "r1", "database_url": "sqlite:///x.db"})
    assert "PostgreSQL" in replica_problems(sqlite)[0]
    slow = settings.model_copy(
        update={"replica_id": "r1", "database_url": "postgresql+psycopg://x/y", "lease_renew_s": 2.0}
    )
    assert "MOWFLEET_LEASE_RENEW_S" in replica_problems(slow)[0]


def _row(seq: int) -> tuple:
    return ("m1", None, "b1", seq, float(seq), 8.5, 47.3, 0.0, 0.0, 0.0, 0.0, 4, True, 80.0, None)


def test_a_track_point_written_twice_is_stored_once(sf):
    """A replay of what was stored already, or a batch written again by a new owner, doubles nothing and
    does not refuse the rows that are new."""
    with sf() as db:
        _insert_track_points(db, [_row(s) for s in range(5)])
        db.commit()
    with sf() as db:
        _insert_track_points(db, [_row(s) for s in range(3, 8)])
        db.commit()
    with sf() as db:
        stored = list(db.scalars(select(TrackPoint.seq).where(TrackPoint.mower_id == "m1")))
    assert sorted(stored) == list(range(8))


def test_an_alert_applied_twice_is_stored_once(settings, sf):
    """The new owner of a mower applies the events it heard while the mower changed hands: an alert the
    previous owner stored already is not stored again, and a new one is."""
    import asyncio

    from backend.db.models import Alert
    from backend.fleet.hub import LiveHub
    from backend.fleet.service import FleetService
    from protocol.messages import Event, EventKind

    fleet = FleetService(settings, sf, LiveHub())

    def alert(seq: int) -> Event:
        return Event(
            mower_id="m1",
            boot="b1",
            seq=seq,
            t=float(seq),
            kind=EventKind.alert,
            code="obstacle",
            message="x",
        )

    async def scenario() -> None:
        fleet.state.loop = asyncio.get_running_loop()
        for ev in (alert(1), alert(1), alert(2)):
            await asyncio.to_thread(fleet.reconciler.apply_event, ev)

    asyncio.run(scenario())
    with sf() as db:
        stored = sorted(db.scalars(select(Alert.event_seq).where(Alert.mower_id == "m1")))
    assert stored == [1, 2]
