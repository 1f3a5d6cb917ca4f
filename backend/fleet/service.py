"""The fleet service: presence, telemetry ingest, live coverage, dispatch and commands.

It runs on the backend's event loop. Zenoh samples arrive on the link's queue; the ingest loop drains
it, keeps each mower's live state, stamps live coverage, fans messages out to the live hub, and writes
tracks to the database in batches from a worker thread. Database trouble does not lose samples: the batch
stays buffered and is written when the database is back.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import operator
import time
import uuid
import zlib
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any, cast

from sqlalchemy import Table, bindparam, func, select, update
from sqlalchemy.exc import DBAPIError, SQLAlchemyError
from sqlalchemy.orm import Session, sessionmaker

from backend import audit
from backend.config import Settings
from backend.db.models import Alert, FieldRecord, MissionRecord, MowerRecord, PlanRecord, TrackPoint
from backend.fields.frames import frame_of, local_geojson, to_local_geometry
from backend.fleet.coverage import CoverageGrid
from backend.fleet.errors import BadAnswer, Conflict, FleetError, LinkDown, NoAnswer, NotFound, Refused
from backend.fleet.hub import LiveHub, telemetry_prefix, telemetry_suffix
from backend.fleet.ingest import (
    FAST_DECODE_ERRORS,
    WireTelemetry,
    decode_telemetry_slow,
    decode_wire,
    encode_telemetry,
)
from backend.fleet.link import FleetLink, Incoming
from backend.fleet.missions import TERMINAL, TransitionError, can_transition, transition
from protocol import keys
from protocol.live import LiveAlert, LiveMessage, LiveMission, LiveMower
from protocol.messages import (
    MAX_EVENT_BYTES,
    MAX_TELEMETRY_BYTES,
    Command,
    CommandName,
    Event,
    EventKind,
    MissionOrder,
    MissionState,
    ProtocolError,
    ReplayRequest,
    Reply,
    Status,
    decode,
    encode,
    plan_hash,
)
from protocol.mission_states import ON_MOWER
from protocol.plan_format import PlanCollection
from protocol.vehicle import VehicleProfile

__all__ = ["FleetError", "FleetService", "MowerLive"]

log = logging.getLogger("mowfleet.fleet")

MAX_MISSING = 50_000
# Events and telemetry samples handled per turn of the event loop (a few ms of work at most): requests and
# WebSocket senders run between turns.
DRAIN_CHUNK = 64
TELEMETRY_CHUNK = 256
# A mower whose profile is not stored yet is asked for its status again after PROFILE_RETRY_S, then after
# twice as long each time it leaves the question unanswered, up to PROFILE_RETRY_MAX_S; a new boot starts
# over.
PROFILE_RETRY_S = 5.0
PROFILE_RETRY_MAX_S = 60.0
INGEST_PAUSE_S = 0.01
REFUSAL_LOG_EVERY_S = 10.0
MAX_UNAPPROVED_MOWERS = 5_000  # ids heard but not approved; samples from further new ids are refused
REPLAY_BATCH = 500  # sequence numbers awaited per mower for gap filling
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
        try:
            with raw.cursor() as cur, cur.copy(copy) as cp:
                cp.set_types(_TRACK_COPY_TYPES)  # each value's dumper known up front: half the cost per row
                write = cp.write_row
                for row in rows:
                    write(row)
        except conn.dialect.loaded_dbapi.Error as exc:  # the driver's own: as SQLAlchemy would raise it
            raise DBAPIError.instance(copy, None, exc, conn.dialect.loaded_dbapi.Error) from exc
        return
    rows = sorted(rows, key=_BY_MOWER)  # SQLite's index of (mower, boot, seq) grows in order: ~25 % less CPU
    mark = "?" if conn.dialect.paramstyle == "qmark" else "%s"
    sql = (
        f"INSERT INTO track_points ({', '.join(TRACK_COLUMNS)}) "
        f"VALUES ({', '.join([mark] * len(TRACK_COLUMNS))})"
    )
    conn.exec_driver_sql(sql, rows)


@dataclass
class MowerLive:
    id: str
    approved: bool = False
    alive: bool = False
    last_seen: float = 0.0  # time.time() of the newest telemetry
    telemetry_json: str | None = None  # the newest telemetry as JSON, as live clients get it
    telemetry_t: float = 0.0  # its agent time
    boot: str | None = None
    seen_max: int = -1
    contiguous: int = -1  # every seq up to here was received
    missing: set[int] = field(default_factory=set)
    last_kept: tuple[float, float, float] | None = None  # x-or-lon, y-or-lat, t of the last kept track point
    replaying: bool = False
    dirty: bool = False  # telemetry not yet written to the database
    snapshot_due: float = 0.0  # time.monotonic() when its telemetry is next written (0: not yet scheduled)
    prefix: str = ""  # its live telemetry messages up to the telemetry's JSON
    profile_boot: str | None = None  # the agent boot whose vehicle profile is stored
    profile_next: float = -math.inf  # time.monotonic() from which its status may be asked again
    profile_wait: float = PROFILE_RETRY_S  # how long after the next question the one after it may come
    profile_asking: bool = False  # a status query for its profile is on its way
    _telemetry: dict[str, Any] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.prefix = telemetry_prefix(self.id)

    @property
    def telemetry(self) -> dict[str, Any] | None:
        """The newest telemetry as a dict, parsed when first asked for (most samples never are)."""
        if self._telemetry is None and self.telemetry_json is not None:
            self._telemetry = json.loads(self.telemetry_json)
        return self._telemetry

    def set_telemetry(self, text: str, t: float) -> None:
        self.telemetry_json, self.telemetry_t, self._telemetry = text, t, None

    def online(self, now: float, stale_s: float) -> bool:
        return self.alive and (self.telemetry_json is None or now - self.last_seen <= stale_s)


@dataclass
class ActiveMission:
    id: int
    mower_id: str
    coverage: CoverageGrid
    progress: float = 0.0
    segment: int = 0
    dirty: bool = False


class FleetService:
    def __init__(self, settings: Settings, session_factory: sessionmaker[Session], hub: LiveHub) -> None:
        self.settings = settings
        self.sf = session_factory
        self.hub = hub
        self.link: FleetLink | None = None
        self.mowers: dict[str, MowerLive] = {}
        self.active: dict[int, ActiveMission] = {}
        self.rows: deque[tuple] = deque()  # track points (TRACK_COLUMNS) not yet written
        self._writing: list[tuple] = []  # the batch a flush is writing now (out of self.rows)
        self.unapproved = 0  # mowers heard of that no admin approved
        self._refusals: dict[tuple[str, str], tuple[float, int]] = {}  # last report, refusals since
        self.new_mowers: list[str] = []  # mower ids heard for the first time, not yet written
        self.stats = {"received": 0, "ingested": 0, "duplicates": 0, "invalid": 0, "replayed": 0, "stored": 0}
        self.stats["refused_unknown"] = 0
        self.stats["dropped"] = 0  # track points dropped because the buffer was full
        self.latency_ms: deque[float] = deque(maxlen=100_000)
        self._tasks: list[asyncio.Task] = []
        self._flush_lock = asyncio.Lock()
        # Status questions for vehicle profiles wait on a thread of their own, one at a time: a fleet of
        # mowers that leave them unanswered never holds the worker threads that database writes,
        # dispatches and commands wait for.
        self._profile_queries = ThreadPoolExecutor(max_workers=1, thread_name_prefix="profile-query")
        self.db_ok = True

    # -- life cycle --------------------------------------------------------------------------------------
    async def start(self) -> None:
        s = self.settings
        self._aloop = asyncio.get_running_loop()
        self._state_lock = asyncio.Lock()
        self._events: asyncio.Queue[Event] = asyncio.Queue()
        await asyncio.to_thread(self._load_state)
        self.link = await asyncio.to_thread(
            FleetLink,
            s.zenoh_mode,
            s.zenoh_listen,
            s.zenoh_connect,
            s.zenoh_user,
            s.zenoh_password,
            s.zenoh_tls(),
        )
        self._tasks = [
            asyncio.create_task(self._ingest_loop(), name="ingest"),
            asyncio.create_task(self._flush_loop(), name="flush"),
            asyncio.create_task(self._presence_loop(), name="presence"),
            asyncio.create_task(self._events_worker(), name="events"),
        ]

    async def stop(self) -> None:
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
        while self._drain():
            pass
        await self.flush(all_mowers=True)
        self._profile_queries.shutdown(wait=False, cancel_futures=True)
        if self.link is not None:
            await asyncio.to_thread(self.link.close)
            self.link = None

    def _load_state(self) -> None:
        """Mowers and unfinished missions from the database: the starting point of reconciliation."""
        with self.sf() as db:
            for m in db.scalars(select(MowerRecord)):
                last = m.last_seq
                if m.boot is not None:
                    # the snapshot may be older than the newest stored point
                    stored = db.scalar(
                        select(func.max(TrackPoint.seq)).where(
                            TrackPoint.mower_id == m.id, TrackPoint.boot == m.boot, TrackPoint.seq > last
                        )
                    )
                    last = max(last, stored if stored is not None else -1)
                self.unapproved += 0 if m.approved else 1
                self.mowers[m.id] = live = MowerLive(
                    id=m.id,
                    approved=m.approved,
                    boot=m.boot,
                    seen_max=last,
                    contiguous=last,
                )
                if m.last_telemetry is not None:
                    live.set_telemetry(json.dumps(m.last_telemetry), float(m.last_telemetry.get("t", 0.0)))
            for mission in db.scalars(select(MissionRecord).where(MissionRecord.state.in_(ON_MOWER))):
                self._activate(db, mission)

    def _activate(self, db: Session, mission: MissionRecord) -> ActiveMission:
        plan = db.get_one(PlanRecord, mission.plan_id)
        fld = db.get_one(FieldRecord, plan.field_id)
        local = to_local_geometry(fld.geometry, frame_of(fld.origin_lon, fld.origin_lat))
        grid = CoverageGrid(local, float(plan.params["cut_width_m"]))
        self._replay_coverage(db, mission.id, grid)
        am = ActiveMission(mission.id, mission.mower_id, grid, mission.progress, mission.segment)
        self.active[mission.id] = am
        return am

    def _replay_coverage(self, db: Session, mission_id: int, grid: CoverageGrid) -> None:
        rows = db.execute(
            select(TrackPoint.x, TrackPoint.y, TrackPoint.cutting)
            .where(TrackPoint.mission_id == mission_id)
            .order_by(TrackPoint.boot, TrackPoint.seq)
        )
        for x, y, cutting in rows:
            if cutting and x is not None and y is not None:
                grid.add(x, y)
            else:
                grid.lift()

    # -- ingest ------------------------------------------------------------------------------------------
    async def _ingest_loop(self) -> None:
        while True:
            full = self._drain() >= TELEMETRY_CHUNK
            # a full chunk: more is waiting, go on as soon as requests and WebSocket senders had their turn;
            # else let a batch gather (INGEST_PAUSE_S): a turn's cost, and each client's frames, are paid
            # per batch rather than per sample
            await asyncio.sleep(0 if full else INGEST_PAUSE_S)

    def _drain(self, limit: int = DRAIN_CHUNK) -> int:
        """One turn of ingest: waiting events and presence changes, then a batch of telemetry."""
        if self.link is None:
            return 0
        n = 0
        inbox = self.link.inbox
        while n < limit:
            try:
                item = inbox.get_nowait()
            except Exception:
                break
            n += 1
            try:
                self._handle(item)
            except Exception:  # one bad sample must never stop ingest
                self.stats["invalid"] += 1
                log.exception("could not handle a %s sample from %s", item.kind, item.mower_id)
        samples = self.link.take_telemetry(TELEMETRY_CHUNK)
        self._ingest_batch(samples)
        return n + len(samples)

    def _handle(self, item: Incoming) -> None:
        if item.mower_id not in self.mowers and self.unapproved >= MAX_UNAPPROVED_MOWERS:
            self.stats["refused_unknown"] += 1  # a flood of made-up ids must not grow the fleet without bound
            return
        if item.kind == "event":
            self._on_event(item)
        elif item.kind == "alive":
            m = self._mower(item.mower_id)
            m.alive = True
            self.hub.publish(LiveMower(mower_id=m.id, online=True), m.id)
            asyncio.get_running_loop().create_task(self.reconcile(m.id))
        elif item.kind == "gone":
            m = self._mower(item.mower_id)
            m.alive = False
            self.hub.publish(LiveMower(mower_id=m.id, online=False), m.id)

    def _mower(self, mower_id: str) -> MowerLive:
        m = self.mowers.get(mower_id)
        if m is None:
            m = self.mowers[mower_id] = MowerLive(id=mower_id)
            self.unapproved += 1
            self.new_mowers.append(mower_id)
        return m

    def _accept_seq(self, m: MowerLive, boot: str, seq: int) -> bool:
        """True for a sample not seen before; notes gaps to fill."""
        if m.boot != boot:
            m.boot, m.seen_max, m.contiguous, m.missing = boot, -1, -1, set()
            m.profile_next, m.profile_wait = -math.inf, PROFILE_RETRY_S  # a new boot may bring a new profile
        if seq > m.seen_max:
            if seq > m.seen_max + 1 and len(m.missing) < MAX_MISSING:
                gap = range(m.seen_max + 1, min(seq, m.seen_max + 1 + MAX_MISSING - len(m.missing)))
                m.missing.update(gap)
            m.seen_max = seq
            if not m.missing:
                m.contiguous = seq
        elif seq in m.missing:
            missing = m.missing
            missing.discard(seq)
            if seq == m.contiguous + 1:  # the oldest gap shrank: walk up to the next one (amortised O(1))
                c, top = seq, m.seen_max
                while c < top and c + 1 not in missing:
                    c += 1
                m.contiguous = c
        else:
            return False
        return True

    def _ingest_batch(self, samples: list[tuple[str, bytes]]) -> None:
        """Telemetry samples (mower id from the key, payload) in the order they came: decoded, checked,
        applied to each mower's live state, kept as track points and fanned out to live clients in one
        pass, with one hand-over to the hub and one to the track buffer for the whole batch."""
        if not samples:
            return
        stats, mowers, active = self.stats, self.mowers, self.active
        stats["received"] += len(samples)
        messages: list[tuple[str, str | None]] = []
        kept: list[tuple] = []
        latencies: list[float] = []
        now, mono = time.time(), time.monotonic()
        decode_fast = decode_wire  # msgspec, in C: every sample a real agent sends; else the slow path
        ingested = replayed = 0
        for mower_id, payload in samples:
            try:
                t = decode_fast(payload) if len(payload) <= MAX_TELEMETRY_BYTES else None
            except FAST_DECODE_ERRORS:
                t = None
            if t is None:
                try:
                    t = decode_telemetry_slow(payload)
                except ProtocolError as exc:
                    stats["invalid"] += 1
                    self._refused(Incoming("telemetry", mower_id, b"", now), str(exc))
                    continue
            try:
                if t.mower_id != mower_id:
                    stats["invalid"] += 1
                    why = f"it claims to be from {t.mower_id[:64]!r}"
                    self._refused(Incoming("telemetry", mower_id, b"", now), why)
                    continue
                m = mowers.get(mower_id)
                if m is None:
                    if self.unapproved >= MAX_UNAPPROVED_MOWERS:
                        stats["refused_unknown"] += 1  # made-up ids must not grow the fleet without bound
                        continue
                    m = self._mower(mower_id)
                seq = t.seq
                if m.boot == t.boot and seq == m.seen_max + 1 and not m.missing:
                    m.seen_max = m.contiguous = seq  # the next one, as nearly every sample is
                elif not self._accept_seq(m, t.boot, seq):
                    stats["duplicates"] += 1
                    continue
                ingested += 1
                if t.replayed:
                    replayed += 1
                if m.profile_boot != t.boot and mono >= m.profile_next and m.alive:
                    self._schedule_profile(m, mono)  # only a mower that is there is asked (as for gaps)
                text = encode_telemetry(t).decode()
                newest = m.telemetry_json is None or t.t >= m.telemetry_t or not t.replayed
                if newest:
                    m.set_telemetry(text, t.t)
                    m.last_seen = now
                m.dirty = True
                if m.missing and not m.replaying and m.alive:
                    asyncio.get_running_loop().create_task(self._fill_gaps(m.id))
                row = self._track_row(m, t)
                if row is not None:
                    kept.append(row)
                am = active.get(t.mission_id) if t.mission_id is not None else None
                if am is not None and am.mower_id == m.id and t.x is not None and t.y is not None:
                    if t.cutting:
                        am.coverage.add(t.x, t.y)
                    else:
                        am.coverage.lift()
                    if newest:
                        am.progress = t.progress
                        am.segment = t.segment or 0
                    am.dirty = True
                    messages.append((m.prefix + text + telemetry_suffix(am.coverage.fraction), m.id))
                else:
                    messages.append((m.prefix + text + "}", m.id))
                latencies.append((now - t.t) * 1000.0)
            except Exception:  # one bad sample must never stop ingest
                stats["invalid"] += 1
                log.exception("could not handle a telemetry sample from %s", mower_id)
        stats["ingested"] += ingested
        stats["replayed"] += replayed
        self.latency_ms.extend(latencies)
        if kept:
            self.rows.extend(kept)
            self._make_room(0)  # the oldest go when full, as if each had been added alone
        self.hub.publish_batch(messages)

    def _schedule_profile(self, m: MowerLive, mono: float) -> None:
        """Asks the mower's status for its vehicle profile: one question at a time, less and less often
        while it goes unanswered (a mower that never answers costs a query a minute, not one per sample)."""
        if m.profile_asking:
            return
        m.profile_asking = True
        m.profile_next = mono + m.profile_wait
        m.profile_wait = min(2 * m.profile_wait, PROFILE_RETRY_MAX_S)
        asyncio.get_running_loop().create_task(self._ask_profile(m.id))

    def _refused(self, item: Incoming, why: str) -> None:
        """Log a refused sample: the first of each mower and kind, then one line per 10 s with a count."""
        key = (item.mower_id, item.kind)
        now = time.monotonic()
        last, quiet = self._refusals.get(key, (0.0, 0))
        if now - last < REFUSAL_LOG_EVERY_S:
            self._refusals[key] = (last, quiet + 1)
            return
        if len(self._refusals) > 10_000:  # made-up ids must not grow this either
            self._refusals.clear()
        more = f" ({quiet} more refused since the last report)" if quiet else ""
        log.warning("%s from %s refused: %s%s", item.kind, item.mower_id, why, more)
        self._refusals[key] = (now, 0)

    def _track_row(self, m: MowerLive, t: WireTelemetry) -> tuple | None:
        """The sample as a track point (TRACK_COLUMNS), or None when it is too close to the last one kept."""
        s = self.settings
        x = t.x if t.x is not None else t.lon * 111_320.0 * math.cos(math.radians(t.lat))
        y = t.y if t.y is not None else t.lat * 110_540.0
        last = m.last_kept
        if (
            last is not None
            and not t.replayed
            and math.dist((x, y), last[:2]) < s.track_resolution_m
            and t.t - last[2] < s.track_max_interval_s
        ):
            return None
        m.last_kept = (x, y, t.t)
        return (
            m.id,
            t.mission_id,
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

    def _keep_track_point(self, m: MowerLive, t: WireTelemetry) -> None:
        row = self._track_row(m, t)
        if row is not None:
            self._make_room(1)
            self.rows.append(row)

    def _on_event(self, item: Incoming) -> None:
        try:
            ev = decode(Event, item.payload, MAX_EVENT_BYTES)
        except ProtocolError as exc:
            self.stats["invalid"] += 1
            self._refused(item, str(exc))
            return
        if ev.mower_id != item.mower_id:
            self.stats["invalid"] += 1
            self._refused(item, f"it claims to be from {ev.mower_id[:64]!r}")
            return
        self._events.put_nowait(ev)

    async def _events_worker(self) -> None:
        """Events are applied one at a time, in order, and never in the middle of a dispatch or command."""
        while True:
            ev = await self._events.get()
            try:
                async with self._state_lock:
                    await asyncio.to_thread(self._apply_event, ev)
            except Exception:
                log.exception("applying event %s from %s failed", ev.code, ev.mower_id)

    def _apply_event(self, ev: Event) -> None:
        with self.sf() as db:
            if ev.kind == EventKind.alert:
                alert = Alert(
                    mower_id=ev.mower_id, mission_id=ev.mission_id, code=ev.code, message=ev.message
                )
                db.add(alert)
                db.commit()
                self._publish_threadsafe(
                    LiveAlert(
                        id=alert.id,
                        mower_id=ev.mower_id,
                        mission_id=ev.mission_id,
                        code=ev.code,
                        message=ev.message,
                        at=alert.at.isoformat(),
                    ),
                    ev.mower_id,
                )
            if ev.mission_id is not None and ev.mission_state is not None:
                mission = db.get(MissionRecord, ev.mission_id)
                if mission is None or mission.mower_id != ev.mower_id:
                    return
                target = MissionState(ev.mission_state)
                by = f"mower:{ev.mower_id}"
                if mission.state == MissionState.pending.value and target in (
                    MissionState.running,
                    MissionState.paused,
                    MissionState.completed,
                ):
                    # the mower has it, so it was dispatched (its acknowledgement was lost on the way)
                    transition(
                        db, mission, MissionState.dispatched, by, "the mower reports it has the mission"
                    )
                if can_transition(MissionState(mission.state), target):
                    transition(db, mission, target, by, ev.message)
                    if ev.progress is not None:
                        mission.progress = ev.progress
                    self._finish_if_terminal(mission)
                    db.commit()
                    self._publish_mission(mission)

    def _publish_threadsafe(self, msg: LiveMessage, mower_id: str | None) -> None:
        """Hands a hub message to the event loop (callers may run on worker threads)."""
        self._aloop.call_soon_threadsafe(self.hub.publish, msg, mower_id)

    def _publish_mission(self, mission: MissionRecord) -> None:
        am = self.active.get(mission.id)
        msg = LiveMission(
            mission_id=mission.id,
            mower_id=mission.mower_id,
            state=MissionState(mission.state),
            reason=mission.reason,
            progress=mission.progress,
            covered_fraction=am.coverage.fraction if am else mission.covered_fraction,
        )
        self._publish_threadsafe(msg, mission.mower_id)

    def _finish_if_terminal(self, mission: MissionRecord) -> None:
        if MissionState(mission.state) in TERMINAL:
            am = self.active.pop(mission.id, None)
            if am is not None:
                mission.covered_fraction = am.coverage.fraction
                if mission.state == MissionState.completed.value:
                    mission.progress = 1.0

    async def _fill_gaps(self, mower_id: str) -> None:
        """Asks the agent for the telemetry it kept that never arrived (a link or backend outage).

        Ranges of at most REPLAY_BATCH samples, oldest first. What the agent answers it no longer has (its
        ring is bounded) stops being awaited; no answer at all leaves the gap for the next attempt.
        """
        m = self.mowers[mower_id]
        if m.replaying or not m.missing or self.link is None:
            return
        m.replaying = True
        try:
            while m.missing:
                first = min(m.missing)
                last = min(max(m.missing), first + REPLAY_BATCH - 1)
                req = ReplayRequest(boot=m.boot or "", first_seq=first, last_seq=last)
                replies = await asyncio.to_thread(
                    self.link.query, keys.replay(mower_id), encode(req), self.settings.command_timeout_s * 2
                )
                if not replies:
                    return
                for payload in replies:
                    self._ingest_batch([(mower_id, line) for line in payload.splitlines() if line])
                gone = [s for s in range(first, last + 1) if s in m.missing]
                if gone:
                    log.warning(
                        "mower %s no longer has %d samples (%d..%d)", mower_id, len(gone), first, last
                    )
                    m.missing.difference_update(gone)
                m.contiguous = (min(m.missing) - 1) if m.missing else m.seen_max
        except Exception:
            log.exception("gap filling for %s failed", mower_id)
        finally:
            m.replaying = False

    # -- database ----------------------------------------------------------------------------------------
    async def _flush_loop(self) -> None:
        while True:
            await asyncio.sleep(self.settings.ingest_flush_s)
            try:
                await self.flush()
            except Exception:
                log.exception("flushing telemetry to the database failed; it stays buffered")

    async def flush(self, all_mowers: bool = False) -> None:
        """Writes buffered track points, mission progress and (every mower_snapshot_s) mower snapshots."""
        async with self._flush_lock:
            new_ids, self.new_mowers = self.new_mowers, []
            now = time.monotonic()
            dirty_mowers = self._snapshots_due(now, all_mowers)
            dirty_missions = [a for a in self.active.values() if a.dirty]
            if not (self.rows or new_ids or dirty_mowers or dirty_missions):
                return
            for mower in dirty_mowers:
                mower.dirty = False
            for active in dirty_missions:
                active.dirty = False
            mower_rows = [
                {
                    "b_id": m.id,
                    "b_telemetry": m.telemetry,
                    "b_boot": m.boot,
                    "b_seq": m.contiguous,
                    "b_seen": datetime.fromtimestamp(m.last_seen, UTC) if m.last_seen else None,
                }
                for m in dirty_mowers
            ]
            mission_rows = [
                {
                    "id": a.id,
                    "progress": a.progress,
                    "segment": a.segment,
                    "covered_fraction": a.coverage.fraction,
                }
                for a in dirty_missions
            ]
            # the batch leaves the buffer while it is written: what the buffer drops meanwhile (when
            # full) is never a row of this batch, and what arrives meanwhile is never counted as stored
            batch, self.rows = list(self.rows), deque()
            self._writing = batch
            write = asyncio.ensure_future(
                asyncio.to_thread(self._write, new_ids, batch, mower_rows, mission_rows)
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
                    for mower in dirty_mowers:
                        mower.dirty = True
                    for active in dirty_missions:
                        active.dirty = True
                    for m in dirty_mowers:
                        m.snapshot_due = now  # written at the first flush that finds the database back
                    self.new_mowers.extend(new_ids)

    def _written(self, batch: list[tuple], exc: BaseException | None) -> None:
        """The outcome of writing `batch`: counted as stored, or back in front of the buffer."""
        self._writing = []
        if exc is None:
            self.db_ok = True
            self.stats["stored"] += len(batch)
            return
        if self.db_ok:
            log.error("database unavailable, %d track points buffered: %s", len(batch), exc)
        self.db_ok = False
        self.rows.extendleft(reversed(batch))  # in front of what arrived meanwhile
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
        self.stats["dropped"] += over
        log.error("track buffer full: the oldest %d buffered points were dropped", over)

    def _snapshots_due(self, now: float, all_mowers: bool) -> list[MowerLive]:
        """The mowers whose telemetry snapshot is to be written now: each every mower_snapshot_s, but at its
        own phase in that period, so a large fleet's snapshots are spread over the flushes rather than all
        written in one burst (a 1000-row update holds the GIL and the connection for tens of ms)."""
        period = self.settings.mower_snapshot_s
        due = []
        for m in self.mowers.values():
            if m.snapshot_due == 0.0:
                m.snapshot_due = now + period * (zlib.crc32(m.id.encode()) / 2**32)
            if m.dirty and (all_mowers or m.snapshot_due <= now):
                m.snapshot_due = now + period
                due.append(m)
        return due

    def _write(self, new_ids, points, mower_rows, mission_rows) -> None:
        with self.sf() as db:
            known = (
                set(db.scalars(select(MowerRecord.id).where(MowerRecord.id.in_(new_ids))))
                if new_ids
                else set()
            )
            for mid in new_ids:
                if mid not in known:
                    known.add(mid)
                    db.add(MowerRecord(id=mid, name=mid, approved=False))
                    audit.record(db, "system", "mower.seen", mid, detail="unregistered mower appeared")
            if new_ids:
                db.flush()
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

    # -- presence ----------------------------------------------------------------------------------------
    async def _presence_loop(self) -> None:
        online: dict[str, bool] = {}
        while True:
            await asyncio.sleep(1.0)
            now = time.time()
            for m in list(self.mowers.values()):
                state = m.online(now, self.settings.mower_stale_s)
                if online.get(m.id) != state:
                    online[m.id] = state
                    self.hub.publish(LiveMower(mower_id=m.id, online=state), m.id)

    def is_online(self, mower_id: str) -> bool:
        m = self.mowers.get(mower_id)
        return m is not None and m.online(time.time(), self.settings.mower_stale_s)

    def set_approved(self, mower_id: str, approved: bool) -> None:
        m = self._mower(mower_id)
        self.unapproved += int(m.approved) - int(approved)
        m.approved = approved

    # -- reconciliation ----------------------------------------------------------------------------------
    async def reconcile(self, mower_id: str) -> None:
        """Brings missions in line with what the agent says it is doing (after a restart of either side)."""
        if self.link is None:
            return
        try:
            replies = await asyncio.to_thread(
                self.link.query, keys.status(mower_id), b"{}", self.settings.command_timeout_s
            )
        except Exception:
            log.exception("status query to %s failed", mower_id)
            return
        if not replies:
            return
        try:
            st = decode(Status, replies[0], MAX_EVENT_BYTES)
        except ProtocolError as exc:
            log.warning("status from %s refused: %s", mower_id, exc)
            return
        async with self._state_lock:
            await asyncio.to_thread(self._apply_status, mower_id, st)
        m = self.mowers.get(mower_id)
        if m is not None and m.boot == st.boot and st.last_telemetry_seq > m.seen_max:
            m.missing.update(
                range(m.seen_max + 1, min(st.last_telemetry_seq + 1, m.seen_max + 1 + MAX_MISSING))
            )
            m.seen_max = st.last_telemetry_seq
            await self._fill_gaps(mower_id)

    async def _ask_profile(self, mower_id: str) -> None:
        """The mower's vehicle profile, from its status (retried with later telemetry if unanswered)."""
        try:
            await self._query_profile(mower_id)
        finally:
            m = self.mowers.get(mower_id)
            if m is not None:
                m.profile_asking = False

    async def _query_profile(self, mower_id: str) -> None:
        if self.link is None:
            return
        try:
            replies = await asyncio.get_running_loop().run_in_executor(
                self._profile_queries,
                self.link.query,
                keys.status(mower_id),
                b"{}",
                self.settings.command_timeout_s,
            )
            st = decode(Status, replies[0], MAX_EVENT_BYTES) if replies else None
        except ProtocolError as exc:
            log.warning("status from %s refused: %s", mower_id, exc)
            return
        except Exception:
            log.exception("status query to %s failed", mower_id)
            return
        if st is not None and st.vehicle is not None:
            await asyncio.to_thread(self._store_vehicle, mower_id, st)

    def _store_vehicle(self, mower_id: str, st: Status) -> None:
        if st.vehicle is None:
            return
        with self.sf() as db:
            record = db.get(MowerRecord, mower_id)
            announced = st.vehicle.api()
            if record is not None and record.vehicle != announced:
                record.vehicle = announced
                db.commit()
            if record is not None and mower_id in self.mowers:
                self.mowers[mower_id].profile_boot = st.boot

    def _apply_status(self, mower_id: str, st: Status) -> None:
        self._store_vehicle(mower_id, st)
        with self.sf() as db:
            open_missions = db.scalars(
                select(MissionRecord).where(
                    MissionRecord.mower_id == mower_id,
                    MissionRecord.state.in_(ON_MOWER),
                )
            ).all()
            for mission in open_missions:
                if st.mission_id == mission.id and st.mission_state is not None:
                    target = MissionState(st.mission_state)
                    if target != MissionState(mission.state) and can_transition(
                        MissionState(mission.state), target
                    ):
                        transition(
                            db, mission, target, "reconcile", f"mower {mower_id} reports {target.value}"
                        )
                        mission.progress = st.progress
                elif st.mission_id != mission.id:
                    transition(
                        db,
                        mission,
                        MissionState.failed,
                        "reconcile",
                        f"mower {mower_id} no longer has this mission (it reports "
                        f"{'mission ' + str(st.mission_id) if st.mission_id else 'none'})",
                    )
                self._finish_if_terminal(mission)
                db.commit()
                self._publish_mission(mission)

    # -- dispatch and commands ---------------------------------------------------------------------------
    def _order(self, db: Session, mission: MissionRecord, start_segment: int = 0) -> MissionOrder:
        plan = db.get_one(PlanRecord, mission.plan_id)
        fld = db.get_one(FieldRecord, plan.field_id)
        frame = frame_of(fld.origin_lon, fld.origin_lat)
        local = to_local_geometry(fld.geometry, frame)
        return MissionOrder(
            mission_id=mission.id,
            origin=(fld.origin_lon, fld.origin_lat),
            field=local_geojson(local),
            # the stored plan was written from a PlanCollection (plan_records); MissionOrder validates it
            plan=cast(PlanCollection, plan.geojson_local),
            cut_width_m=float(plan.params["cut_width_m"]),
            min_turn_radius_m=float(plan.params["min_turn_radius_m"]),
            speed_mps=float(plan.params.get("speed_mps", 1.5)),
            start_segment=start_segment,
            plan_hash=plan_hash(plan.geojson_local),
            vehicle=self._checked_vehicle(db, mission, plan),
        )

    @staticmethod
    def _checked_vehicle(db: Session, mission: MissionRecord, plan: PlanRecord) -> VehicleProfile | None:
        """The vehicle the plan was checked for: the mower's announced one (a mission is created only
        when its body fits the plan), else the one the plan was made for."""
        mower = db.get(MowerRecord, mission.mower_id)
        made = mower.vehicle if mower is not None and mower.vehicle else plan.params.get("vehicle")
        return VehicleProfile.model_validate(made) if made else None

    def _require_ready(self, mower_id: str) -> None:
        m = self.mowers.get(mower_id)
        if m is None or not m.approved:
            raise Conflict(f"mower {mower_id} is not approved; an admin must approve it first")
        if not self.is_online(mower_id):
            raise Conflict(f"mower {mower_id} is offline")
        if self.link is None:
            raise LinkDown("the fleet link is not running")

    async def dispatch(self, mission_id: int, user: str) -> None:
        def prepare():
            with self.sf() as db:
                mission = db.get(MissionRecord, mission_id)
                if mission is None:
                    raise NotFound(f"no mission with id {mission_id}")
                if mission.state != MissionState.pending.value:
                    raise Conflict(
                        f"mission {mission_id} is {mission.state}; only a pending one is dispatched"
                    )
                return mission.mower_id, encode(self._order(db, mission))

        async with self._state_lock:
            await self._dispatch_locked(mission_id, user, prepare)

    async def _dispatch_locked(self, mission_id: int, user: str, prepare) -> None:
        mower_id, payload = await asyncio.to_thread(prepare)
        self._require_ready(mower_id)
        s = self.settings
        reply: Reply | None = None
        for _attempt in range(s.dispatch_attempts):
            answers = await asyncio.to_thread(
                self._running_link().query, keys.mission(mower_id), payload, s.dispatch_timeout_s
            )
            if answers:
                try:
                    reply = decode(Reply, answers[0], MAX_EVENT_BYTES)
                except ProtocolError as exc:
                    reply = Reply(accepted=False, reason=f"unreadable reply ({exc})")
                break
        if reply is None:
            reason = (
                f"mower {mower_id} did not acknowledge the mission after {s.dispatch_attempts} attempts "
                f"({s.dispatch_attempts * s.dispatch_timeout_s:g} s)"
            )
        elif not reply.accepted:
            reason = f"rejected by mower {mower_id}: {reply.reason}"
        else:
            reason = ""

        def record():
            with self.sf() as db:
                mission = db.get(MissionRecord, mission_id)
                target = MissionState.dispatched if not reason else MissionState.failed
                transition(db, mission, target, user, reason or "accepted by the mower")
                audit.record(
                    db,
                    user,
                    "mission.dispatch",
                    f"mission {mission_id}",
                    "ok" if not reason else "failed",
                    reason,
                )
                if not reason:
                    self._activate(db, mission)
                db.commit()
                self._publish_mission(mission)

        await asyncio.to_thread(record)
        if reply is None:
            raise NoAnswer(reason)
        if reason:
            raise Refused(reason)

    async def command(
        self, mower_id: str, name: CommandName, user: str, mission_id: int | None = None, **params: Any
    ) -> Reply:
        """Sends a command and waits for the agent's acknowledgement (audited either way)."""
        m = self.mowers.get(mower_id)
        if m is None:
            raise NotFound(f"no mower {mower_id}")
        if not m.approved:
            raise Conflict(f"mower {mower_id} is not approved")
        if not self.is_online(mower_id):
            await asyncio.to_thread(
                self._audit, user, f"command.{name.value}", mower_id, "refused", "offline"
            )
            raise Conflict(f"mower {mower_id} is offline; the command was not sent")
        cmd = Command(
            command=name, command_id=uuid.uuid4().hex, issued_by=user, mission_id=mission_id, **params
        )
        answers = await asyncio.to_thread(
            self._running_link().query, keys.cmd(mower_id), encode(cmd), self.settings.command_timeout_s
        )
        if not answers:
            await asyncio.to_thread(self._audit, user, f"command.{name.value}", mower_id, "timeout", "")
            raise NoAnswer(f"mower {mower_id} did not acknowledge {name.value} in time")
        try:
            reply = decode(Reply, answers[0], 16 * 1024 * 1024)
        except ProtocolError as exc:
            raise BadAnswer(f"mower {mower_id} answered unreadably: {exc}") from exc
        await asyncio.to_thread(
            self._audit,
            user,
            f"command.{name.value}",
            mower_id,
            "accepted" if reply.accepted else "rejected",
            reply.reason,
        )
        return reply

    def _audit(self, user: str, action: str, target: str, result: str, detail: str) -> None:
        with self.sf() as db:
            audit.record(db, user, action, target, result, detail)
            db.commit()

    async def mission_command(self, mission_id: int, name: CommandName, user: str) -> None:
        targets = {
            CommandName.pause: MissionState.paused,
            CommandName.resume: MissionState.running,
            CommandName.abort: MissionState.aborted,
        }

        def load():
            with self.sf() as db:
                mission = db.get(MissionRecord, mission_id)
                if mission is None:
                    raise NotFound(f"no mission with id {mission_id}")
                target = targets[name]
                # resuming a running mission clears what halted the mower (a lost link, leaving the field)
                halted_running = name == CommandName.resume and mission.state == MissionState.running.value
                if not halted_running and not can_transition(MissionState(mission.state), target):
                    raise Conflict(f"mission {mission_id} is {mission.state}; it cannot {name.value}")
                return mission.mower_id, mission.state

        async with self._state_lock:
            await self._mission_command_locked(mission_id, name, user, load, targets)

    async def _mission_command_locked(self, mission_id, name, user, load, targets) -> None:
        mower_id, state = await asyncio.to_thread(load)
        if name == CommandName.abort and state == MissionState.pending.value:
            await asyncio.to_thread(
                self._set_state, mission_id, MissionState.aborted, user, "aborted before dispatch"
            )
            return
        reply = await self.command(mower_id, name, user, mission_id=mission_id)
        if not reply.accepted:
            raise Refused(f"mower {mower_id} refused to {name.value}: {reply.reason}")
        await asyncio.to_thread(self._set_state, mission_id, targets[name], user, f"{name.value} by {user}")

    def _set_state(self, mission_id: int, target: MissionState, user: str, reason: str) -> None:
        with self.sf() as db:
            mission = db.get_one(MissionRecord, mission_id)
            try:
                transition(db, mission, target, user, reason)
            except TransitionError:
                return  # the agent's own event got there first
            self._finish_if_terminal(mission)
            audit.record(db, user, f"mission.{target.value}", f"mission {mission_id}")
            db.commit()
            self._publish_mission(mission)

    def _running_link(self) -> FleetLink:
        """The Zenoh link, open between start() and stop() (dispatch and commands run only then)."""
        assert self.link is not None, "the fleet service is not started"
        return self.link

    def live_coverage(self, mission_id: int) -> float | None:
        am = self.active.get(mission_id)
        return am.coverage.fraction if am else None

    def telemetry_of(self, mower_id: str) -> dict[str, Any] | None:
        m = self.mowers.get(mower_id)
        return m.telemetry if m else None
