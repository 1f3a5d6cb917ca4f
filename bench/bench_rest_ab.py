"""What one REST request costs the backend in CPU, at two git revisions side by side.

    .venv/bin/python bench/bench_rest_ab.py REV_A REV_B [--rounds 6] [--requests 40] [--database URL]

Each revision's backend, protocol and migrations are exported (`git archive`) and served by their own
`mowfleet serve` (this checkout's virtualenv, the revision's code first on the import path), both at once.
For each path of the ingest benchmark's REST clients, one client sends requests one after another to
one server, then the other, in alternating order; each server's CPU (all its threads, from /proc) less
its idle CPU is divided by the requests. Both servers see the same machine at the same moments, so on a
machine that others load the ratio of the two holds far better than either figure
(bench/bench_rest_cost.py measures one revision alone, also in-process).
"""

from __future__ import annotations

import argparse
import asyncio
import os
import secrets
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

# a sibling script: `python bench/bench_rest_ab.py` puts bench/ first on the import path
from bench_fleet_ingest import API_PATHS, cpu_seconds, fresh_database

from backend.launch import BackendProcess, start_backend

ROOT = Path(__file__).resolve().parent.parent


def export(rev: str) -> Path:
    """The revision's Python packages in a directory of their own."""
    out = Path(tempfile.mkdtemp(prefix="mowfleet-ab-src-"))
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "backend", "protocol", "migrations"],
        capture_output=True,
        check=True,
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(out)], input=archive, check=True)
    return out


async def measure(servers: list[BackendProcess], password: str, rounds: int, n: int) -> dict:
    clients = []
    for s in servers:
        s.wait_healthy()
        login = {"username": "admin", "password": password}
        token = httpx.post(f"{s.base}/api/v1/auth/token", data=login, timeout=60).json()["access_token"]
        headers = {"Authorization": f"Bearer {token}"}
        clients.append(httpx.AsyncClient(base_url=s.base, headers=headers, timeout=60))
    await asyncio.sleep(3.0)
    c0, w0 = [cpu_seconds(s.pid) for s in servers], time.monotonic()
    await asyncio.sleep(5.0)
    idle = [(cpu_seconds(s.pid) - c) / (time.monotonic() - w0) for s, c in zip(servers, c0, strict=True)]
    for c in clients:
        for path in API_PATHS:
            await c.get(path)
    out: dict[str, list[list[float]]] = {p: [[], []] for p in API_PATHS}
    for r in range(rounds):
        for path in API_PATHS:
            for i in (0, 1) if r % 2 == 0 else (1, 0):
                start, w0 = cpu_seconds(servers[i].pid), time.monotonic()
                for _ in range(n):
                    await clients[i].get(path)
                spent = cpu_seconds(servers[i].pid) - start - idle[i] * (time.monotonic() - w0)
                out[path][i].append(spent / n * 1e3)
    for c in clients:
        await c.aclose()
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("revs", nargs=2, metavar="REV")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--requests", type=int, default=40, help="requests per path, server and round")
    ap.add_argument("--database", default="", help="database URL (default: SQLite in a temp dir)")
    args = ap.parse_args()
    load_before = os.getloadavg()[0]
    password = secrets.token_urlsafe(18)
    servers, drops = [], []
    try:
        for rev in args.revs:
            settings = {
                "MOWFLEET_ADMIN_PASSWORD": password,
                "MOWFLEET_SIM_MOWERS": "0",
                "PYTHONPATH": str(export(rev)),
            }
            if args.database.startswith("postgresql"):
                url, drop = fresh_database(args.database)
                drops.append(drop)
                settings["MOWFLEET_DATABASE_URL"] = url
            servers.append(start_backend(Path(tempfile.mkdtemp(prefix="mowfleet-bench-")), settings))
        out = asyncio.run(measure(servers, password, args.rounds, args.requests))
    finally:
        for s in servers:
            s.stop(30)
        for drop in drops:
            drop()
    a, b = args.revs
    print(f"REST cost, {a} against {b} (backend CPU per request, ms: median / lowest of the rounds)")
    sums = [0.0, 0.0]
    for path, (ra, rb) in out.items():
        ma, mb = statistics.median(ra), statistics.median(rb)
        sums[0] += ma
        sums[1] += mb
        print(f"  {path:<40}  {ma:6.2f} / {min(ra):5.2f}   {mb:6.2f} / {min(rb):5.2f}   ratio {mb / ma:.2f}")
    print(
        f"  {'all paths (sum of the medians)':<40}  {sums[0]:6.2f}          {sums[1]:6.2f}           ratio "
        f"{sums[1] / sums[0]:.2f}"
    )
    print(f"  machine load average, 1 min, before / after: {load_before:.2f} / {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
