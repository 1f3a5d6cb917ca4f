"""Versioned message models of the fleet link (JSON over Zenoh), shared by the backend and the agent.

Every message carries ``v`` (the wire version). Decoding checks size, JSON, version and every field, and
raises :class:`ProtocolError` with a message that says what is wrong; a receiver logs it and goes on.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from enum import StrEnum
from typing import Annotated, Any, Final, Literal, TypeVar

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, field_validator

from protocol.plan_format import PlanCollection
from protocol.vehicle import VehicleProfile

WIRE_VERSION: Final = 1
MAX_TELEMETRY_BYTES = 16 * 1024
MAX_EVENT_BYTES = 16 * 1024
MAX_MISSION_BYTES = 32 * 1024 * 1024
MAX_COMMAND_BYTES = 64 * 1024


# Integers on the wire fit the 32-bit columns they are stored in (at 5 Hz a boot lasts 13 years of seq).
INT32_MAX = 2**31 - 1
Seq = Annotated[int, Field(ge=0, le=INT32_MAX)]
Id = Annotated[int, Field(ge=0, le=INT32_MAX)]


def _only_finite_numbers(value: dict[str, Any]) -> dict[str, Any]:
    """Free-form JSON (GeoJSON, a reply's data) holds no NaN or infinity at any depth.

    The C encoder finds one in a large plan about twice as fast as a walk in Python would."""
    try:
        json.dumps(value, allow_nan=False)
    except ValueError as exc:  # "Out of range float values are not JSON compliant: inf"
        raise ValueError(f"not a finite number ({exc})") from None
    except RecursionError:
        raise ValueError("nested too deeply") from None
    return value


# pydantic's JSON parser accepts NaN and Infinity; typed float fields refuse them (allow_inf_nan=False),
# free-form objects are checked by this
FiniteJSON = Annotated[dict[str, Any], AfterValidator(_only_finite_numbers)]


class ProtocolError(ValueError):
    """A payload that is not a valid message of this version."""


class _Msg(BaseModel):
    model_config = ConfigDict(extra="ignore", allow_inf_nan=False, frozen=False)
    v: Literal[1] = WIRE_VERSION


class MissionState(StrEnum):
    pending = "pending"
    dispatched = "dispatched"
    running = "running"
    paused = "paused"
    completed = "completed"
    aborted = "aborted"
    failed = "failed"


class Power(BaseModel):
    """The paper's hybrid power system: gasoline engine, generator, charger, battery pack."""

    model_config = ConfigDict(extra="ignore", allow_inf_nan=False)
    engine_on: bool = False
    engine_rpm: float = 0.0
    fuel_pct: float = Field(default=100.0, ge=0, le=100)
    generator_on: bool = False
    battery_pct: float = Field(default=100.0, ge=0, le=100)
    battery_v: float = 0.0


class Telemetry(_Msg):
    mower_id: str
    boot: str = Field(min_length=1, max_length=64)  # changes at every agent start; (boot, seq) is unique
    seq: Seq
    t: float  # agent clock, unix seconds
    lon: float = Field(ge=-180, le=180)
    lat: float = Field(ge=-90, le=90)
    x: float | None = None  # local frame of the current mission, metres
    y: float | None = None
    heading_deg: float = 0.0  # compass heading of the vehicle body, 0 = north, clockwise
    speed_mps: float = 0.0  # signed: negative when reversing
    steering_deg: float = 0.0
    fix_quality: int = Field(default=0, ge=0, le=9)  # GGA quality: 4 = RTK fixed
    deck_height_cm: float = 8.0
    blade_on: bool = False
    cutting: bool = False  # blade on and on a cutting segment of the plan
    power: Power = Field(default_factory=Power)
    mission_id: Id | None = None
    mission_state: MissionState | None = None
    progress: float = Field(default=0.0, ge=0, le=1)
    segment: Id | None = None
    cross_track_m: float | None = None
    cut_width_m: float | None = None
    safety: str | None = None  # why the mower is halted, if it is
    replayed: bool = False  # sent after a link outage
    radar: str | None = None  # ars408 | sim | none (left out by an explicit setting) | missing (halts)


class EventKind(StrEnum):
    state = "state"
    alert = "alert"
    alert_cleared = "alert_cleared"
    info = "info"


class Event(_Msg):
    mower_id: str
    boot: str
    seq: Seq
    t: float
    kind: EventKind
    code: str = Field(max_length=64)  # e.g. fix_lost, obstacle, link_lost, low_battery, estop, left_field
    message: str = Field(default="", max_length=1000)
    mission_id: Id | None = None
    mission_state: MissionState | None = None
    progress: float | None = None


class MissionOrder(_Msg):
    """A whole mission: the plan in the field's local frame, and what the vehicle needs to drive it."""

    mission_id: Id
    version: Id = 1
    origin: tuple[float, float]  # lon, lat of the local frame
    field: FiniteJSON  # GeoJSON Polygon/MultiPolygon in local metres (for the leave-the-field guard)
    plan: Annotated[PlanCollection, AfterValidator(_only_finite_numbers)]  # in local metres
    cut_width_m: float = Field(gt=0)
    min_turn_radius_m: float = Field(ge=0)
    speed_mps: float = Field(default=1.5, gt=0, le=5)
    start_segment: int = Field(default=0, ge=0, le=INT32_MAX)  # resume from here
    plan_hash: str  # sha256 of the canonical plan JSON
    vehicle: VehicleProfile | None = None  # the body and cutter offset the plan was checked for
    # mow: a coverage plan; way_back: a transit the backend planned to take the mower to the start of its
    # mission or to a home point (the cutter stays off, and the mower starts it where it stands)
    purpose: Literal["mow", "way_back"] = "mow"

    @field_validator("origin")
    @classmethod
    def _origin(cls, v: tuple[float, float]) -> tuple[float, float]:
        lon, lat = v
        if not (math.isfinite(lon) and math.isfinite(lat) and -180 <= lon <= 180 and -90 <= lat <= 90):
            raise ValueError("origin must be a valid lon, lat")
        return v


class Reply(_Msg):
    accepted: bool
    reason: str = ""
    data: FiniteJSON = Field(default_factory=dict)


class CommandName(StrEnum):
    pause = "pause"
    resume = "resume"
    abort = "abort"
    return_to_start = "return_to_start"
    estop = "estop"
    estop_reset = "estop_reset"
    deck_height = "deck_height"
    record_boundary_start = "record_boundary_start"
    record_boundary_stop = "record_boundary_stop"
    manual_drive = "manual_drive"


class Command(_Msg):
    command: CommandName
    command_id: str = Field(min_length=1, max_length=64)
    issued_by: str = Field(default="", max_length=64)
    mission_id: Id | None = None
    deck_height_cm: float | None = Field(default=None, ge=8, le=30)
    speed_mps: float | None = Field(default=None, ge=-2, le=2)
    steering_deg: float | None = Field(default=None, ge=-45, le=45)
    duration_s: float | None = Field(default=None, gt=0, le=2)  # manual drive: dead-man timeout


class Status(_Msg):
    mower_id: str
    boot: str
    t: float
    mission_id: Id | None = None
    mission_state: MissionState | None = None
    plan_hash: str | None = None
    segment: Id | None = None
    progress: float = 0.0
    safety: str | None = None
    recording: bool = False
    last_telemetry_seq: int = Field(default=-1, ge=-1, le=INT32_MAX)
    vehicle: VehicleProfile | None = None  # the mower's profile: the backend stores what it announces
    home: tuple[float, float] | None = None  # lon, lat of the mower's configured home (--home)
    # where the cutter centre stands (lon, lat) and the body's compass heading, from an RTK-fixed position;
    # None without one: what a way back is planned from
    cutter: tuple[float, float] | None = None
    heading_deg: float | None = None
    estop: bool = False  # the emergency stop is latched
    moving: bool = False


class ReplayRequest(_Msg):
    boot: str
    first_seq: Seq
    last_seq: Seq


class Heartbeat(_Msg):
    t: float
    server: str = ""


M = TypeVar("M", bound=BaseModel)


def encode(msg: BaseModel) -> bytes:
    return msg.model_dump_json(exclude_none=False).encode()


def decode(model: type[M], payload: bytes | bytearray | memoryview, max_bytes: int) -> M:
    size = len(payload)
    if size > max_bytes:
        raise ProtocolError(f"{model.__name__}: payload of {size} bytes exceeds the limit of {max_bytes}")
    payload = bytes(payload)
    try:  # the common case, parsed and checked in one pass by pydantic's own JSON parser
        msg = model.model_validate_json(payload)
        if "v" in msg.model_fields_set:
            return msg
    except ValidationError:
        pass  # explained below, one check at a time
    try:
        raw = json.loads(payload)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ProtocolError(f"{model.__name__}: payload is not JSON ({exc})") from exc
    except RecursionError as exc:
        raise ProtocolError(f"{model.__name__}: payload is nested too deeply") from exc
    if not isinstance(raw, dict):
        raise ProtocolError(f"{model.__name__}: payload must be a JSON object")
    if raw.get("v") != WIRE_VERSION:
        raise ProtocolError(f"{model.__name__}: unsupported wire version {raw.get('v')!r} (expected 1)")
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first.get("loc", ()))
        raise ProtocolError(f"{model.__name__}: {where}: {first.get('msg')}") from exc


def plan_hash(plan: Mapping[str, Any]) -> str:
    """sha256 of the plan's canonical JSON (sorted keys, no spaces): both sides compute it alike."""
    canon = json.dumps(plan, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(canon.encode()).hexdigest()
