"""Telemetry ingest benchmark: N mowers at F Hz into one backend process, watched over the WebSocket.

    .venv/bin/python bench/bench_fleet_ingest.py [--mowers 1000] [--hz 5] [--seconds 30] [--database URL]
        [--api-clients 100] [--baseline-seconds 5] [--json OUT] [--replicas N]

Runs the real backend (`mowfleet serve`) as its own process, a load generator publishing telemetry for many
mower ids over Zenoh TCP on 127.0.0.1, a raw Zenoh subscriber (the receive rate Zenoh itself delivers) and a
WebSocket client of /api/v1/live; prints samples lost, publish-to-WebSocket latency, the backend's CPU per
sample and the ratio of its ingest rate to the raw Zenoh receive rate measured in the same run.

Loss is counted against what the publisher sent: every (mower, seq) of the run's boot is looked for in the
rows read back from the database and among the messages the WebSocket client received. With --api-clients
the REST clients first run alone for --baseline-seconds (the unloaded row of the table), then during the
telemetry.

The table also gives the machine's 1-minute load average before and after the run: the latencies depend
on what else runs on the machine, the CPU time per sample far less.

With a PostgreSQL --database URL the run gets a database of its own on that server, made for it and
dropped after it, so every run starts from the same empty schema.

With --replicas N (N > 1, PostgreSQL only) the fleet's ingest is split across N backend replicas
(MOWFLEET_REPLICA_ID), each a client of a Zenoh router that the benchmark runs, as in a scaled-out
deployment: the mowers are registered before the replicas start, the run begins once their leases are
shared out, and the table adds a row per replica with the mowers it owns, the samples it stored and
those it only passed to its live clients, and its CPU per sample. The WebSocket client watches the first
replica, which sees the whole fleet.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import os
import secrets
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import websockets
import zenoh
from sqlalchemy import create_engine, make_url, text

from backend.launch import any_free_port, start_backend
from protocol import keys
from protocol.zenoh_config import session_config

BIN = Path(sys.executable).parent
ADMIN_PASSWORD = secrets.token_urlsafe(18)  # per run: `mowfleet serve` refuses committed passwords


def fresh_database(url: str) -> tuple[str, Callable[[], None]]:
    """A new, empty database on the server of `url`, and the function that drops it."""
    name = f"mowfleet_bench_{os.getpid()}_{int(time.time())}"
    admin = create_engine(url, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))

    def drop() -> None:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()

    return make_url(url).set(database=name).render_as_string(hide_password=False), drop


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def thread_cpu_seconds(pid: int) -> dict[str, float]:
    """CPU seconds of a process's threads, summed by thread name (Zenoh's Rust threads included)."""
    out: dict[str, float] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            name = (task / "comm").read_text().strip()
            fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # the thread ended
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return out


GENERATOR = r"""
import json, sys, time, uuid, zenoh
from protocol.zenoh_config import session_config
endpoint, n, hz, seconds = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
s = zenoh.open(session_config("client", connect=[endpoint]))
pubs = [s.declare_publisher(f"mowfleet/v1/mower/load-{i:04d}/telemetry",
                            congestion_control=zenoh.CongestionControl.BLOCK) for i in range(n)]
time.sleep(1.0)
boot = uuid.uuid4().hex[:12]  # a new boot each run: a reused database holds the last run's samples
tmpl = ('{"v":1,"mower_id":"load-%04d","boot":"' + boot + '","seq":%d,"t":%.6f,"lon":%.8f,"lat":%.8f,'
        '"heading_deg":90.0,"speed_mps":1.5,"fix_quality":4,"cutting":false}')
period = 1.0 / hz
start = time.time()
sent = 0
for k in range(int(seconds * hz)):
    tick = start + k * period
    delay = tick - time.time()
    if delay > 0:
        time.sleep(delay)
    for i, p in enumerate(pubs):
        p.put(tmpl % (i, k, time.time(), 8.0 + i * 1e-5, 47.0 + k * 1e-6))
        sent += 1
out = {"sent": sent, "seconds": time.time() - start, "boot": boot, "per_mower": int(seconds * hz)}
print(json.dumps(out))
for p in pubs:
    p.undeclare()
