"""Track points and snapshots on their way to the database.

Kept track points wait in a bounded buffer; a flush writes them (COPY on PostgreSQL) with the mission
progress and, every mower_snapshot_s, each mower's telemetry snapshot, from a worker thread. Database
trouble does not lose samples: the batch stays buffered and is written when the database is back. A track
point is stored once per (mower, boot, seq): a replay or a batch written again after a failover doubles
nothing (`backend/fleet/idempotent.py`).
"""

from __future__ import annotations

import asyncio
import logging
import math
import operator
import time
import zlib
from collections import deque
from datetime import UTC, datetime
from typing import Any, cast

from sqlalchemy import Table, bindparam, select, update
from sqlalchemy.exc import DBAPIError, SQLAlchemyError
from sqlalchemy.orm import Session

from backend import audit
from backend.db.models import MissionRecord, MowerRecord
from backend.fleet.idempotent import copy_once
from backend.fleet.ingest import WireTelemetry
from backend.fleet.live_state import ActiveMission, FleetState, MowerLive
from backend.fleet.missions import TERMINAL
from protocol.geo import geodesic_distance_m
from protocol.messages import MissionState
from protocol.mission_states import track_of

log = logging.getLogger("mowfleet.fleet")

MAX_BUFFERED_ROWS = 2_000_000

# a track point's columns in the order rows are kept, with the type COPY dumps each value as (in its text
# format the server reads them into its columns)
_TRACK_COLUMN_TYPES = {
    "mower_id": "text",
    "mission_id": "int4",
    "boot": "text",
    "seq": "int4",
    "t": "float8",
    "lon": "float8",
    "lat": "float8",
    "x": "float8",
    "y": "float8",
    "heading_deg": "float8",
    "speed_mps": "float8",
    "fix_quality": "int4",
    "cutting": "bool",
    "battery_pct": "float8",
    "fuel_pct": "float8",
}
TRACK_COLUMNS = tuple(_TRACK_COLUMN_TYPES)
_TRACK_COPY_TYPES = tuple(_TRACK_COLUMN_TYPES.values())


_BY_MOWER = operator.itemgetter(0, 2, 3)  # mower_id, boot, seq
_MOWERS = cast(Table, MowerRecord.__table__)  # a mapped class's table (typed as any FromClause)
# a mower's snapshot: one statement executed for many mowers (Core, none of the ORM's work per row)
_SNAPSHOT = (
    update(_MOWERS)
    .where(_MOWERS.c.id == bindparam("b_id"))
    .values(
        last_telemetry=bindparam("b_telemetry"),
        boot=bindparam("b_boot"),
        last_seq=bindparam("b_seq"),
        last_seen=bindparam("b_seen"),
    )
)


def _insert_track_points(db: Session, rows: list[tuple]) -> None:
    """The hot path of ingest, kept short so it holds the GIL briefly: PostgreSQL's COPY (rows written by
    psycopg's C code), elsewhere one executemany through the driver; both in the session's transaction."""
    conn = db.connection()
    if conn.dialect.name == "postgresql":
        raw = conn.connection.driver_connection
        assert raw is not None  # an open session's connection has its psycopg connection
        copy = f"COPY track_points ({', '.join(TRACK_COLUMNS)}) FROM STDIN"

        def copy_rows() -> None:
            with raw.cursor() as cur, cur.copy(copy) as cp:
                cp.set_types(_TRACK_COPY_TYPES)  # each value's dumper known up front: half the cost per row
                write = cp.write_row
                for row in rows:
                    write(row)

        try:
            copy_once(raw, copy_rows, TRACK_COLUMNS, rows)  # a row stored already is skipped, not doubled
        except conn.dialect.loaded_dbapi.Error as exc:  # the driver's own: as SQLAlchemy would raise it
            raise DBAPIError.instance(copy, None, exc, conn.dialect.loaded_dbapi.Error) from exc
        return
    rows = sorted(rows, key=_BY_MOWER)  # SQLite's index of (mower, boot, seq) grows in order: ~25 % less CPU
    mark = "?" if conn.dialect.paramstyle == "qmark" else "%s"
    sql = (
        f"INSERT INTO track_points ({', '.join(TRACK_COLUMNS)}) "
        f"VALUES ({', '.join([mark] * len(TRACK_COLUMNS))}) ON CONFLICT (mower_id, boot, seq) DO NOTHING"
    )
    # the driver's own executemany on the session's connection, in its transaction: the rows are plain
    # numbers and strings, so SQLAlchemy's per-row parameter processing would only copy them
    driver = conn.connection.driver_connection
    assert driver is not None
    cur = driver.cursor()
    try:
        cur.executemany(sql, rows)
    except conn.dialect.loaded_dbapi.Error as exc:
        raise DBAPIError.instance(sql, None, exc, conn.dialect.loaded_dbapi.Error) from exc
    finally:
        cur.close()


