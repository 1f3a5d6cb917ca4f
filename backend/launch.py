"""`mowfleet serve` as a child process on 127.0.0.1: started with MOWFLEET_* settings, waited for until
/health answers, stopped. The suite's system and browser tests and the benchmarks run the backend so, the
way `make run` does."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx

SERVE = Path(sys.executable).parent / "mowfleet"


class BackendFailed(RuntimeError):
    """The backend process did not come up; the message holds its log."""


def any_free_port() -> int:
    """A TCP port of 127.0.0.1 that nothing listens on now (the kernel's choice)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class BackendProcess:
    process: subprocess.Popen
    base: str  # http://127.0.0.1:PORT
    log_path: Path  # everything the process wrote

    @property
    def pid(self) -> int:
        return self.process.pid

    def healthy(self) -> bool:
        try:
            return httpx.get(f"{self.base}/api/v1/health", timeout=1).status_code == 200
        except httpx.HTTPError:
            return False

    def wait_healthy(self, timeout_s: float = 120.0) -> None:
        """Until /health answers; BackendFailed with the log if the process exits or time runs out
        (start-up imports and migrates: generous, a loaded machine is slower)."""
        deadline = time.monotonic() + timeout_s
        while not self.healthy():
            if self.process.poll() is not None or time.monotonic() > deadline:
                self.stop()
                log = self.log_path.read_text(errors="replace")
                raise BackendFailed(f"the backend did not start within {timeout_s:g} s:\n{log}")
            time.sleep(0.2)

    def stop(self, timeout_s: float = 15.0) -> None:
        stop_process(self.process, timeout_s)


def stop_process(process: subprocess.Popen, timeout_s: float = 10.0) -> None:
    """SIGTERM, then SIGKILL if it does not stop: a hung process must not go on loading the machine."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(5)


def start_backend(
    data_dir: Path,
    settings: Mapping[str, str] | None = None,
    port: int | None = None,
    log_path: Path | None = None,
) -> BackendProcess:
    """Starts `mowfleet serve --port PORT` with MOWFLEET_DATA_DIR=data_dir and ``settings`` (full names,
    e.g. MOWFLEET_DATABASE_URL) over this process's environment; its Zenoh session listens on a free port
    of 127.0.0.1 unless the settings say where. Its output is appended to ``log_path``
    (data_dir/server.log by default)."""
    port = port or any_free_port()
    env = {
        **os.environ,
        "MOWFLEET_DATA_DIR": str(data_dir),
        "MOWFLEET_ZENOH_LISTEN": f"tcp/127.0.0.1:{any_free_port()}",
        **(settings or {}),
    }
    log_path = log_path or data_dir / "server.log"
    with log_path.open("ab") as log:
        proc = subprocess.Popen(
            [SERVE, "serve", "--port", str(port)], env=env, stdout=log, stderr=subprocess.STDOUT
        )
    return BackendProcess(proc, f"http://127.0.0.1:{port}", log_path)


@contextmanager
def serve_backend(
    data_dir: Path,
    settings: Mapping[str, str] | None = None,
    port: int | None = None,
    log_path: Path | None = None,
    timeout_s: float = 120.0,
) -> Iterator[BackendProcess]:
    """The backend started as :func:`start_backend` does, once /health answers; stopped afterwards."""
    backend = start_backend(data_dir, settings, port, log_path)
    try:
        backend.wait_healthy(timeout_s)
        yield backend
    finally:
        backend.stop()


# -- the headless Chromium the served UI is checked in (browser tests, UI benchmarks) --------------------
# Debian's Chromium: a browser that downloads itself cannot work where only package registries are reached.
CHROMIUM = Path(os.environ.get("MOWFLEET_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
DIST = Path(__file__).resolve().parent.parent / "frontend" / "dist"  # the built UI (`make frontend`)


def ui_settings(data_dir: Path, admin_password: str) -> dict[str, str]:
    """Settings of a backend that serves the built UI to a browser on this machine: SQLite in data_dir,
    no simulated mowers, no map tiles from outside, and logins as often as a test or benchmark needs."""
    return {
        "MOWFLEET_DATABASE_URL": f"sqlite:///{data_dir / 'mowfleet.db'}",
        "MOWFLEET_ADMIN_PASSWORD": admin_password,
        "MOWFLEET_STATIC_DIR": str(DIST),
        "MOWFLEET_SIM_MOWERS": "0",
        "MOWFLEET_TILE_URL": "",
        "MOWFLEET_LOGIN_ATTEMPTS_PER_MINUTE": "1000",
    }
