"""Request and response bodies of /fields/{id}/fleet-plans and /fleet-missions."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from backend.planning.fleet_schedule import DEFAULT_SAFETY_DISTANCE_M
from backend.planning.fleet_split import DEFAULT_MARGIN_M
from protocol.messages import MissionState

MAX_FLEET = 8


def _no_repeats(values: list[Any] | None, what: str) -> None:
    if values is not None and len(set(values)) != len(values):
        raise ValueError(f"{what} must not name one twice")


class FleetPlanIn(BaseModel):
    """The field split among mowers (their announced profiles) or among named vehicle profiles."""

    model_config = ConfigDict(extra="forbid")
    mower_ids: list[str] | None = Field(default=None, min_length=1, max_length=MAX_FLEET)
    vehicle_profile_ids: list[int] | None = Field(default=None, min_length=1, max_length=MAX_FLEET)
    margin_m: float = Field(
        default=DEFAULT_MARGIN_M,
        ge=0,
        le=10,
        allow_inf_nan=False,
        description="how much the decks of neighbouring regions overlap at least, metres",
    )
    cut_bearing_deg: float | None = Field(
        default=None,
        ge=-360,
        le=360,
        allow_inf_nan=False,
        description="compass bearing of the lines between regions; default the field's long axis",
    )
    safety_distance_m: float = Field(
        default=DEFAULT_SAFETY_DISTANCE_M,
        ge=0,
        le=50,
        allow_inf_nan=False,
        description="how close two mowers' body outlines may come, metres: regions' directions and start "
        "delays are chosen to keep them at least this far apart",
    )

    @model_validator(mode="after")
    def _one_fleet(self) -> FleetPlanIn:
        if (self.mower_ids is None) == (self.vehicle_profile_ids is None):
            raise ValueError("give the mowers one way: mower_ids or vehicle_profile_ids")
        if self.mower_ids is not None and any(not 1 <= len(m) <= 64 for m in self.mower_ids):
            raise ValueError("mower_ids: each id is 1 to 64 characters")
        if self.vehicle_profile_ids is not None and any(
            not 1 <= p <= 2**31 - 1 for p in self.vehicle_profile_ids
        ):
            raise ValueError("vehicle_profile_ids: each id is a positive integer")
        _no_repeats(self.mower_ids, "mower_ids")
        return self


class FleetPlanPartOut(BaseModel):
    position: int  # the region's place across the field, 0 first
    mower_id: str | None
    vehicle_profile_id: int | None
    plan_id: int
    est_duration_s: float
    region: dict[str, Any]  # GeoJSON geometry, WGS84: what this mower mows, overlaps included
    start: tuple[float, float]  # lon, lat where its plan begins
    #: plan seconds after the fleet mission's start at which this mower sets off (keeps mowers apart)
    start_delay_s: float = 0.0


class FleetPlanOut(BaseModel):
    id: int
    field_id: int
    plans: list[FleetPlanPartOut]
    makespan_s: float
    predicted_missed_fraction: float
    margin_m: float
    cut_bearing_deg: float
    safety_distance_m: float
    #: the smallest forecast distance between two mowers' body outlines, each driving its region the way
    #: the plan chose, after its start delay, at the planned pace (metres; null for one mower)
    predicted_min_distance_m: float | None
    predicted_closest_approach_m: float | None  # the same figure, under its first name
    created_by: str
    created_at: datetime


class FleetMissionIn(BaseModel):
    """One mission per region of a fleet plan; for a plan made for vehicle profiles, the mowers to drive
    them (one per region, in the plan's order). ``dispatch: false`` leaves them pending."""

    model_config = ConfigDict(extra="forbid")
    fleet_plan_id: int = Field(ge=1, le=2**31 - 1)
    mower_ids: list[str] | None = Field(default=None, min_length=1, max_length=MAX_FLEET)
    dispatch: bool = True

    @model_validator(mode="after")
    def _distinct(self) -> FleetMissionIn:
        _no_repeats(self.mower_ids, "mower_ids")
        return self


class FleetMissionPartOut(BaseModel):
    id: int
    position: int
    mower_id: str
    plan_id: int
    state: MissionState
    reason: str
    progress: float
    covered_fraction: float  # of the whole field, by this mission
    started_at: datetime | None
    ended_at: datetime | None
    #: a waiting mission (pending, its start delayed) is dispatched at the latest at this time (UTC), sooner
    #: when the first mower is as far through its plan as the delay
    dispatch_at: datetime | None = None
    takes_over_mission_id: int | None = None  # the stopped mission whose remainder this one mows
    handed_over_to_mission_id: int | None = None  # the mission that mows this one's remainder


class ReassignIn(BaseModel):
    """Hand a stopped mower's unfinished part of the fleet mission to another mower."""

    model_config = ConfigDict(extra="forbid")
    from_mower_id: str = Field(min_length=1, max_length=64)
    to_mower_id: str = Field(min_length=1, max_length=64)

    @model_validator(mode="after")
    def _two_mowers(self) -> ReassignIn:
        if self.from_mower_id == self.to_mower_id:
            raise ValueError("to_mower_id must be another mower than from_mower_id")
        return self


class FleetMissionOut(BaseModel):
    id: int
    fleet_plan_id: int
    field_id: int
    missions: list[FleetMissionPartOut]
    covered_fraction: float  # of the field, by all the missions together
    predicted_covered_fraction: float
    makespan_s: float | None  # from the first start to the last end, or to now while one goes on
    predicted_makespan_s: float
    finished: bool  # every mission completed, aborted or failed
    created_by: str
    created_at: datetime
    errors: list[str] = Field(default_factory=list)  # what an action on all missions could not do


class FleetMissionListPartOut(BaseModel):
    id: int
    position: int
    mower_id: str
    state: MissionState


class FleetMissionListItemOut(BaseModel):
    """A fleet mission as the listing shows it: its missions' states, without the union coverage that
    only GET /fleet-missions/{id} works out (from every mission's track)."""

    id: int
    fleet_plan_id: int
    field_id: int
    missions: list[FleetMissionListPartOut]
    finished: bool
    created_by: str
    created_at: datetime
