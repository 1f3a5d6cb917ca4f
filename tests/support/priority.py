"""The threads of a test that run on the wall clock against each other, at a raised priority.

An in-process rig (:class:`~onboard_agent.sim.rig.HardwareRig`) and the agent's loop beside it are threads
of the test's process: on a machine shared with CPU-heavy work they may wait for the CPU for seconds, and
the agent then sees a stale receiver or radar, or its drives keep going on its last command (a halt that
no fault caused). Linux keeps a niceness per thread, and a thread starts with its creator's: raised in the
test's thread before it starts the rig and the loop, it holds for all of them.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

from backend.launch_system import WALL_CLOCK_NICENESS


@contextlib.contextmanager
def wall_clock_priority() -> Iterator[bool]:
    """This thread (and the threads it starts meanwhile) at :data:`WALL_CLOCK_NICENESS`; yields whether
    the system allowed it (a user without the right keeps the default priority)."""
    before = os.getpriority(os.PRIO_PROCESS, 0)
    try:
        os.setpriority(os.PRIO_PROCESS, 0, WALL_CLOCK_NICENESS)
        raised = True
    except PermissionError:
        raised = False
    try:
        yield raised
    finally:
        if raised:
            os.setpriority(os.PRIO_PROCESS, 0, before)
