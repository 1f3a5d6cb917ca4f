"""What the browser tests and the UI benchmark share: Debian's Chromium and the backend as a process."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx

from tests.support.ports import free_port

REPO = Path(__file__).resolve().parents[2]
DIST = REPO / "frontend" / "dist"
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


class BackendFailed(RuntimeError):
    """The backend process did not come up; the message holds its log."""


@contextmanager
def running_backend(
    data_dir: Path, admin_password: str, timeout_s: float = 120.0, extra_env: dict[str, str] | None = None
) -> Iterator[str]:
    """`mowfleet serve` on a free port with a SQLite database in data_dir, serving the built UI; yields
    its base URL once /health answers, and stops it afterwards."""
    port = free_port()
    env = {
        **os.environ,
        "MOWFLEET_DATA_DIR": str(data_dir),
        "MOWFLEET_DATABASE_URL": f"sqlite:///{data_dir / 'mowfleet.db'}",
        "MOWFLEET_ADMIN_PASSWORD": admin_password,
        "MOWFLEET_STATIC_DIR": str(DIST),
        "MOWFLEET_SIM_MOWERS": "0",
        "MOWFLEET_TILE_URL": "",
        "MOWFLEET_LOGIN_ATTEMPTS_PER_MINUTE": "1000",
        "MOWFLEET_ZENOH_LISTEN": f"tcp/127.0.0.1:{free_port()}",
        **(extra_env or {}),
    }
    with (data_dir / "server.log").open("w+") as log:
        proc = subprocess.Popen(
            [Path(sys.executable).parent / "mowfleet", "serve", "--port", str(port)],
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        base = f"http://127.0.0.1:{port}"
        try:
            deadline = time.monotonic() + timeout_s
            while not _healthy(base):
                if time.monotonic() > deadline or proc.poll() is not None:
                    log.seek(0)
                    raise BackendFailed("the backend did not start:\n" + log.read())
                time.sleep(0.2)
            yield base
        finally:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()


def _healthy(base: str) -> bool:
    try:
        return httpx.get(f"{base}/api/v1/health", timeout=1).status_code == 200
    except httpx.HTTPError:
        return False
