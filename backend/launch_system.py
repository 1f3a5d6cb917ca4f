"""The whole system as separate processes on 127.0.0.1: the backend (`mowfleet serve`) and simulated mower
agents (`mower-agent run --sim`) joined by Zenoh over TCP, driven through the REST API and the WebSocket.
The system tests (tests/system/harness.py) and the benchmarks run it so; see docs/ARCHITECTURE.md."""

from __future__ import annotations

import asyncio
import json
import secrets
import select
import signal
import subprocess
import sys
import threading
import time
import weakref
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import websockets

from backend.launch import any_free_port, start_backend, stop_process

BIN = Path(sys.executable).parent
ADMIN_PASSWORD = secrets.token_urlsafe(18)  # per run: `mowfleet serve` refuses committed passwords


def wait_for(
    cond: Callable[[], Any], timeout: float = 30.0, what: str = "condition", every: float = 0.1
) -> Any:
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        try:
            last = cond()
        except (httpx.HTTPError, OSError):
            last = None
        if last:
            return last
        time.sleep(every)
    for system in list(RUNNING):
        system.dump_stacks()
    raise AssertionError(f"timed out after {timeout} s waiting for {what} (last: {last!r})")


RUNNING: weakref.WeakSet[System] = weakref.WeakSet()


def agent_record(endpoint: str, mower_id: str) -> list[Any]:
    """Every telemetry sample (protocol.messages.Telemetry) the agent published this boot, in seq order:
    its own record (the ring it keeps for replay), asked for through its status and replay queryables."""
    import zenoh

    from protocol import keys
    from protocol.messages import ReplayRequest, Status, Telemetry, decode, encode
    from protocol.zenoh_config import endpoints, session_config

    s = zenoh.open(session_config("client", connect=endpoints(endpoint)))
    try:
        answers = [r.ok.payload.to_bytes() for r in s.get(keys.status(mower_id), timeout=10) if r.ok]
        assert answers, f"{mower_id} did not answer its status query"
        st = decode(Status, answers[0], 1 << 20)
        ask = ReplayRequest(boot=st.boot, first_seq=0, last_seq=max(st.last_telemetry_seq, 0))
        replies = s.get(
            keys.replay(mower_id),
            payload=encode(ask),
            timeout=30,
            consolidation=zenoh.ConsolidationMode.NONE,  # one reply per chunk, every one counts
        )
        record = []
        for r in replies:
            for line in r.ok.payload.to_bytes().splitlines() if r.ok else []:
                record.append(decode(Telemetry, line, 1 << 20))
        return sorted(record, key=lambda t: t.seq)
    finally:
        s.close()


def stored_track(database_url: str, mission_id: int) -> list[tuple[str, int]]:
    """(boot, seq) of every track point of a mission, read straight from the database."""
    from sqlalchemy import create_engine, text

    engine = create_engine(database_url)
    try:
        with engine.connect() as conn:
            q = text("SELECT boot, seq FROM track_points WHERE mission_id = :m")
            return [(r[0], r[1]) for r in conn.execute(q, {"m": mission_id})]
    finally:
        engine.dispose()


