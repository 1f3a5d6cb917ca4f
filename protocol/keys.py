"""Zenoh key expressions of the fleet link (prefix ``mowfleet/v1``).

- ``mowfleet/v1/mower/{id}/alive``      liveliness token held by the agent
- ``mowfleet/v1/mower/{id}/telemetry``  pose, fix, speed, steering, power, progress (at the GPS rate)
- ``mowfleet/v1/mower/{id}/event``      reliable: state changes, alerts
- ``mowfleet/v1/mower/{id}/mission``    queryable on the agent: take a mission, reply accepted/rejected
- ``mowfleet/v1/mower/{id}/cmd``        queryable on the agent: commands, each acknowledged
- ``mowfleet/v1/mower/{id}/status``     queryable on the agent: its state, for reconciliation, and its
                                        vehicle profile (asked for whenever the mower comes online)
- ``mowfleet/v1/mower/{id}/replay``     queryable on the agent: telemetry it kept, by sequence range
- ``mowfleet/v1/mower/{id}/video/frame`` camera frames (protocol/video.py), published only while watched
- ``mowfleet/v1/mower/{id}/video/info``  queryable on the agent: its camera, or why it has none
- ``mowfleet/v1/mower/{id}/video/ack``   the backend's receive reports: the agent's frame rate follows them
- ``mowfleet/v1/server/video-watch/{id}`` liveliness token held by the backend while someone watches
- ``mowfleet/v1/server/alive``          liveliness token held by the backend
- ``mowfleet/v1/server/heartbeat``      the backend's heartbeat (2 Hz): the agents' link-loss timer
"""

from __future__ import annotations

import re

PREFIX = "mowfleet/v1"
SERVER_ALIVE = f"{PREFIX}/server/alive"
SERVER_HEARTBEAT = f"{PREFIX}/server/heartbeat"

_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def valid_mower_id(mower_id: str) -> bool:
    """Ids are one key chunk: letters, digits, '-', '_', '.'; no wildcards or separators."""
    return bool(_ID.match(mower_id))


def _mower(mower_id: str, leaf: str) -> str:
    if not valid_mower_id(mower_id):
        raise ValueError(f"invalid mower id {mower_id!r}: use letters, digits, '-', '_' or '.', at most 64")
    return f"{PREFIX}/mower/{mower_id}/{leaf}"


def alive(mower_id: str) -> str:
    return _mower(mower_id, "alive")


def telemetry(mower_id: str) -> str:
    return _mower(mower_id, "telemetry")


def event(mower_id: str) -> str:
    return _mower(mower_id, "event")


def mission(mower_id: str) -> str:
    return _mower(mower_id, "mission")


def cmd(mower_id: str) -> str:
    return _mower(mower_id, "cmd")


def status(mower_id: str) -> str:
    return _mower(mower_id, "status")


def replay(mower_id: str) -> str:
    return _mower(mower_id, "replay")


def video_frame(mower_id: str) -> str:
    return _mower(mower_id, "video/frame")


def video_info(mower_id: str) -> str:
    return _mower(mower_id, "video/info")


def video_ack(mower_id: str) -> str:
    return _mower(mower_id, "video/ack")


def video_watch(mower_id: str) -> str:
    """The backend holds this liveliness token while at least one person watches the mower's camera."""
    _mower(mower_id, "")  # checks the id
    return f"{PREFIX}/server/video-watch/{mower_id}"


ALL_ALIVE = f"{PREFIX}/mower/*/alive"
ALL_TELEMETRY = f"{PREFIX}/mower/*/telemetry"
ALL_EVENTS = f"{PREFIX}/mower/*/event"


def mower_id_of(key: str) -> str | None:
    """The mower id in a key such as ``mowfleet/v1/mower/m1/telemetry``, or None."""
    parts = str(key).split("/")
    if len(parts) == 5 and parts[0] + "/" + parts[1] == PREFIX and parts[2] == "mower":
        return parts[3] if valid_mower_id(parts[3]) else None
    return None
