"""Several backend replicas as real processes: `mowfleet serve` x N on one PostgreSQL database, each a
client of a zenoh-python router (or of a mesh of router processes), behind Debian's nginx; simulated agents
connect to the router(s). The
:class:`~tests.system.harness.System` API helpers then talk to the proxy."""

from __future__ import annotations

import asyncio
import json
import os
import re
import secrets
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import httpx
import websockets
import zenoh
from sqlalchemy import create_engine, text

from backend.launch import BackendProcess, start_backend
from protocol.zenoh_config import session_config
from tests.support.ports import free_port
from tests.system.harness import ADMIN_PASSWORD, System, wait_for
from tests.system.routers import RouterProcess

NGINX = shutil.which("nginx") or "/usr/sbin/nginx"

# the deployment's proxy configuration (docker-compose.yml mounts it), with this run's replicas, port and
# files of its own
DEPLOY_NGINX = Path(__file__).resolve().parents[2] / "deploy/nginx/nginx.conf"


def _replaced(text: str, old: str, new: str) -> str:
    assert old in text, f"{DEPLOY_NGINX} has no {old!r}"
    return text.replace(old, new, 1)


def nginx_conf(root: Path, ports: list[int], port: int) -> str:
    text = DEPLOY_NGINX.read_text()
    servers = "\n".join(f"    server 127.0.0.1:{p} max_fails=1 fail_timeout=2s;" for p in ports)
    text, n = re.subn(r"upstream backends \{[^}]*\}", f"upstream backends {{\n{servers}\n  }}", text)
    assert n == 1, f"{DEPLOY_NGINX} has no upstream backends"
    text = _replaced(text, "listen 8000;", f"listen 127.0.0.1:{port};")
    user = "user root;" if os.geteuid() == 0 else ""
    own = f"{user}\npid {root}/nginx.pid;\nerror_log {root}/nginx-error.log warn;\n"
    text = _replaced(text, "worker_processes auto;", "worker_processes 1;\n" + own)
    temp = "".join(
        f"  {k}_temp_path {root}/nginx-tmp/{k};\n"
        for k in ("client_body", "proxy", "fastcgi", "uwsgi", "scgi")
    )
    return _replaced(text, "http {\n", "http {\n" + temp)


class Nginx:
    def __init__(self, root: Path, ports: list[int]) -> None:
        assert Path(NGINX).exists(), "nginx is not installed: `make proxy` installs Debian's"
        self.port = free_port()
        (root / "nginx-tmp").mkdir(parents=True, exist_ok=True)
        conf = root / "nginx.conf"
        conf.write_text(nginx_conf(root, ports, self.port))
        log = (root / "nginx.log").open("ab")
        self.process = subprocess.Popen(
            [NGINX, "-c", str(conf), "-p", str(root), "-g", "daemon off;"], stdout=log, stderr=log
        )

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGQUIT)
            try:
                self.process.wait(10)
            except subprocess.TimeoutExpired:
                self.process.kill()