class LiveClient:
    """A WebSocket client of /api/v1/live on its own thread, keeping every message."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.messages: list[dict] = []
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)
        self._thread.start()
        if not self._ready.wait(60):
            raise AssertionError("the live WebSocket did not connect")

    async def _run(self) -> None:
        async with websockets.connect(self.url, max_size=None) as ws:
            self._ready.set()
            while not self._stop.is_set():
                try:
                    text = await asyncio.wait_for(ws.recv(), timeout=0.2)
                except TimeoutError:
                    continue
                self.messages.append(json.loads(text))

    def of_type(self, kind: str) -> list[dict]:
        return [m for m in list(self.messages) if m.get("type") == kind]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)


class System:
    """``ports`` hands out the TCP ports of 127.0.0.1 it listens on (the kernel's choice by default)."""

    def __init__(
        self,
        root: Path,
        database_url: str | None = None,
        time_scale: float = 10.0,
        ports: Callable[[], int] = any_free_port,
    ) -> None:
        self.root = root
        self.ports = ports
        self.port = ports()
        self.zport = ports()
        self.endpoint = f"tcp/127.0.0.1:{self.zport}"
        self.base = f"http://127.0.0.1:{self.port}"
        self.database_url = database_url
        self.time_scale = time_scale
        self.backend: subprocess.Popen | None = None
        self.agents: dict[str, subprocess.Popen] = {}
        self.token = ""
        RUNNING.add(self)

    # -- processes ---------------------------------------------------------------------------------------
    def start_backend(self, extra_env: dict[str, str] | None = None) -> None:
        self.extra_env = extra_env or getattr(self, "extra_env", None)
        settings = {
            "MOWFLEET_ADMIN_PASSWORD": ADMIN_PASSWORD,
            "MOWFLEET_ZENOH_LISTEN": self.endpoint,
            "MOWFLEET_SIM_MOWERS": "0",
            "MOWFLEET_STATIC_DIR": str(self.root / "no-ui"),
            # cheap password hashes, as in the unit tests: a system test is about the fleet, and the strong
            # default costs seconds of CPU at every start-up and login on a loaded machine
            "MOWFLEET_ARGON2_TIME_COST": "1",
            "MOWFLEET_ARGON2_MEMORY_KIB": "1024",
            # the mower answers a mission or a command late on a loaded machine, never wrongly
            "MOWFLEET_DISPATCH_TIMEOUT_S": "20",
            "MOWFLEET_COMMAND_TIMEOUT_S": "20",
            **(self.extra_env or {}),
        }
        if self.database_url:
            settings["MOWFLEET_DATABASE_URL"] = self.database_url
        # the same port at every start: the agents' links and the test's clients find it again
        self.backend = start_backend(
            self.root / "backend", settings, port=self.port, log_path=self.root / "backend.log"
        ).process
        wait_for(
            lambda: httpx.get(f"{self.base}/api/v1/health", timeout=1).status_code == 200,
            120,  # start-up imports and migrates: slow on a loaded machine
            "backend",
        )
        self.token = httpx.post(
            f"{self.base}/api/v1/auth/token",
            data={"username": "admin", "password": ADMIN_PASSWORD},
            timeout=60,  # a password hash takes long on a loaded machine
        ).json()["access_token"]

    def kill_backend(self) -> None:
        assert self.backend is not None
        self.backend.send_signal(signal.SIGKILL)
        self.backend.wait(10)

    def start_agent(self, mower_id: str, *args: str, zenoh: str | None = None, sim: bool = True) -> None:
        """``mower-agent run``: a simulated mower, or (``sim=False``) the real agent on the hardware path
        (``args`` then give its ``--gps``, ``--can`` and ``--radar``; it runs on the wall clock)."""
        log = (self.root / f"{mower_id}.log").open("ab")
        simulated = ["--sim", "--time-scale", f"{self.time_scale:g}"] if sim else []
        self.agents[mower_id] = subprocess.Popen(
            [
                BIN / "mower-agent",
                "run",
                "--id",
                mower_id,
                *simulated,
                "--zenoh",
                zenoh or self.endpoint,
                "--state-dir",
                str(self.root / "agents"),
                *args,
            ],
            stdout=log,
            stderr=subprocess.STDOUT,
        )

    def start_rig(self, home: tuple[float, float] = (8.5400, 47.3700)) -> Rig:
        """``mower-agent rig``: emulated drives and radars on a CAN hub, NMEA over TCP (one process)."""
        self.rig = Rig(self.root, home, self.ports)
        return self.rig

    def kill_agent(self, mower_id: str) -> None:
        p = self.agents.pop(mower_id)
        p.send_signal(signal.SIGKILL)
        p.wait(10)

    def stop(self) -> None:
        for p in self.agents.values():
            p.terminate()
        for p in self.agents.values():
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        if getattr(self, "rig", None) is not None:
            self.rig.stop()
        if self.backend is not None:
            stop_process(self.backend, 15)

    def dump_stacks(self) -> None:
        """Has every live process write its threads' stacks to its log (SIGUSR1): what a hang waits on."""
        rig = getattr(self, "rig", None)
        named = [("backend", self.backend), *self.agents.items(), *([("rig", rig.process)] if rig else [])]
        for name, p in named:
            if p is not None and p.poll() is not None:
                print(f"{name} is not running: it exited with code {p.returncode}")
        procs = [p for _, p in named if p is not None and p.poll() is None]
        for p in procs:
            p.send_signal(signal.SIGUSR1)
        if procs:
            time.sleep(1.0)

    def logs(self) -> str:
        out = []
        for f in sorted(self.root.glob("*.log")):
            out.append(f"==== {f.name}\n" + f.read_text(errors="replace")[-4000:])
        return "\n".join(out)

    # -- API ---------------------------------------------------------------------------------------------
    @property
    def headers(self) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.token}"}

    def api(self, method: str, path: str, **kw) -> httpx.Response:
        return httpx.request(method, f"{self.base}/api/v1{path}", headers=self.headers, timeout=60, **kw)

    def ok(self, method: str, path: str, **kw) -> dict:
        r = self.api(method, path, **kw)
        assert r.status_code < 300, f"{method} {path}: {r.status_code} {r.text}"
        return r.json()

    def live(self) -> LiveClient:
        return LiveClient(f"ws://127.0.0.1:{self.port}/api/v1/live?token={self.token}")

    def register(self, mower_id: str) -> None:
        r = self.api("POST", "/mowers", json={"id": mower_id, "name": mower_id})
        assert r.status_code in (201, 409), r.text

    def wait_online(self, mower_id: str, timeout: float = 60.0) -> dict:
        return wait_for(
            lambda: (
                (m := self.ok("GET", f"/mowers/{mower_id}"))["online"]
                and m["telemetry"]
                and m["vehicle"]
                and m
            ),
            timeout,
            f"{mower_id} online",
        )

    def mission(self, mission_id: int) -> dict:
        return self.ok("GET", f"/missions/{mission_id}")

    def wait_state(self, mission_id: int, state: str, timeout: float = 60.0) -> dict:
        return wait_for(
            lambda: (m := self.mission(mission_id))["state"] == state and m,
            timeout,
            f"mission {mission_id} {state}",
            every=0.25,
        )

    def published(self, mower_id: str, mission_id: int) -> set[tuple[str, int]]:
        """(boot, seq) of every telemetry sample of the mission (up to its end) that the agent published so
        far: its own record (the ring it keeps for replay), asked for through its status and replay
        queryables."""
        from protocol.mission_states import track_of

        return {
            (t.boot, t.seq)
            for t in agent_record(self.endpoint, mower_id)
            if track_of(t.mission_id, t.mission_state) == mission_id
        }

    def sim(self, mower_id: str, **faults) -> None:
        """Injects a fault into a simulated mower's world (through its Zenoh 'sim' queryable)."""
        import zenoh

        from protocol.zenoh_config import endpoints, session_config

        s = zenoh.open(session_config("client", connect=endpoints(self.endpoint)))
        try:
            replies = list(
                s.get(f"mowfleet/v1/mower/{mower_id}/sim", payload=json.dumps(faults).encode(), timeout=5)
            )
            assert replies and replies[0].ok is not None, "the simulated mower did not answer"
        finally:
            s.close()