s.close()
"""


async def ws_client(url: str, stop: threading.Event, out: dict) -> None:
    counts: dict[str, set[int]] = {}
    lat: list[float] = []
    async with websockets.connect(url, max_size=None, max_queue=None) as ws:
        out["connected"] = True
        while not stop.is_set():
            try:
                text = await asyncio.wait_for(ws.recv(), timeout=0.5)
            except TimeoutError:
                continue
            now = time.time()
            frame = json.loads(text)
            for msg in frame if isinstance(frame, list) else [frame]:
                if msg.get("type") != "telemetry" or not msg["mower_id"].startswith("load-"):
                    continue
                tel = msg["telemetry"]
                counts.setdefault(msg["mower_id"], set()).add(tel["seq"])
                lat.append((now - tel["t"]) * 1000.0)
    out["counts"] = counts
    out["latency_ms"] = lat


API_PATHS = [
    "/api/v1/fields",
    "/api/v1/missions?limit=20",
    "/api/v1/auth/me",
    "/api/v1/alerts?unacknowledged=true",
    "/api/v1/mowers/load-0001",
]


async def api_clients(base: str, headers: dict, n: int, seconds: float, timeout_s: float) -> dict:
    """n clients, each sending one request after another (the operators' browsers and scripts)."""
    out: dict = {"latency_ms": [], "errors": 0, "requests": 0, "answered": 0, "error_kinds": {}}
    limits = httpx.Limits(max_connections=n, max_keepalive_connections=n)
    async with httpx.AsyncClient(base_url=base, headers=headers, timeout=timeout_s, limits=limits) as c:
        end = time.monotonic() + seconds

        async def one(k: int) -> None:
            await asyncio.sleep(k / n)  # independent clients: their polls are spread over the second
            i = k
            answered = False
            while time.monotonic() < end:
                path = API_PATHS[i % len(API_PATHS)]
                i += 1
                t0 = time.perf_counter()
                try:
                    r = await c.get(path)
                    ok = r.status_code < 400 or (r.status_code == 404 and "mowers" in path)
                    kind = f"{r.status_code} {r.text[:80]}"
                except httpx.HTTPError as exc:
                    ok, kind = False, type(exc).__name__
                if not ok:
                    out["error_kinds"][kind] = out["error_kinds"].get(kind, 0) + 1
                out["latency_ms"].append((time.perf_counter() - t0) * 1000)
                out["requests"] += 1
                out["errors"] += 0 if ok else 1
                answered = answered or ok
                await asyncio.sleep(1.0)  # a client polls about once a second, like the map UI
            out["answered"] += answered

        await asyncio.gather(*(one(k) for k in range(n)))
    return out


def api_process(base: str, headers: dict, n: int, seconds: float, timeout_s: float, results) -> None:
    """The REST clients in a process of their own, so the benchmark's other clients do not slow them."""
    results.put(asyncio.run(api_clients(base, headers, n, seconds, timeout_s)) if n > 0 else {})


def replica_rows(each0, each1, cpus0, cpus1, seconds: float) -> list[tuple[str, object]]:
    """A row per replica when there are several: its share of the fleet and what that costs it."""
    if len(each0) < 2:
        return []
    out: list[tuple[str, object]] = []
    total = 0.0
    for a, b, c0, c1 in zip(each0, each1, cpus0, cpus1, strict=True):
        owned = b["ingested"] - a["ingested"]
        live = b.get("live_only", 0) - a.get("live_only", 0)
        cpu = c1 - c0
        total += cpu
        out.append(
            (
                f"replica {b['replica']['id']}: mowers owned / samples stored / live only / CPU per "
                "stored sample (us) / per sample heard (us) / core share",
                f"{b['replica']['owned']} / {b['stored'] - a['stored']} / {live} / "
                f"{cpu / max(owned, 1) * 1e6:.1f} / {cpu / max(owned + live, 1) * 1e6:.1f} / "
                f"{cpu / seconds:.2f}",
            )
        )
    out.append(("replicas' CPU together (core share during the run)", f"{total / seconds:.2f}"))
    return out


def _ms(value: float | None) -> str:
    """A latency the backend reports, or '-' when it has none (no sample was ingested)."""
    return "-" if value is None else f"{value:.1f}"


def pct(values: list[float], q: float) -> float:
    v = sorted(values)
    return v[min(len(v) - 1, int(q * len(v)))] if v else float("nan")


def run_api_clients(ctx, base: str, headers: dict, n: int, seconds: float, timeout_s: float = 10.0):
    """Starts n REST clients in their own process; returns a function that waits for their results."""
    results = ctx.Queue()
    proc = ctx.Process(target=api_process, args=(base, headers, n, seconds, timeout_s, results))
    proc.start()

    def result() -> dict:
        out = results.get(timeout=seconds + timeout_s + 300)
        proc.join(60)
        return out

    return result


def stored_samples(url: str, boot: str) -> list[tuple[str, int]]:
    """(mower id, seq) of every track point of this run's boot, read back from the database."""
    engine = create_engine(url)
    try:
        with engine.connect() as conn:
            rows = conn.execute(
                text("SELECT mower_id, seq FROM track_points WHERE boot = :b"), {"b": boot}
            ).all()
    finally:
        engine.dispose()
    return [(m, s) for m, s in rows]


def fleet_stats(bases: list[str], headers: dict) -> list[dict]:
    return [httpx.get(f"{b}/api/v1/fleet/stats", headers=headers, timeout=60).json() for b in bases]


def wait_stored(bases: list[str], headers: dict, before: int, expected: int, quiet_s: float = 30.0) -> None:
    """Until the backends have stored `expected` more points, or stored nothing new for quiet_s."""
    last, since = -1, time.monotonic()
    while time.monotonic() - since < quiet_s:
        stored = sum(st["stored"] for st in fleet_stats(bases, headers))
        if stored - before >= expected:
            return
        if stored != last:
            last, since = stored, time.monotonic()
        time.sleep(0.5)


def register_load_mowers(db_url: str, n: int) -> None:
    """The generator's mower ids in the migrated database, before the replicas start: each replica knows
    the fleet at once and the leases are shared out before the first sample."""
    from sqlalchemy.orm import Session

    from backend.db.migrate import upgrade
    from backend.db.models import MowerRecord

    upgrade(db_url)
    engine = create_engine(db_url)
    with Session(engine) as db:
        db.add_all(MowerRecord(id=f"load-{i:04d}", name=f"load-{i:04d}", approved=True) for i in range(n))
        db.commit()
    engine.dispose()


def start_replicas(tmp: Path, env: dict[str, str], n: int, endpoint: str) -> tuple[list, zenoh.Session]:
    """A Zenoh router on `endpoint` and n replicas as its clients, started one after the other."""
    router = zenoh.open(session_config("router", listen=[endpoint]))
    shared = {
        **env,
        "MOWFLEET_ZENOH_MODE": "client",
        "MOWFLEET_ZENOH_CONNECT": endpoint,
        "MOWFLEET_SECRET_KEY": secrets.token_urlsafe(48),  # a token from one replica works on all
    }
    servers = []
    for i in range(n):
        (tmp / f"r{i + 1}").mkdir()
        server = start_backend(tmp / f"r{i + 1}", {**shared, "MOWFLEET_REPLICA_ID": f"r{i + 1}"})
        server.wait_healthy()
        servers.append(server)
    return servers, router


def parse_args() -> argparse.Namespace:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mowers", type=int, default=1000)
    ap.add_argument("--hz", type=float, default=5.0)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--database", default="", help="database URL (default: SQLite in a temp dir)")
    ap.add_argument("--api-clients", type=int, default=0, help="concurrent REST clients (1 request/s each)")
    ap.add_argument(
        "--baseline-seconds", type=float, default=5.0, help="REST clients alone first, for this long"
    )
    ap.add_argument(
        "--api-timeout",
        type=float,
        default=10.0,
        help="seconds a REST client waits for an answer before it counts the request as an error",
    )
    ap.add_argument("--json", default="", help="also write the counts and latencies to this file")
    ap.add_argument(
        "--replicas", type=int, default=1, help="backend replicas sharing the fleet (PostgreSQL only)"
    )
    return ap.parse_args()


@dataclass
class Run:
    """What one run measured: before (0) and after (1) the telemetry, per replica (``each``, ``cpus``)."""

    db_url: str
    load_before: float
    load_after: float = 0.0
    baseline: dict = field(default_factory=dict)  # the REST clients alone
    baseline_cpu: float = 0.0
    api_out: dict = field(default_factory=dict)  # the REST clients under the telemetry
    raw: dict = field(default_factory=dict)  # the raw Zenoh subscriber's count and first and last times
    ws_out: dict = field(default_factory=dict)  # what the WebSocket client received
    generated: dict = field(default_factory=dict)  # what the load generator sent
    stats0: dict = field(default_factory=dict)
    stats1: dict = field(default_factory=dict)
    each0: list = field(default_factory=list)
    each1: list = field(default_factory=list)
    cpu0: float = 0.0
    cpu1: float = 0.0
    cpus0: list = field(default_factory=list)
    cpus1: list = field(default_factory=list)
    threads0: dict = field(default_factory=dict)
    threads1: dict = field(default_factory=dict)
    rows_back: list = field(default_factory=list)  # (mower, seq) of every row read back from the database


def main() -> int:
    args = parse_args()
    if args.replicas > 1 and not args.database.startswith("postgresql"):
        print("bench_fleet_ingest: --replicas needs a PostgreSQL --database URL", file=sys.stderr)
        return 2
    report(args, measure(args))
    return 0


def measure(args: argparse.Namespace) -> Run:
    """Starts the backend (or its replicas), runs the load and the clients, and stops them all."""
    load_before = os.getloadavg()[0]  # latency depends on what else runs on the machine; CPU time hardly
    tmp = Path(tempfile.mkdtemp(prefix="mowfleet-bench-"))
    endpoint = f"tcp/127.0.0.1:{any_free_port()}"
    env = {
        "MOWFLEET_ADMIN_PASSWORD": ADMIN_PASSWORD,
        "MOWFLEET_ZENOH_LISTEN": endpoint,
        "MOWFLEET_SIM_MOWERS": "0",
        # every sample a track point, so what was published can be compared with the database row by row
        "MOWFLEET_TRACK_RESOLUTION_M": "0",
    }
    fresh = fresh_database(args.database) if args.database.startswith("postgresql") else None
    db_url = fresh[0] if fresh else (args.database or f"sqlite:///{tmp / 'mowfleet.db'}")
    env["MOWFLEET_DATABASE_URL"] = db_url
    router = None
    if args.replicas > 1:
        register_load_mowers(db_url, args.mowers)
        servers, router = start_replicas(tmp, env, args.replicas, endpoint)
    else:
        servers = [start_backend(tmp, env)]
    run = Run(db_url, load_before)
    try:
        measure_servers(args, run, servers, endpoint)
    finally:
        for s in servers:
            s.stop(30)
        if router is not None:
            router.close()
        if fresh:
            fresh[1]()
    run.load_after = os.getloadavg()[0]
    return run


def wait_shared_out(bases: list[str], headers: dict, mowers: int) -> None:
    """Waits (at most a minute) until the replicas own the fleet between them, evenly."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        owned = [st["replica"]["owned"] for st in fleet_stats(bases, headers)]
        if sum(owned) == mowers and max(owned) - min(owned) <= 1:
            break
        time.sleep(0.5)
    print(f"the fleet shared out: mowers owned per replica {owned}", file=sys.stderr)


def measure_servers(args: argparse.Namespace, run: Run, servers: list, endpoint: str) -> None:
    """The run against started servers: the REST clients alone, then the telemetry with the REST
    clients, the raw Zenoh subscriber and the WebSocket client watching; the figures go into ``run``."""
    server = servers[0]
    base = server.base
    bases = [s.base for s in servers]
    server.wait_healthy()
    token = httpx.post(
        f"{base}/api/v1/auth/token",
        data={"username": "admin", "password": ADMIN_PASSWORD},
        timeout=60,
    ).json()["access_token"]
    headers = {"Authorization": f"Bearer {token}"}
    ctx = multiprocessing.get_context("spawn")
    if args.replicas > 1:  # the run starts with the fleet shared out
        wait_shared_out(bases, headers, args.mowers)

    if args.api_clients and args.baseline_seconds > 0:  # the REST clients alone: what load costs
        c0 = cpu_seconds(server.pid)
        run.baseline = run_api_clients(
            ctx, base, headers, args.api_clients, args.baseline_seconds, args.api_timeout
        )()
        run.baseline_cpu = cpu_seconds(server.pid) - c0

    raw = run.raw = {"n": 0, "first": None, "last": None}

    def on_raw(_s):
        t = time.time()
        raw["n"] += 1
        raw["first"] = raw["first"] or t
        raw["last"] = t

    sub_session = zenoh.open(session_config("client", connect=[endpoint]))
    raw_sub = sub_session.declare_subscriber(keys.ALL_TELEMETRY, on_raw)

    stop = threading.Event()
    ws_out = run.ws_out
    ws_thread = threading.Thread(
        target=lambda: asyncio.run(
            ws_client(f"{base.replace('http', 'ws', 1)}/api/v1/live?batch=1&token={token}", stop, ws_out)
        ),
        daemon=True,
    )
    ws_thread.start()
    while not ws_out.get("connected"):
        time.sleep(0.05)

    run.stats0 = httpx.get(f"{base}/api/v1/fleet/stats", headers=headers, timeout=60).json()
    run.each0 = fleet_stats(bases, headers)
    api_result = (
        run_api_clients(ctx, base, headers, args.api_clients, args.seconds + 1.0, args.api_timeout)
        if args.api_clients
        else dict
    )
    run.cpu0, run.threads0 = cpu_seconds(server.pid), thread_cpu_seconds(server.pid)
    run.cpus0 = [cpu_seconds(s.pid) for s in servers]
    run.generated = generate(args, endpoint, server.pid)
    run.api_out = api_result()
    wait_stored(bases, headers, sum(st["stored"] for st in run.each0), run.generated["sent"])
    run.cpu1, run.threads1 = cpu_seconds(server.pid), thread_cpu_seconds(server.pid)
    run.cpus1 = [cpu_seconds(s.pid) for s in servers]
    run.stats1 = httpx.get(f"{base}/api/v1/fleet/stats", headers=headers, timeout=60).json()
    run.each1 = fleet_stats(bases, headers)
    stop.set()
    ws_thread.join(30)
    raw_sub.undeclare()
    sub_session.close()
    run.rows_back = stored_samples(run.db_url, run.generated["boot"])


def generate(args: argparse.Namespace, endpoint: str, pid: int) -> dict:
    """Runs the load generator (and, with BENCH_PROFILE, py-spy on the backend ``pid``); what it sent."""
    if os.environ.get("BENCH_PROFILE"):  # py-spy's raw stacks of the backend during the run
        spy = [BIN / "py-spy", "record", "-d", str(int(args.seconds)), "-o", os.environ["BENCH_PROFILE"]]
        subprocess.Popen([*spy, "-f", "raw", "-p", str(pid), "-t"])
    gen = subprocess.run(
        [
            sys.executable,
            "-c",
            GENERATOR,
            endpoint,
            *map(str, (args.mowers, args.hz, args.seconds)),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(gen.stdout.strip().splitlines()[-1])


def report(args: argparse.Namespace, run: Run) -> None:
    """Prints the table (and with --json writes the counts and latencies)."""
    generated, stats0, stats1, each0, each1 = run.generated, run.stats0, run.stats1, run.each0, run.each1
    raw, baseline, api_out = run.raw, run.baseline, run.api_out
    sent = generated["sent"]
    published = {(f"load-{i:04d}", k) for i in range(args.mowers) for k in range(generated["per_mower"])}
    stored_set = set(run.rows_back)
    lost_db = len(published - stored_set)
    ingested = stats1["ingested"] - stats0["ingested"]
    if args.replicas > 1:  # the first replica's share only; the fleet's is the sum
        ingested = sum(b["ingested"] - a["ingested"] for a, b in zip(each0, each1, strict=True))
    counts = run.ws_out.get("counts", {})
    ws_set = {(m, k) for m, seqs in counts.items() for k in seqs}
    lost_ws = len(published - ws_set)
    lat = run.ws_out.get("latency_ms", [])
    raw_rate = raw["n"] / (raw["last"] - raw["first"]) if raw["n"] > 1 else float("nan")
    ingest_rate = ingested / generated["seconds"]
    cpu = run.cpu1 - run.cpu0
    if args.replicas > 1:  # the fleet's cost: every replica's CPU over every sample stored
        cpu = sum(run.cpus1) - sum(run.cpus0)
    rows = [
        ("database", make_url(run.db_url).get_backend_name()),
        ("mowers x rate", f"{args.mowers} x {args.hz:g} Hz for {args.seconds:g} s"),
        (
            f"machine load average, 1 min, before / after ({os.cpu_count()} cores)",
            f"{run.load_before:.2f} / {run.load_after:.2f}",
        ),
        ("samples published", sent),
        ("raw Zenoh subscriber received", raw["n"]),
        ("backend ingested", ingested),
        ("samples lost in the database (published, not read back)", lost_db),
        (
            "rows read back: not published / stored twice",
            f"{len(stored_set - published)} / {len(run.rows_back) - len(stored_set)}",
        ),
        ("samples lost on the WebSocket (published, not received)", lost_ws),
        (
            "publish -> WebSocket latency p50 / p99 / max (ms)",
            f"{pct(lat, 0.5):.1f} / {pct(lat, 0.99):.1f} / {pct(lat, 1.0):.1f}",
        ),
        (
            "publish -> backend ingest latency p50 / p99 (ms, backend's own)",
            f"{_ms(stats1['ingest_latency_ms_p50'])} / {_ms(stats1['ingest_latency_ms_p99'])}",
        ),
        ("raw Zenoh receive rate (samples/s)", f"{raw_rate:.0f}"),
        ("backend ingest rate (samples/s)", f"{ingest_rate:.0f}"),
        ("ingest rate / raw Zenoh receive rate", f"{ingest_rate / raw_rate:.3f}" if raw["n"] > 1 else "-"),
        ("backend CPU per sample (us)", f"{cpu / max(ingested, 1) * 1e6:.1f}"),
        *replica_rows(each0, each1, run.cpus0, run.cpus1, generated["seconds"]),
        ("backend CPU (core share during the run)", f"{cpu / generated['seconds']:.2f}"),
        (
            "backend CPU by thread (us per sample)",
            ", ".join(
                f"{name} {used / max(ingested, 1) * 1e6:.1f}"
                for name, used in sorted(
                    ((n, run.threads1[n] - run.threads0.get(n, 0.0)) for n in run.threads1),
                    key=lambda x: -x[1],
                )[:6]
            ),
        ),
        (
            "invalid / duplicates",
            f"{stats1['invalid'] - stats0['invalid']} / {stats1['duplicates'] - stats0['duplicates']}",
        ),
    ]
    if baseline:
        label = f"alone ({args.baseline_seconds:g} s, no telemetry)"
        rows += rest_rows(label, baseline, run.baseline_cpu, args.api_clients)
    if args.api_clients:
        rows += rest_rows("under the fleet's telemetry", api_out, None, args.api_clients)
    if baseline and baseline.get("requests"):
        # an estimate: the REST clients' CPU at its unloaded cost per request, taken out of the total
        rest_cpu = run.baseline_cpu / baseline["requests"] * api_out.get("requests", 0)
        rows.append(
            (
                "backend CPU per sample, the REST requests' share taken out (us, estimate)",
                f"{(cpu - rest_cpu) / max(ingested, 1) * 1e6:.1f}",
            )
        )
    if args.json:
        result = {
            "published": sent,
            "ingested": ingested,
            "stored": stats1["stored"] - stats0["stored"],
            "lost_in_database": lost_db,
            "not_published_but_stored": len(stored_set - published),
            "stored_twice": len(run.rows_back) - len(stored_set),
            "websocket_received": len(ws_set),
            "lost_on_websocket": lost_ws,
            "invalid": stats1["invalid"] - stats0["invalid"],
            "api_clients": args.api_clients,
            "api_clients_answered": api_out.get("answered", 0),
            "api_requests": api_out.get("requests", 0),
            "api_errors": api_out.get("errors", 0),
            "api_latency_ms_p99": pct(api_out.get("latency_ms", []), 0.99),
            "cpu_us_per_sample": cpu / max(ingested, 1) * 1e6,
            "load_average_1min": [run.load_before, run.load_after],
        }
        Path(args.json).write_text(json.dumps(result))
    width = max(len(r[0]) for r in rows)
    print("telemetry ingest benchmark")
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")


def rest_rows(name: str, out: dict, cpu_s: float | None, clients: int) -> list[tuple[str, object]]:
    """The table's rows of the REST clients' requests, errors and latency (and CPU, where measured)."""
    a = out.get("latency_ms", [])
    got = [
        (
            f"REST {name}: requests / errors / clients answered",
            f"{out.get('requests', 0)} / {out.get('errors', 0)} / {out.get('answered', 0)} of {clients}",
        ),
        (
            f"REST {name}: latency p50 / p99 / max (ms)",
            f"{pct(a, 0.5):.1f} / {pct(a, 0.99):.1f} / {pct(a, 1.0):.1f}",
        ),
    ]
    if out.get("error_kinds"):
        got.append((f"REST {name}: errors by kind", out["error_kinds"]))
    if cpu_s is not None:
        got.append(
            (
                f"REST {name}: backend CPU per request (ms)",
                f"{cpu_s / max(out.get('requests', 0), 1) * 1e3:.2f}",
            )
        )
    return got


if __name__ == "__main__":
    sys.exit(main())
