"""The whole system as separate processes (backend/launch_system.py), its TCP ports taken from the run's
own blocks (tests/support/ports.py) so that pytest-xdist's workers never meet."""

from __future__ import annotations

from pathlib import Path

from backend import launch_system
from backend.launch_system import (
    ADMIN_PASSWORD,
    BIN,
    RUNNING,
    LiveClient,
    Rig,
    agent_record,
    stored_track,
    wait_for,
)
from tests.support.ports import free_port

__all__ = [
    "ADMIN_PASSWORD",
    "BIN",
    "RUNNING",
    "LiveClient",
    "Rig",
    "System",
    "agent_record",
    "stored_track",
    "wait_for",
]


class System(launch_system.System):
    def __init__(self, root: Path, database_url: str | None = None, time_scale: float = 10.0) -> None:
        super().__init__(root, database_url, time_scale, ports=free_port)
