"""What one REST request costs the backend in CPU: through `mowfleet serve` (uvicorn, HTTP over TCP on
127.0.0.1) and in-process (the same app called through httpx's ASGI transport), measured in turns.

    .venv/bin/python bench/bench_rest_cost.py [--rounds 5] [--requests 100] [--database URL]

Both run the fleet service (its Zenoh session), as `mowfleet serve` does. For each path of the ingest
benchmark's REST clients, one client sends requests one after another; the server's CPU (all its threads,
user and system) is read from /proc, the in-process app's as this process's CPU less what the same client
costs against an empty ASGI app. The rounds alternate the two, so both see the same machine: on a machine
that others load, the absolute figures move a lot, their ratio far less. The server's idle CPU (its Zenoh
session, ingest loop and timers, measured first) is taken out of its figures.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import secrets
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx

# a sibling script: `python bench/bench_rest_cost.py` puts bench/ first on the import path
from bench_fleet_ingest import API_PATHS, cpu_seconds, fresh_database

from backend.launch import any_free_port, start_backend


async def empty_app(scope, receive, send) -> None:
    if scope["type"] != "http":
        return
    await send({"type": "http.response.start", "status": 200, "headers": [(b"content-length", b"2")]})
    await send({"type": "http.response.body", "body": b"{}"})


async def measure(args, server, password: str) -> dict[str, dict[str, list[float]]]:
    from backend.app import create_app
    from backend.config import get_settings

    server.wait_healthy()
    time.sleep(2.0)
    c0, w0 = cpu_seconds(server.pid), time.monotonic()
    time.sleep(5.0)
    idle = (cpu_seconds(server.pid) - c0) / (time.monotonic() - w0)  # CPU seconds per second
    login = {"username": "admin", "password": password}
    token = httpx.post(f"{server.base}/api/v1/auth/token", data=login, timeout=60).json()["access_token"]
    app = create_app(get_settings())
    out: dict[str, dict[str, list[float]]] = {p: {"uvicorn": [], "in-process": []} for p in API_PATHS}
    n = args.requests
    async with (
        app.router.lifespan_context(app),
        httpx.AsyncClient(transport=httpx.ASGITransport(app), base_url="http://app") as inproc,
        httpx.AsyncClient(transport=httpx.ASGITransport(empty_app), base_url="http://app") as empty,
        httpx.AsyncClient(base_url=server.base, headers={"Authorization": f"Bearer {token}"}) as http,
    ):
        t0, w0 = time.process_time(), time.monotonic()
        await asyncio.sleep(5.0)  # the in-process app's own idle CPU (its fleet service runs here)
        own_idle = (time.process_time() - t0) / (time.monotonic() - w0)
        own = (await inproc.post("/api/v1/auth/token", data=login)).json()["access_token"]
        inproc.headers["Authorization"] = f"Bearer {own}"
        for path in API_PATHS:
            await http.get(path)
            await inproc.get(path)
        for _ in range(args.rounds):
            for path in API_PATHS:
                c0, w0 = cpu_seconds(server.pid), time.monotonic()
                for _ in range(n):
                    await http.get(path)
                spent = cpu_seconds(server.pid) - c0 - idle * (time.monotonic() - w0)
                out[path]["uvicorn"].append(spent / n)
                t0 = time.process_time()
                for _ in range(n):
                    await empty.get(path)
                client = (time.process_time() - t0) / n
                t0, w0 = time.process_time(), time.monotonic()
                for _ in range(n):
                    await inproc.get(path)
                spent = time.process_time() - t0 - own_idle * (time.monotonic() - w0)
                out[path]["in-process"].append(spent / n - client)
    print(f"  idle CPU (taken out): server {idle * 1e3:.1f}, in-process {own_idle * 1e3:.1f} ms per second")
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--requests", type=int, default=100, help="requests per path and round")
    ap.add_argument("--database", default="", help="database URL (default: SQLite in a temp dir)")
    args = ap.parse_args()

    load_before = os.getloadavg()[0]
    password = secrets.token_urlsafe(18)
    drop = None
    settings = {"MOWFLEET_ADMIN_PASSWORD": password, "MOWFLEET_SIM_MOWERS": "0"}
    if args.database.startswith("postgresql"):
        url, drop = fresh_database(args.database)
        settings["MOWFLEET_DATABASE_URL"] = url
    server = start_backend(Path(tempfile.mkdtemp(prefix="mowfleet-bench-")), settings)
    # the in-process app: its own data directory and Zenoh port, the same database server
    os.environ.update(settings)
    os.environ["MOWFLEET_DATA_DIR"] = tempfile.mkdtemp(prefix="mowfleet-bench-")
    os.environ["MOWFLEET_ZENOH_LISTEN"] = f"tcp/127.0.0.1:{any_free_port()}"
    print("REST cost benchmark (backend CPU per request, ms: median / lowest of the rounds)")
    try:
        out = asyncio.run(measure(args, server, password))
    finally:
        server.stop(30)
        if drop:
            drop()
    for path, ways in out.items():
        cells = [f"{w} {statistics.median(v) * 1e3:.2f} / {min(v) * 1e3:.2f}" for w, v in ways.items()]
        print(f"  {path:<40}  {'   '.join(cells)}")
    print(f"  machine load average, 1 min, before / after: {load_before:.2f} / {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
