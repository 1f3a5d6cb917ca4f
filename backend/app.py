"""The FastAPI application factory."""

from __future__ import annotations

import asyncio
import gc
import logging
import secrets
import sys
from contextlib import asynccontextmanager

import anyio.to_thread
from fastapi import APIRouter, FastAPI, HTTPException
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy import select, text
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session, sessionmaker

from backend import audit
from backend.api.body_limit import BodySizeLimit
from backend.api.errors import install_error_handlers
from backend.api.live_auth import LiveGuard
from backend.api.routes import (
    alerts,
    auth,
    fields,
    fleet,
    fleet_plans,
    live,
    missions,
    mowers,
    plans,
    schedules,
    users,
    vehicle_profiles,
    video,
)
from backend.api.routes import audit as audit_routes
from backend.api.token_cache import TokenCache
from backend.auth import LoginRateLimiter, Role, configure_hashing, hash_password, load_or_create_secret
from backend.config import Settings, get_settings
from backend.db.migrate import take_schema_lock, upgrade
from backend.db.models import User
from backend.db.session import POOL_CONNECTIONS, is_memory_sqlite, make_engine, make_session_factory
from backend.fleet.fleet_starts import delayed_starts_loop
from backend.fleet.hub import LiveHub
from backend.fleet.scheduler import Scheduler
from backend.fleet.service import FleetService
from backend.sim_fleet import SimFleet, register, sim_ids

log = logging.getLogger("mowfleet")

API_PREFIX = "/api/v1"

PLACEHOLDER = """<!doctype html><html><head><meta charset="utf-8"><title>mowfleet</title></head>
<body><h1>mowfleet</h1><p>The map UI is not built yet: run <code>make run</code> (it builds frontend/).
The API is at <a href="/docs">/docs</a>.</p></body></html>"""


def ensure_first_admin(db: Session, settings: Settings) -> str | None:
    """Creates user `admin` when no admin exists; returns the generated password if one was made. Replicas
    starting together take turns (the schema lock), so the second finds the first's admin."""
    take_schema_lock(db.connection())
    if db.scalar(select(User).where(User.role == Role.admin.value)) is not None:
        return None
    password = settings.admin_password or secrets.token_urlsafe(12)
    db.add(User(username="admin", password_hash=hash_password(password), role=Role.admin.value))
    audit.record(db, "system", "user.create", "admin", detail="first admin")
    db.commit()
    return None if settings.admin_password else password


FLEET_POOL = {"pool_size": 3, "max_overflow": 3}
HEALTH_WAIT_S = 2.0


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()
    configure_hashing(settings.argon2_time_cost, settings.argon2_memory_kib)
    url = settings.resolved_database_url()
    engine = make_engine(url)
    session_factory = make_session_factory(engine)
    # The fleet service writes through its own few connections, so a crowd of API requests never makes
    # ingest wait for the pool (an in-memory SQLite database has only the one engine).
    fleet_engine = engine if is_memory_sqlite(url) else make_engine(url, FLEET_POOL)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        # Sync endpoints run on this many worker threads. A few are enough for the work (a request costs a
        # few ms of CPU); many runnable threads only queue for the GIL behind each other and the event loop.
        anyio.to_thread.current_default_thread_limiter().total_tokens = settings.api_threads
        upgrade(engine=engine)
        with session_factory() as db:
            generated = ensure_first_admin(db, settings)
        if generated:
            print(f"mowfleet: created user 'admin' with password: {generated}", file=sys.stderr, flush=True)
        scheduler, sims = await _start_fleet(app, settings, session_factory, fleet_engine)
        if app.state.freeze_gc:
            # What start-up made lives as long as the process: out of the collector's sight, a full
            # collection no longer walks it (one took ~50 ms every few seconds under a fleet's telemetry).
            gc.collect()
            gc.freeze()
        try:
            yield
        finally:
            await _stop_fleet(app, scheduler, sims)
            engine.dispose()
            fleet_engine.dispose()

    app = FastAPI(
        title="mowfleet",
        version="0.1.0",
        description="Plans, dispatches and watches the work of large autonomous GPS-RTK mowers.",
        lifespan=lifespan,
        # FastAPI's OpenTelemetry instrumentation runs only while a tracer, meter or logger provider is
        # configured, but it takes the logs API's placeholder (moved in opentelemetry-api 1.46) for a
        # configured one, and so wrapped every request in it for nothing. Tracing and metrics still turn
        # on as soon as a provider is set up.
        telemetry={"logs": False},
    )
    _init_state(app, settings, engine, session_factory)
    install_error_handlers(app)
    _add_middleware(app, settings)
    for router in _api_routers(app, settings, engine):
        # each straight into the app: a router in a router is one more level that every request's
        # route lookup walks through
        app.include_router(router, prefix=API_PREFIX)
    _mount_ui(app, settings)
    return app


