"""What the browser tests share: Debian's Chromium and the backend serving the built UI."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from backend.launch import CHROMIUM, CHROMIUM_ARGS, DIST, ui_settings
from tests.support.serve import serve_backend

__all__ = ["CHROMIUM", "CHROMIUM_ARGS", "DIST", "REPO", "running_backend"]

REPO = DIST.parents[1]
# how long the backend waits for a mower to answer a mission or a command: a loaded machine answers late
PATIENT = {"MOWFLEET_DISPATCH_TIMEOUT_S": "20", "MOWFLEET_COMMAND_TIMEOUT_S": "20"}


@contextmanager
def running_backend(
    data_dir: Path, admin_password: str, extra_env: dict[str, str] | None = None
) -> Iterator[str]:
    """`mowfleet serve` with a SQLite database in data_dir, serving the built UI, with MOWFLEET_* extras;
    yields its base URL once /health answers (the test fails with the log if it does not), and stops it."""
    with serve_backend(data_dir, ui_settings(data_dir, admin_password) | PATIENT | (extra_env or {})) as base:
        yield base
