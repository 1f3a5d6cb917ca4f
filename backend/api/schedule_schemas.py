"""Request and response bodies of /schedules."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from backend.fleet.schedule_times import hhmm, zone

HHMM = r"^([01]\d|2[0-3]):[0-5]\d$"
Day = Literal["mon", "tue", "wed", "thu", "fri", "sat", "sun"]


class ScheduleIn(BaseModel):
    """A field mowed with a stored plan (plan_id), or planned for a vehicle profile at each run
    (vehicle_profile_id); on `days` at `start_time`, local to `timezone`, never before `not_before`, and
    started no later than a plan that ends by `not_after` allows."""

    model_config = ConfigDict(extra="forbid")
    name: str = Field(min_length=1, max_length=200)
    field_id: int = Field(ge=1, le=2**31 - 1)
    plan_id: int | None = Field(default=None, ge=1, le=2**31 - 1)
    vehicle_profile_id: int | None = Field(default=None, ge=1, le=2**31 - 1)
    days: list[Day] = Field(min_length=1, max_length=7)
    start_time: str = Field(pattern=HHMM, description="HH:MM, local")
    not_before: str | None = Field(default=None, pattern=HHMM, description="HH:MM, local")
    not_after: str | None = Field(default=None, pattern=HHMM, description="HH:MM, local")
    timezone: str = Field(default="UTC", min_length=1, max_length=64, description="IANA, e.g. Europe/Zurich")
    min_battery_pct: float = Field(default=50.0, ge=0, le=100, allow_inf_nan=False)
    enabled: bool = True

    @field_validator("days")
    @classmethod
    def _distinct(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError("days: each day at most once")
        return v

    @field_validator("timezone")
    @classmethod
    def _zone(cls, v: str) -> str:
        zone(v)
        return v

    @model_validator(mode="after")
    def _consistent(self) -> ScheduleIn:
        if (self.plan_id is None) == (self.vehicle_profile_id is None):
            raise ValueError("give either plan_id (a stored plan) or vehicle_profile_id (plan at each run)")
        start = hhmm(self.start_time)
        if self.not_before is not None and start < hhmm(self.not_before):
            raise ValueError(f"start_time {self.start_time} is before not_before {self.not_before}")
        if self.not_after is not None and start >= hhmm(self.not_after):
            raise ValueError(f"start_time {self.start_time} must be before not_after {self.not_after}")
        return self


class ScheduleRunOut(BaseModel):
    occurrence: datetime
    deadline: datetime
    status: str
    reason: str
    mission_id: int | None
    mower_id: str | None
    updated_at: datetime


class ScheduleOut(BaseModel):
    id: int
    name: str
    field_id: int
    plan_id: int | None
    vehicle_profile_id: int | None
    days: list[str]
    start_time: str
    not_before: str | None
    not_after: str | None
    timezone: str
    min_battery_pct: float
    enabled: bool
    created_by: str
    created_at: datetime
    updated_at: datetime
    next_start: datetime | None
    last_result: ScheduleRunOut | None
    runs: list[ScheduleRunOut] = Field(default_factory=list)