async def _start_fleet(
    app: FastAPI, settings: Settings, session_factory: sessionmaker[Session], fleet_engine: Engine
) -> tuple[Scheduler | None, SimFleet | None]:
    """With the fleet link on: the fleet service (``app.state.fleet``), the scheduler and any simulated
    mowers, registered and approved. Returns the scheduler and the simulated fleet to stop."""
    if not settings.fleet_link:
        return None, None
    fleet = FleetService(settings, make_session_factory(fleet_engine), LiveHub())
    await fleet.start()
    app.state.fleet = fleet
    scheduler = Scheduler(make_session_factory(fleet_engine), fleet, check_s=settings.schedule_check_s)
    scheduler.start()
    fleet.spawn(delayed_starts_loop(make_session_factory(fleet_engine), fleet))
    sims = None
    if settings.sim_mowers:
        ids = sim_ids(settings.sim_mowers)
        await asyncio.to_thread(register, session_factory, ids)
        for mid in ids:
            fleet.set_approved(mid, True)
        sims = SimFleet(settings)
        sims.start()
    return scheduler, sims


async def _stop_fleet(app: FastAPI, scheduler: Scheduler | None, sims: SimFleet | None) -> None:
    """Stops the live guard, then what :func:`_start_fleet` started."""
    await app.state.live_guard.stop()
    if scheduler is not None:
        await scheduler.stop()
    if sims is not None:
        await asyncio.to_thread(sims.stop)
    if app.state.fleet is not None:
        await app.state.fleet.stop()
        app.state.fleet = None


def _init_state(
    app: FastAPI, settings: Settings, engine: Engine, session_factory: sessionmaker[Session]
) -> None:
    """What the routes find on ``app.state``: settings, database sessions, secrets, caches and guards."""
    app.state.settings = settings
    app.state.engine = engine
    app.state.session_factory = session_factory
    # A read needs no transaction (backend/api/deps.py). SQLite's driver opens none for a SELECT anyway,
    # and there AUTOCOMMIT would cost each read a PRAGMA to set the connection back when it is returned.
    if engine.dialect.name == "sqlite":
        app.state.read_session_factory = session_factory
    else:
        reads = engine.execution_options(isolation_level="AUTOCOMMIT")
        app.state.read_session_factory = make_session_factory(reads)
    app.state.db_slots = asyncio.Semaphore(min(POOL_CONNECTIONS, settings.api_threads + 2))
    app.state.secret_key = load_or_create_secret(settings.secret_key, settings.data_dir)
    app.state.token_cache = TokenCache()
    app.state.live_guard = LiveGuard(session_factory, app.state.db_slots)
    app.state.freeze_gc = False  # the server process sets it; a test process must not freeze its heap
    app.state.login_limiter = LoginRateLimiter(settings.login_attempts_per_minute)
    app.state.fleet = None


def _add_middleware(app: FastAPI, settings: Settings) -> None:
    """CORS for the configured origins, and the request body size limit."""
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "PUT", "DELETE"],
            allow_headers=["Authorization", "Content-Type"],
        )
    app.add_middleware(BodySizeLimit, max_bytes=settings.max_body_bytes)


def _api_routers(app: FastAPI, settings: Settings, engine: Engine) -> list[APIRouter]:
    """The routers of every route under :data:`API_PREFIX`, the health check and the UI's configuration
    last."""
    routers = [
        module.router
        for module in (
            auth,
            users,
            audit_routes,
            fields,
            plans,
            vehicle_profiles,
            mowers,
            missions,
            schedules,
            alerts,
            fleet,
            fleet_plans,
            live,
            video,
        )
    ]
    api = APIRouter()

    def ping() -> None:
        with engine.connect() as conn:
            conn.execute(text("SELECT 1"))

    @api.get("/health", tags=["health"])
    async def health() -> dict:
        """200 when the database answers. Waits for a free connection like any request, but at most
        HEALTH_WAIT_S: a busy server says so (503) rather than queueing its health checks."""
        try:
            await asyncio.wait_for(app.state.db_slots.acquire(), HEALTH_WAIT_S)
        except TimeoutError:
            raise HTTPException(
                503, "database busy: no connection came free in time", headers={"Retry-After": "5"}
            ) from None
        try:
            await anyio.to_thread.run_sync(ping)
        finally:
            app.state.db_slots.release()
        return {"status": "ok", "database": "ok"}

    @api.get("/ui-config", tags=["health"])
    def ui_config() -> dict:
        """What the map UI needs to know about this deployment (no secrets)."""
        return {"tile_url": settings.tile_url, "version": app.version}

    return [*routers, api]


def _mount_ui(app: FastAPI, settings: Settings) -> None:
    """The built UI at ``/``, or a placeholder page saying how to build it."""
    index = settings.static_dir / "index.html"
    if index.exists():
        app.mount("/", StaticFiles(directory=settings.static_dir, html=True), name="ui")
    else:

        @app.get("/", response_class=HTMLResponse, include_in_schema=False)
        def placeholder() -> str:
            return PLACEHOLDER
