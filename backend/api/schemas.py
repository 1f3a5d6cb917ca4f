"""Request and response bodies of the REST API."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from backend.auth import Role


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


class PlanIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    cut_width_m: float = Field(gt=0, le=20, allow_inf_nan=False)
    min_turn_radius_m: float = Field(ge=0, le=100, allow_inf_nan=False)
    pattern: Literal["auto", "round_trip", "boustrophedon"] = "auto"
    headland_passes: int | Literal["auto"] | None = Field(default="auto")
    angle_deg: float | Literal["auto"] | None = Field(default="auto", allow_inf_nan=False)

    @field_validator("headland_passes")
    @classmethod
    def _passes(cls, v):
        if isinstance(v, int) and not 0 <= v <= 20:
            raise ValueError("headland_passes must be between 0 and 20, or 'auto'")
        return v


class PlanOut(BaseModel):
    id: int
    field_id: int
    params: dict[str, Any]
    stats: dict[str, Any]
    geojson: dict[str, Any]
    created_at: datetime
