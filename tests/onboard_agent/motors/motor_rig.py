"""Helpers for the CAN tests: the test mower's configuration, a polling wait and a control loop thread."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import replace

from onboard_agent.motors import CanDrives, MotorConfig

CONFIG = replace(MotorConfig(), deck_speed_counts_s=400 * 300)
"""The default mower, with a deck lift fast enough for short tests (30 cm/s)."""


def wait_until(condition: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.005)
    return condition()


class ControlLoop:
    """Calls ``drives.heartbeat()`` every period, as the agent's loop does; ``hang()`` makes it stop."""

    def __init__(self, drives: CanDrives, period_s: float = 0.02) -> None:
        self.drives, self.period_s = drives, period_s
        self._running = threading.Event()
        self._alive = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> None:
        self._running.set()
        self._alive.set()
        self._thread.start()

    def hang(self) -> None:
        self._running.clear()

    def resume(self) -> None:
        self._running.set()

    def close(self) -> None:
        self._alive.clear()
        self._thread.join(timeout=2.0)

    def _run(self) -> None:
        while self._alive.is_set():
            if self._running.is_set():
                self.drives.heartbeat(time.monotonic())
            time.sleep(self.period_s)
