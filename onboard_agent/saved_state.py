"""The agent's state on disk: the accepted mission, how far it got, and (in simulation) where the mower stood.

One JSON file per mower (``agent-<mower_id>.json`` in the state directory), replaced atomically (written to a
``.tmp`` file, then renamed), so a crash mid-write leaves the previous state, never half a file. A restarted
agent reads it back and resumes the mission from the segment it was on.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from protocol.messages import MissionOrder, MissionState

log = logging.getLogger("mower.agent")


@dataclass(frozen=True)
class SavedMission:
    order: MissionOrder
    segment: int
    state: MissionState


@dataclass(frozen=True)
class SavedState:
    mission: SavedMission | None
    pose: dict[str, float] | None
    """The simulated mower's pose (``lon``, ``lat``, ``yaw``); a real mower's receiver says where it is."""


def state_file(state_dir: Path | None, mower_id: str) -> Path | None:
    """Where the state of ``mower_id`` is kept; ``None`` (nothing kept) without a state directory."""
    return None if state_dir is None else state_dir / f"agent-{mower_id}.json"


def write_state(
    path: Path | None, mission: SavedMission | None, pose: dict[str, float] | None = None
) -> None:
    if path is None:
        return
    data: dict[str, Any] = {"mission": None}
    if mission is not None:
        data["mission"] = {
            "order": mission.order.model_dump(mode="json"),
            "segment": mission.segment,
            "state": mission.state.value,
        }
    if pose is not None:
        data["sim_pose"] = pose
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data))
    tmp.replace(path)


def read_state(path: Path | None) -> SavedState | None:
    """The saved state, or ``None`` when there is none or it cannot be read (logged: the agent starts
    without a mission). A saved mission that is not a valid order is left out, the pose kept."""
    if path is None or not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict):
            raise ValueError("not a JSON object")
    except (OSError, ValueError) as exc:
        log.error("agent state %s unreadable (%s): starting without a mission", path, exc)
        return None
    pose = data.get("sim_pose") or None
    saved = data.get("mission")
    mission = None
    if saved:
        try:
            mission = SavedMission(
                order=MissionOrder.model_validate(saved["order"]),
                segment=int(saved["segment"]),
                state=MissionState(saved["state"]),
            )
        except (ValueError, KeyError, TypeError) as exc:
            log.error("saved mission unusable (%s): starting without it", exc)
    return SavedState(mission=mission, pose=pose)
