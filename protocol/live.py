"""Messages of the live WebSocket (``/api/v1/live``): what the hub sends to browsers.

Each frame holds one JSON message, or with ``?batch=1`` a JSON array of them. Every message has a
``type``:

- ``hello``: sent once on connect, who the socket belongs to;
- ``telemetry``: a mower's latest sample (:class:`protocol.messages.Telemetry` as the mower sent it), with
  the mission's covered fraction when it is on one; on connect, one per mower with the latest sample;
- ``mower``: a mower came online or went offline;
- ``mission``: a mission changed state or progress;
- ``alert``: a mower raised an alert (stored, with its id).

Telemetry is the hot path: the hub writes it around the sample's JSON as received (``telemetry_prefix``,
``telemetry_suffix`` in ``backend.fleet.hub``) and never encodes a model per sample; the models here
describe those texts and encode the other, rarer messages. ``python -m protocol.schema`` prints their
JSON Schema.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from protocol.messages import MissionState, Telemetry


class _Live(BaseModel):
    # every member is always sent, so the schema marks those with a default as required too
    model_config = ConfigDict(
        extra="forbid", allow_inf_nan=False, json_schema_serialization_defaults_required=True
    )


class LiveHello(_Live):
    type: Literal["hello"] = "hello"
    user: str
    role: Literal["viewer", "operator", "admin"]


def _covered_fraction_optional(schema: dict[str, Any]) -> None:
    schema["required"] = [name for name in schema.get("required", []) if name != "covered_fraction"]


class LiveTelemetry(_Live):
    """``covered_fraction`` is left out when the mower is not on a mission."""

    model_config = ConfigDict(json_schema_extra=_covered_fraction_optional)
    type: Literal["telemetry"] = "telemetry"
    mower_id: str
    telemetry: Telemetry
    covered_fraction: float | None = None  # 0..1 of the field, when the mower is on a mission


class LiveMower(_Live):
    type: Literal["mower"] = "mower"
    mower_id: str
    online: bool


class LiveMission(_Live):
    type: Literal["mission"] = "mission"
    mission_id: int
    mower_id: str
    state: MissionState
    reason: str
    progress: float  # 0..1 along the plan
    covered_fraction: float  # 0..1 of the field mowed so far


class LiveAlert(_Live):
    type: Literal["alert"] = "alert"
    id: int  # the stored alert's (POST /alerts/{id} acknowledges it)
    mower_id: str
    mission_id: int | None
    code: str  # e.g. fix_lost, obstacle, link_lost, low_battery, estop, left_field
    message: str
    at: str  # ISO 8601, UTC


LiveMessage = Annotated[
    LiveHello | LiveTelemetry | LiveMower | LiveMission | LiveAlert, Field(discriminator="type")
]
LIVE_ADAPTER: TypeAdapter[LiveMessage] = TypeAdapter(LiveMessage)


def encode_live(message: _Live) -> str:
    """The JSON text of one message, as the hub sends it."""
    return message.model_dump_json(exclude_none=False)