def _mower_rows(mowers: list[MowerLive]) -> list[dict[str, Any]]:
    return [
        {
            "b_id": m.id,
            "b_telemetry": m.telemetry,
            "b_boot": m.boot,
            "b_seq": m.contiguous,
            "b_seen": datetime.fromtimestamp(m.last_seen, UTC) if m.last_seen else None,
        }
        for m in mowers
    ]


def _mission_rows(missions: list[ActiveMission]) -> list[dict[str, Any]]:
    return [
        {"id": a.id, "progress": a.progress, "segment": a.segment, "covered_fraction": a.coverage.fraction}
        for a in missions
    ]


def _position(t: WireTelemetry) -> tuple[tuple[float, float], bool]:
    """Where the sample is: its field coordinates when it has them (True), else its lon/lat (False)."""
    if t.x is not None and t.y is not None:
        return (t.x, t.y), True
    return (t.lon, t.lat), False


def _moved_m(here: tuple, last: tuple, local: bool) -> float:
    """How far the mower is from the last kept point: in its field frame, or geodesic from lon/lat."""
    if local:
        return math.dist(here, last[:2])
    return geodesic_distance_m(last[0], last[1], here[0], here[1])


class TrackStore:
    def __init__(self, state: FleetState) -> None:
        self.state = state
        self.rows: deque[tuple] = deque()  # track points (TRACK_COLUMNS) not yet written
        self._writing: list[tuple] = []  # the batch a flush is writing now (out of self.rows)
        self._flush_lock = asyncio.Lock()
        self.db_ok = True

    # -- keeping ----------------------------------------------------------------------------------------
    def row(self, m: MowerLive, t: WireTelemetry) -> tuple | None:
        """The sample as a track point (TRACK_COLUMNS), or None when it is too close to the last one kept."""
        s = self.state.settings
        here, local = _position(t)
        last = m.last_kept
        if (
            last is not None
            and not t.replayed
            and t.t - last[2] < s.track_max_interval_s
            and _moved_m(here, last, local) < s.track_resolution_m
        ):
            return None
        m.last_kept = (here[0], here[1], t.t)
        return (
            m.id,
            track_of(t.mission_id, t.mission_state),
            t.boot,
            t.seq,
            t.t,
            t.lon,
            t.lat,
            t.x,
            t.y,
            t.heading_deg,
            t.speed_mps,
            t.fix_quality,
            t.cutting,
            t.power.battery_pct,
            t.power.fuel_pct,
        )

    def keep(self, m: MowerLive, t: WireTelemetry) -> None:
        """One sample's track point, if it is kept (see `row`)."""
        row = self.row(m, t)
        if row is not None:
            self._make_room(1)
            self.rows.append(row)

    def extend(self, rows: list[tuple]) -> None:
        """A batch's track points: the oldest buffered go when full, as if each had been added alone."""
        if rows:
            self.rows.extend(rows)
            self._make_room(0)

    def _make_room(self, n: int) -> None:
        """Drops the oldest buffered track points so that n more fit in MAX_BUFFERED_ROWS (counting the
        batch being written, which stays whole)."""
        over = len(self.rows) + len(self._writing) + n - MAX_BUFFERED_ROWS
        if over <= 0:
            return
        over = min(over, len(self.rows))
        for _ in range(over):
            self.rows.popleft()
        self.state.stats["dropped"] += over
        log.error("track buffer full: the oldest %d buffered points were dropped", over)

    # -- writing ----------------------------------------------------------------------------------------
    async def flush_loop(self) -> None:
        while True:
            await asyncio.sleep(self.state.settings.ingest_flush_s)
            try:
                await self.flush()
            except Exception:
                log.exception("flushing telemetry to the database failed; it stays buffered")

    async def flush(self, all_mowers: bool = False) -> None:
        """Writes buffered track points, mission progress and (every mower_snapshot_s) mower snapshots."""
        async with self._flush_lock:
            state = self.state
            new_ids, state.new_mowers = state.new_mowers, []
            now = time.monotonic()
            dirty_mowers = self.snapshots_due(now, all_mowers)
            dirty_missions = [a for a in state.active.values() if a.dirty]
            if not (self.rows or new_ids or dirty_mowers or dirty_missions):
                return
            _set_dirty(dirty_mowers, dirty_missions, False)
            mower_rows, mission_rows = _mower_rows(dirty_mowers), _mission_rows(dirty_missions)
            # the batch leaves the buffer while it is written: what the buffer drops meanwhile (when
            # full) is never a row of this batch, and what arrives meanwhile is never counted as stored
            batch, self.rows = list(self.rows), deque()
            self._writing = batch
            write = asyncio.ensure_future(
                asyncio.to_thread(self.write, new_ids, batch, mower_rows, mission_rows)
            )
            try:
                await asyncio.shield(write)
            except asyncio.CancelledError:
                # cancelled mid-write (at stop): the write's thread goes on regardless, so wait for it,
                # and its rows are counted once, as written or put back
                await asyncio.wait([write])
                raise
            except (SQLAlchemyError, OSError):
                pass  # the database is away: the batch stays buffered (below)
            finally:
                error = write.exception()
                self._written(batch, error)
                if error is not None:
                    _set_dirty(dirty_mowers, dirty_missions, True)
                    for m in dirty_mowers:
                        m.snapshot_due = now  # written at the first flush that finds the database back
                    state.new_mowers.extend(new_ids)

    def _written(self, batch: list[tuple], exc: BaseException | None) -> None:
        """The outcome of writing `batch`: counted as stored, or back in front of the buffer."""
        self._writing = []
        if exc is None:
            self.db_ok = True
            self.state.stats["stored"] += len(batch)
            return
        if self.db_ok:
            log.error("database unavailable, %d track points buffered: %s", len(batch), exc)
        self.db_ok = False
        self.rows.extendleft(reversed(batch))  # in front of what arrived meanwhile
        self._make_room(0)

    def snapshots_due(self, now: float, all_mowers: bool) -> list[MowerLive]:
        """The mowers whose telemetry snapshot is to be written now: each every mower_snapshot_s, but at its
        own phase in that period, so a large fleet's snapshots are spread over the flushes rather than all
        written in one burst (a 1000-row update holds the GIL and the connection for tens of ms)."""
        period = self.state.settings.mower_snapshot_s
        due = []
        for m in self.state.mowers.values():
            if m.snapshot_due == 0.0:
                m.snapshot_due = now + period * (zlib.crc32(m.id.encode()) / 2**32)
            if m.dirty and (all_mowers or m.snapshot_due <= now):
                m.snapshot_due = now + period
                due.append(m)
        return due

    def write(
        self,
        new_ids: list[str],
        points: list[tuple],
        mower_rows: list[dict[str, Any]],
        mission_rows: list[dict[str, Any]],
    ) -> None:
        """One flush's writes in one transaction (a worker thread's call)."""
        with self.state.sf() as db:
            if new_ids:
                _add_new_mowers(db, new_ids)
            if points:
                _insert_track_points(db, points)
            if mower_rows:
                db.connection().execute(_SNAPSHOT, mower_rows)
            for r in mission_rows:
                mission = db.get(MissionRecord, r["id"])
                if mission is not None and MissionState(mission.state) not in TERMINAL:
                    mission.progress = r["progress"]
                    mission.segment = r["segment"]
                    mission.covered_fraction = r["covered_fraction"]
            db.commit()


def _set_dirty(mowers: list[MowerLive], missions: list[ActiveMission], dirty: bool) -> None:
    for mower in mowers:
        mower.dirty = dirty
    for active in missions:
        active.dirty = dirty


def _add_new_mowers(db: Session, new_ids: list[str]) -> None:
    """Mowers heard of for the first time, unapproved, unless another process stored them already."""
    known = set(db.scalars(select(MowerRecord.id).where(MowerRecord.id.in_(new_ids))))
    for mid in new_ids:
        if mid not in known:
            known.add(mid)
            db.add(MowerRecord(id=mid, name=mid, approved=False))
            audit.record(db, "system", "mower.seen", mid, detail="unregistered mower appeared")
    db.flush()