class Cluster(System):
    """N replicas, a router and nginx; the System helpers (API, agents, live) go through nginx and the
    router."""

    def __init__(
        self, root: Path, database_url: str, replicas: int = 2, time_scale: float = 5.0, routers: int = 1
    ) -> None:
        super().__init__(root, database_url=database_url, time_scale=time_scale)
        self.router: zenoh.Session | None = None
        self.routers: list[RouterProcess] = []
        if routers == 1:
            self.router = zenoh.open(session_config("router", listen=[self.endpoint]))
            self.router_endpoints = [self.endpoint]
        else:
            # a mesh: each router process joins the first; every mower and helper knows them all, first to
            # last, and each replica starts from another one (so the mesh carries their traffic)
            self.router_endpoints = [self.endpoint] + [
                f"tcp/127.0.0.1:{free_port()}" for _ in range(routers - 1)
            ]
            first = self.router_endpoints[0]
            for i, ep in enumerate(self.router_endpoints):
                self.routers.append(RouterProcess(root / f"router{i + 1}.log", ep, [first] if i else []))
            self.endpoint = ",".join(self.router_endpoints)
        self.replica_ports = {f"r{i + 1}": free_port() for i in range(replicas)}
        self.replicas: dict[str, BackendProcess] = {}
        self.secret_key = secrets.token_urlsafe(48)  # one signing key: a token works on every replica
        self.env = {
            "MOWFLEET_ADMIN_PASSWORD": ADMIN_PASSWORD,
            "MOWFLEET_SECRET_KEY": self.secret_key,
            "MOWFLEET_DATABASE_URL": database_url,
            "MOWFLEET_ZENOH_MODE": "client",
            "MOWFLEET_ZENOH_CONNECT": self.endpoint,
            "MOWFLEET_SIM_MOWERS": "0",
            "MOWFLEET_STATIC_DIR": str(root / "no-ui"),
            "MOWFLEET_ARGON2_TIME_COST": "1",
            "MOWFLEET_ARGON2_MEMORY_KIB": "1024",
            "MOWFLEET_DISPATCH_TIMEOUT_S": "20",
            "MOWFLEET_COMMAND_TIMEOUT_S": "20",
            "MOWFLEET_TRACK_RESOLUTION_M": "0",  # every sample stored: counted against what was sent
            "MOWFLEET_TRACK_MAX_INTERVAL_S": "0",
        }
        # one at a time: the first migrates the database, the next find it migrated
        for name in self.replica_ports:
            self.start_replica(name)
        self.nginx = Nginx(root, list(self.replica_ports.values()))
        self.port = self.nginx.port
        self.base = f"http://127.0.0.1:{self.port}"
        wait_for(lambda: httpx.get(f"{self.base}/api/v1/health", timeout=1).status_code == 200, 60, "nginx")
        self.token = httpx.post(
            f"{self.base}/api/v1/auth/token",
            data={"username": "admin", "password": ADMIN_PASSWORD},
            timeout=60,
        ).json()["access_token"]

    def start_replica(self, name: str) -> None:
        i = list(self.replica_ports).index(name) % len(self.router_endpoints)
        routers = self.router_endpoints[i:] + self.router_endpoints[:i]
        env = {**self.env, "MOWFLEET_REPLICA_ID": name, "MOWFLEET_ZENOH_CONNECT": ",".join(routers)}
        b = start_backend(
            self.root / name, env, port=self.replica_ports[name], log_path=self.root / f"{name}.log"
        )
        b.wait_healthy(120)
        self.replicas[name] = b

    def kill_replica(self, name: str) -> None:
        p = self.replicas.pop(name).process
        p.send_signal(signal.SIGKILL)
        p.wait(10)

    def owner(self, mower_id: str) -> str | None:
        """The replica whose unexpired lease holds the mower, by the database."""
        rows = self.query(
            "SELECT owner FROM mower_leases WHERE mower_id = :m "
            "AND expires_at > extract(epoch from clock_timestamp())",
            m=mower_id,
        )
        return rows[0][0] if rows else None

    def query(self, sql: str, **params) -> list[tuple]:
        engine = create_engine(self.database_url or "")
        try:
            with engine.connect() as conn:
                return [tuple(r) for r in conn.execute(text(sql), params)]
        finally:
            engine.dispose()

    def stop(self) -> None:
        super().stop()
        for b in self.replicas.values():
            b.stop()
        self.nginx.stop()
        if self.router is not None:
            self.router.close()
        for r in self.routers:
            r.stop()


class ReconnectingLive:
    """A client of /api/v1/live that connects again whenever its socket closes (its replica died)."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.messages: list[dict] = []
        self.received_at: list[float] = []  # time.time() each message came, as messages
        self.connects = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)
        self._thread.start()
        wait_for(lambda: self.connects > 0, 60, "the live WebSocket")

    async def _run(self) -> None:
        while not self._stop.is_set():
            try:
                async with websockets.connect(self.url, max_size=None) as ws:
                    self.connects += 1
                    while not self._stop.is_set():
                        try:
                            frame = await asyncio.wait_for(ws.recv(), timeout=0.2)
                        except TimeoutError:
                            continue
                        self.received_at.append(time.time())
                        self.messages.append(json.loads(frame))
            except (OSError, websockets.WebSocketException):
                await asyncio.sleep(0.2)

    def telemetry_of(self, mower_id: str) -> list[dict]:
        return [
            m["telemetry"]
            for m in list(self.messages)
            if m.get("type") == "telemetry" and m.get("mower_id") == mower_id
        ]

    def arrivals_of(self, mower_id: str) -> list[float]:
        """When each live telemetry message of the mower came (time.time())."""
        n = len(self.messages)  # each message's time is noted before it
        return [
            at
            for at, m in zip(self.received_at[:n], self.messages[:n], strict=True)
            if m.get("type") == "telemetry" and m.get("mower_id") == mower_id
        ]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
