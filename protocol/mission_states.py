"""Groups of mission states both sides agree on (the states themselves are :class:`MissionState`).

- *on the mower*: dispatched, running, paused. The mower holds the mission and answers for it (its status
  and events move it on); a mower has at most one such mission.
- *terminal*: completed, aborted, failed. Nothing moves the mission on.
- *open*: pending or on the mower, that is not terminal.
"""

from __future__ import annotations

from protocol.messages import MissionState

ON_MOWER: tuple[MissionState, ...] = (MissionState.dispatched, MissionState.running, MissionState.paused)
TERMINAL: tuple[MissionState, ...] = (MissionState.completed, MissionState.aborted, MissionState.failed)
OPEN: tuple[MissionState, ...] = (MissionState.pending, *ON_MOWER)


def on_mower(state: str | MissionState | None) -> bool:
    """Whether a mission in ``state`` is held by its mower."""
    return state in ON_MOWER


def is_terminal(state: str | MissionState | None) -> bool:
    """Whether a mission in ``state`` has ended (completed, aborted or failed)."""
    return state in TERMINAL
