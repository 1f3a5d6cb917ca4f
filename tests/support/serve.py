"""`mowfleet serve` for a test, on ports of the test's own worker (:mod:`tests.support.ports`)."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import pytest

from backend.launch import BackendFailed, BackendProcess, start_backend
from tests.support.ports import free_port

# A request to a served backend waits this long for its answer: a loaded machine answers late, never
# wrongly (httpx's own default, 5 s, is shorter than a login's password hash on a busy CI machine).
HTTP_TIMEOUT_S = 60.0


def env_settings(**settings: str) -> dict[str, str]:
    """MOWFLEET_* variables for settings named as in backend/config.py (database_url, sim_mowers, ...)."""
    return {f"MOWFLEET_{name.upper()}": str(value) for name, value in settings.items()}


# Cheap password hashes, as in the in-process tests, unless a test sets its own: the strong default costs
# half a second of CPU at every login and user created (seconds of wall-clock time on a loaded machine),
# and these tests are about what the served backend does, not about the cost of its hashes.
CHEAP_HASHES = env_settings(argon2_time_cost="1", argon2_memory_kib="1024")


def start(
    root: Path, env: Mapping[str, str] | None = None, port: int | None = None, **settings: str
) -> BackendProcess:
    """The backend process with MOWFLEET_* ``env`` and ``settings``, started, not yet waited for; its
    output is appended to root/server.log."""
    zenoh = {"MOWFLEET_ZENOH_LISTEN": f"tcp/127.0.0.1:{free_port()}"}
    full = {**zenoh, **CHEAP_HASHES, **(env or {}), **env_settings(**settings)}
    return start_backend(root, full, port=port or free_port())


def wait_healthy(backend: BackendProcess, timeout_s: float = 120.0) -> None:
    """Until /health answers (generous: start-up imports and migrates); the test fails with the log if not."""
    try:
        backend.wait_healthy(timeout_s)
    except BackendFailed as exc:
        pytest.fail(str(exc))


@contextmanager
def serve_backend(root: Path, env: Mapping[str, str] | None = None, **settings: str) -> Iterator[str]:
    """`mowfleet serve` with MOWFLEET_* ``env`` and ``settings``, its output in root/server.log; yields its
    base URL once it answers, and stops it afterwards."""
    backend = start(root, env, **settings)
    try:
        wait_healthy(backend)
        yield backend.base
    finally:
        backend.stop()
