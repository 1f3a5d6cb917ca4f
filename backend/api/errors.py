"""Errors an endpoint raises on purpose, and the handlers that turn every error into a clear 4xx or 5xx.

The domain's errors carry no HTTP status: the one place that says which status each kind is answered with
is here (docs/ARCHITECTURE.md).
"""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import DBAPIError, OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend.fleet.errors import (
    BadAnswer,
    ChangingHands,
    Conflict,
    FleetError,
    LinkDown,
    NoAnswer,
    NotFound,
    Refused,
)


def _loc(loc) -> str:
    parts = [str(p) for p in loc if p not in ("body",)]
    return ".".join(parts) or "body"


def _validation_message(exc: RequestValidationError) -> str:
    msgs = []
    for err in exc.errors()[:5]:
        msg = err.get("msg", "invalid")
        if err.get("type") == "json_invalid":
            ctx = err.get("ctx", {}) or {}
            msgs.append(f"request body is not valid JSON ({ctx.get('error', 'parse error')})")
        else:
            msgs.append(f"{_loc(err.get('loc', ()))}: {msg}")
    return "; ".join(msgs) or "invalid request"


# the status each kind of fleet error is answered with (a kind not listed: its nearest listed base class)
FLEET_STATUS: dict[type[FleetError], int] = {
    NotFound: 404,
    Conflict: 409,
    Refused: 409,
    BadAnswer: 502,
    LinkDown: 503,
    ChangingHands: 503,
    NoAnswer: 504,
    FleetError: 409,
}


def fleet_status(exc: FleetError) -> int:
    return next(FLEET_STATUS[cls] for cls in type(exc).__mro__ if cls in FLEET_STATUS)


DB_DOWN = "database unavailable; try again shortly"


def _unavailable(detail: str) -> JSONResponse:
    return JSONResponse(status_code=503, content={"detail": detail}, headers={"Retry-After": "5"})


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _validation(_req: Request, exc: RequestValidationError) -> JSONResponse:
        errors = [
            {"loc": [str(p) for p in e.get("loc", ())], "msg": str(e.get("msg")), "type": str(e.get("type"))}
            for e in exc.errors()[:20]
        ]
        return JSONResponse(status_code=422, content={"detail": _validation_message(exc), "errors": errors})

    @app.exception_handler(FleetError)
    async def _fleet(_req: Request, exc: FleetError) -> JSONResponse:
        return JSONResponse(status_code=fleet_status(exc), content={"detail": exc.message})

    @app.exception_handler(OperationalError)
    async def _db_down(_req: Request, exc: OperationalError) -> JSONResponse:
        return _unavailable(DB_DOWN)

    @app.exception_handler(PoolTimeout)
    async def _db_busy(_req: Request, exc: PoolTimeout) -> JSONResponse:
        return _unavailable("database busy: no connection came free in time; try again shortly")

    @app.exception_handler(DBAPIError)
    async def _db_error(_req: Request, exc: DBAPIError) -> JSONResponse:
        if exc.connection_invalidated:
            return _unavailable(DB_DOWN)
        return JSONResponse(status_code=400, content={"detail": "the database refused this request's values"})

    @app.exception_handler(StarletteHTTPException)
    async def _http(_req: Request, exc: StarletteHTTPException) -> JSONResponse:
        return JSONResponse(status_code=exc.status_code, content={"detail": exc.detail}, headers=exc.headers)