class Rig:
    """``mower-agent rig`` as a process: its settings for the agent, and its commands (stdin, one JSON line
    each, answered on stdout; see onboard_agent/sim/rig_process.py)."""

    def __init__(
        self, root: Path, home: tuple[float, float], ports: Callable[[], int] = any_free_port
    ) -> None:
        log = (root / "rig.log").open("ab")
        self.process = subprocess.Popen(
            [
                BIN / "mower-agent",
                "rig",
                "--home",
                f"{home[0]},{home[1]}",
                "--hub-port",
                str(ports()),
                "--gps-port",
                str(ports()),
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=log,
            text=True,
        )
        ready = self._line(120)  # start-up imports: slow on a loaded machine
        self.can, self.radar, self.gps = ready["can"], ready["radar"], ready["gps"]

    def agent_args(self) -> tuple[str, ...]:
        return ("--can", self.can, "--radar", self.radar, "--gps", self.gps)

    def command(self, **request) -> dict:
        assert self.process.stdin is not None
        self.process.stdin.write(json.dumps(request) + "\n")
        self.process.stdin.flush()
        answer = self._line(60)
        assert answer["ok"], answer
        return answer

    def _line(self, timeout: float) -> dict:
        assert self.process.stdout is not None
        ready, _, _ = select.select([self.process.stdout], [], [], timeout)
        line = self.process.stdout.readline() if ready else ""
        if not line:
            raise AssertionError(
                f"the rig did not answer within {timeout} s (exit code {self.process.poll()})"
            )
        return json.loads(line)

    def stop(self) -> None:
        stop_process(self.process)
