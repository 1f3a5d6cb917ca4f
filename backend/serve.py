"""`mowfleet serve`: the backend process (API, UI)."""

from __future__ import annotations

import faulthandler
import signal

import uvicorn

from backend.config import get_settings


def serve(
    host: str | None = None,
    port: int | None = None,
    sim_mowers: int | None = None,
    sim_time_scale: float | None = None,
) -> int:
    settings = get_settings()
    updates = {
        k: v
        for k, v in {
            "host": host,
            "port": port,
            "sim_mowers": sim_mowers,
            "sim_time_scale": sim_time_scale,
        }.items()
        if v is not None
    }
    settings = settings.model_copy(update=updates)
    from backend.app import create_app

    app = create_app(settings)
    faulthandler.enable()  # a crash in native code still leaves its Python stack in the log
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # `kill -USR1 PID`: all stacks to stderr
    uvicorn.run(app, host=settings.host, port=settings.port, log_level="info")
    return 0
