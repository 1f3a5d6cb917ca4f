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


def track_of(mission_id: int | None, state: str | MissionState | None) -> int | None:
    """The mission a telemetry sample is a track point of: the one it names while that mission has not
    ended. A mower goes on naming its finished mission while it stands (its engine may run); those samples
    are the mower's own, not the mission's, whose track, report and energy stay as they were at its end."""
    return None if is_terminal(state) else mission_id
