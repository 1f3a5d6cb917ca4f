"""Request and response bodies of the REST API."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from backend.auth import Role
from protocol.messages import MissionState


class Token(BaseModel):
    access_token: str
    token_type: str = "bearer"
    expires_at: datetime
    username: str
    role: Role


class UserCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    username: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.@-]+$")
    password: str = Field(min_length=8, max_length=256)
    role: Role


class RoleChange(BaseModel):
    model_config = ConfigDict(extra="forbid")
    role: Role


class AuditOut(BaseModel):
    id: int
    at: datetime
    username: str
    action: str
    target: str
    result: str
    detail: str


class AuditPage(BaseModel):
    entries: list[AuditOut]
    next_before: int | None  # pass as ?before= for the next (older) page; null on the last page


class UserOut(BaseModel):
    username: str
    role: Role
    created_at: datetime


def _clean_name(v: str) -> str:
    v = v.strip()
    if not v:
        raise ValueError("name must not be blank")
    if any(ord(c) < 32 for c in v):
        raise ValueError("name must not contain control characters")
    return v


class FieldIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = Field(min_length=1, max_length=200)
    geometry: dict[str, Any]

    _name = field_validator("name")(_clean_name)


class FieldOut(BaseModel):
    id: int
    name: str
    geometry: dict[str, Any]
    area_m2: float
    origin: tuple[float, float]  # lon, lat of the local frame
    created_at: datetime
    updated_at: datetime
    created_by: str


class ImportFeatureOut(BaseModel):
    """One polygon of an uploaded boundary file, as it would be imported."""

    index: int
    name: str
    area_m2: float | None  # None when it cannot be a field (see problem)
    geometry_type: str
    source: Literal["polygon", "track"]  # a track: a boundary recorded by driving it
    geometry: dict[str, Any] | None  # WGS84 GeoJSON, for drawing the preview
    problem: str | None  # why this polygon cannot become a field


class ImportPreviewOut(BaseModel):
    format: str
    features: list[ImportFeatureOut]


class PlanIn(BaseModel):
    """A plan is made for a mower's announced profile, a named profile, or explicit numbers."""

    model_config = ConfigDict(extra="forbid")
    cut_width_m: float | None = Field(default=None, ge=0.05, le=20, allow_inf_nan=False)
    min_turn_radius_m: float | None = Field(default=None, ge=0, le=100, allow_inf_nan=False)
    mower_id: str | None = Field(default=None, min_length=1, max_length=64)
    vehicle_profile_id: int | None = Field(default=None, ge=1, le=2**31 - 1)
    pattern: Literal["auto", "round_trip", "boustrophedon"] = "auto"
    headland_passes: int | Literal["auto"] | None = Field(default="auto")
    angle_deg: Annotated[float, Field(allow_inf_nan=False, ge=-360, le=360)] | Literal["auto"] | None = "auto"

    @field_validator("headland_passes")
    @classmethod
    def _passes(cls, v):
        if isinstance(v, int) and not 0 <= v <= 20:
            raise ValueError("headland_passes must be between 0 and 20, or 'auto'")
        return v

    @model_validator(mode="after")
    def _one_vehicle(self) -> PlanIn:
        numbers = (self.cut_width_m is not None) + (self.min_turn_radius_m is not None)
        sources = (numbers > 0) + (self.mower_id is not None) + (self.vehicle_profile_id is not None)
        if sources != 1 or numbers == 1:
            raise ValueError(
                "give the vehicle one way: mower_id, or vehicle_profile_id, or both cut_width_m and "
                "min_turn_radius_m"
            )
        return self


class PlanOut(BaseModel):
    id: int
    field_id: int
    params: dict[str, Any]
    stats: dict[str, Any]
    geojson: dict[str, Any]
    created_at: datetime


class PlanFitOut(BaseModel):
    mower_id: str
    can_drive: bool
    reasons: list[str]
    vehicle_known: bool  # False: the mower has not announced its profile; it checks the plan itself


class MowerCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    id: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
    name: str = Field(default="", max_length=200)
    approved: bool = True


class MowerOut(BaseModel):
    id: str
    name: str
    online: bool
    approved: bool
    last_seen: datetime | None
    telemetry: dict[str, Any] | None
    mission_id: int | None
    vehicle: dict[str, Any] | None = None  # the profile the mower announced (protocol.vehicle)
    home: tuple[float, float] | None = None  # lon, lat of its announced home: where return_home goes


class VehicleProfileOut(BaseModel):
    id: int
    name: str
    vehicle: dict[str, Any]
    created_by: str
    created_at: datetime
    updated_at: datetime


class MowerCommandIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    command: Literal[
        "estop",
        "estop_reset",
        "deck_height",
        "return_to_start",
        "return_home",
        "record_boundary_start",
        "manual_drive",
    ]
    # return_home: the home point (lon, lat); without it, the home the mower announces (--home)
    point: (
        tuple[
            Annotated[float, Field(ge=-180, le=180, allow_inf_nan=False)],
            Annotated[float, Field(ge=-90, le=90, allow_inf_nan=False)],
        ]
        | None
    ) = None
    deck_height_cm: float | None = Field(default=None, ge=8, le=30, allow_inf_nan=False)
    speed_mps: float | None = Field(default=None, ge=-2, le=2, allow_inf_nan=False)
    steering_deg: float | None = Field(default=None, ge=-45, le=45, allow_inf_nan=False)
    duration_s: float | None = Field(default=None, gt=0, le=2, allow_inf_nan=False)

    @model_validator(mode="after")
    def _point_for_home(self) -> MowerCommandIn:
        if self.point is not None and self.command != "return_home":
            raise ValueError("point (lon, lat) goes with return_home only")
        return self


class BoundaryStopIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = Field(min_length=1, max_length=200)

    _name = field_validator("name")(_clean_name)


class CommandOut(BaseModel):
    accepted: bool
    reason: str
    data: dict[str, Any] = Field(default_factory=dict)


class MissionIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    plan_id: int
    mower_id: str = Field(min_length=1, max_length=64)


class TransitionOut(BaseModel):
    at: datetime
    from_state: str
    to_state: str
    by: str
    reason: str


class MissionOut(BaseModel):
    id: int
    plan_id: int
    field_id: int
    mower_id: str
    state: MissionState
    reason: str
    progress: float
    covered_fraction: float
    predicted_covered_fraction: float | None
    created_by: str
    created_at: datetime
    updated_at: datetime
    started_at: datetime | None
    ended_at: datetime | None
    duration_s: float | None
    mowed_area_m2: float
    field_area_m2: float
    transitions: list[TransitionOut] = Field(default_factory=list)
    # mow: a coverage plan; way_back: the way back to a mission's start or a home point (its plan's `to`)
    purpose: Literal["mow", "way_back"] = "mow"
    way_back_to: str | None = None


class AlertOut(BaseModel):
    id: int
    mower_id: str
    mission_id: int | None
    code: str
    message: str
    at: datetime
    acknowledged_by: str | None
    acknowledged_at: datetime | None
