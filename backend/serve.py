"""`mowfleet serve`: the backend process (API, UI)."""

from __future__ import annotations

import faulthandler
import signal
import sys

import uvicorn

from backend.config import get_settings
from backend.log_redaction import uvicorn_log_config
from backend.secret_policy import problems
from backend.ws_protocol import LiveSocketProtocol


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
    from backend.fleet.replica import replica_problems

    if wrong := problems(settings) + replica_problems(settings):
        print(f"mowfleet serve: {wrong[0]}", file=sys.stderr)
        return 2
    from backend.app import create_app

    app = create_app(settings)
    app.state.freeze_gc = True
    # The event loop (ingest, WebSocket) and the request threads share one GIL. A thread back from the
    # database waits for it until the holder's switch interval ends; at the default 5 ms a request that
    # makes a few round trips queues behind ingest each time. With 1 ms the API's p99 under a thousand
    # mowers of telemetry on PostgreSQL went from 77 to 55 ms (bench/bench_fleet_ingest.py).
    sys.setswitchinterval(0.001)
    faulthandler.enable()  # a crash in native code still leaves its Python stack in the log
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # `kill -USR1 PID`: all stacks to stderr
    # An idle keep-alive connection is closed after 30 s, not uvicorn's 5 s: a client that keeps its idle
    # connections 5 s (httpx's default) would otherwise race the close and see the connection reset
    uvicorn.run(
        app,
        host=settings.host,
        port=settings.port,
        log_level="info",
        log_config=uvicorn_log_config(),
        timeout_keep_alive=30,
        # a client's address (the login limiter's key, the audit log's "from") is the connection's own unless
        # it comes from a configured reverse proxy; uvicorn's default would believe anyone on 127.0.0.1
        proxy_headers=bool(settings.forwarded_allow_ips),
        forwarded_allow_ips=settings.forwarded_allow_ips or None,
        ws=LiveSocketProtocol,  # live telemetry compressed at a third of the CPU (backend/ws_protocol.py)
    )
    return 0
