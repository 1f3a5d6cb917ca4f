"""Fixtures: CanDrives against the drive emulator on an in-process virtual bus, with a control loop."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import pytest
from motor_rig import CONFIG, ControlLoop

from onboard_agent.motors import CanDrives
from onboard_agent.motors.emulator import DriveEmulator


@pytest.fixture
def channel() -> str:
    return f"mowfleet-test-{uuid.uuid4().hex[:8]}"


@pytest.fixture
def emulator(channel: str) -> Iterator[DriveEmulator]:
    with DriveEmulator.for_config(channel, CONFIG, deck_height_cm=20.0) as emu:
        yield emu


@pytest.fixture
def rig(channel: str, emulator: DriveEmulator) -> Iterator[tuple[DriveEmulator, CanDrives, ControlLoop]]:
    drives = CanDrives(f"virtual:{channel}", CONFIG)
    drives.start()
    loop = ControlLoop(drives)
    loop.start()
    yield emulator, drives, loop
    loop.close()
    drives.close()
